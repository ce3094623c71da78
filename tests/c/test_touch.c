/* C test of the softtouch C API: error codes, a touch against a small C plant
 * (two-inertia joint and a spring-damper wall), NaN input. Exit 0 on success. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "softtouch.h"

static int failures = 0, checks = 0;
#define CHECK(cond)                                                     \
    do {                                                                \
        checks++;                                                       \
        if (!(cond)) {                                                  \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);     \
            failures++;                                                 \
        }                                                               \
    } while (0)

/* Two-inertia joint (the library's default drive) with a wall at -0.5 rad,
 * semi-implicit Euler at 10 us. State: motor angle/speed (motor side), link. */
typedef struct { double tm, wm, tl, wl; } plant_t;

static double contact(const plant_t *p) {
    const double wall = -0.5, k = 1e4, d = 20.0;
    if (p->tl >= wall) return 0.0;
    double t = k * (p->tl - wall) + d * p->wl;
    return t < 0.0 ? t : 0.0;
}

static void plant_step(plant_t *p, const softtouch_drive_t *c, double current, double dt) {
    int n = 100;
    double h = dt / n;
    if (current > c->current_limit) current = c->current_limit;
    if (current < -c->current_limit) current = -c->current_limit;
    for (int i = 0; i < n; i++) {
        double ts = c->stiffness * (p->tm / c->gear_ratio - p->tl) +
                    c->torsion_damping * (p->wm / c->gear_ratio - p->wl);
        double am = (c->torque_constant * current - c->motor_damping * p->wm - ts / c->gear_ratio) /
                    c->rotor_inertia;
        double al = (ts - c->link_damping * p->wl - contact(p)) / c->link_inertia;
        p->wm += h * am;
        p->wl += h * al;
        p->tm += h * p->wm;
        p->tl += h * p->wl;
    }
}

int main(void) {
    softtouch_config_t cfg;
    softtouch_ctl_t ctl;
    softtouch_output_t out;
    memset(&ctl, 0, sizeof ctl);

    CHECK(softtouch_ctl_size() == sizeof(softtouch_ctl_t));
    CHECK(softtouch_config_size() == sizeof(softtouch_config_t));
    CHECK(softtouch_config_default(NULL) == SOFTTOUCH_ERR_NULL);
    CHECK(softtouch_config_default(&cfg) == SOFTTOUCH_OK);
    CHECK(softtouch_create(NULL, &cfg) == SOFTTOUCH_ERR_NULL);
    CHECK(softtouch_create(&ctl, NULL) == SOFTTOUCH_ERR_NULL);
    CHECK(softtouch_step(&ctl, 0, 0, 0, 0, &out) == SOFTTOUCH_ERR_NOT_CREATED);

    /* Bad configurations. */
    softtouch_config_t bad = cfg;
    bad.controller.drive.stiffness = NAN;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_NON_FINITE);
    bad = cfg;
    bad.controller.drive.gear_ratio = -3.0f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.integrator_init = 7;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.switch_threshold = 15.0f; /* sign differs from F_ref */
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.force_law = 2; /* unknown code */
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.estimator = 2; /* unknown code */
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.momentum_bandwidth = 0.0f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.momentum_bandwidth = NAN;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_NON_FINITE);
    bad = cfg;
    bad.controller.friction_compensation = 3; /* unknown code */
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.friction_band = -0.01f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.online_bias.enabled = 2; /* not a flag */
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.online_bias.time_constant = 0.0f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.online_bias.pose_gradient = -1.0f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    bad = cfg;
    bad.controller.online_bias.deviation = 0.0f;
    CHECK(softtouch_create(&ctl, &bad) == SOFTTOUCH_ERR_OUT_OF_RANGE);
    CHECK(softtouch_reset(&ctl, 0.0f) == SOFTTOUCH_ERR_NOT_CREATED);

    /* A touch: approach at -0.25 rad/s, switch at F_th, push F_ref. */
    CHECK(softtouch_create(&ctl, &cfg) == SOFTTOUCH_OK);
    const double start = -0.5 + 0.25 * 3.3, dt = cfg.controller.dt;
    plant_t p = {cfg.controller.drive.gear_ratio * start, 0.0, start, 0.0};
    CHECK(softtouch_reset(&ctl, NAN) == SOFTTOUCH_ERR_NON_FINITE);
    CHECK(softtouch_reset(&ctl, (float)p.tm) == SOFTTOUCH_OK);
    double applied = 0.0, switch_t = -1.0, worst = 0.0;
    int bad_outputs = 0;
    for (int k = 0; k < 8000; k++) {
        double t = k * dt;
        double pos = t < 0.2 ? start - 0.25 * t * t / 0.4 : start - 0.25 * (t - 0.1);
        double vel = t < 0.2 ? -0.25 * t / 0.2 : -0.25;
        softtouch_status_t s =
            softtouch_step(&ctl, (float)p.tm, (float)applied, (float)pos, (float)vel, &out);
        if (s != SOFTTOUCH_OK || !isfinite(out.current) || fabsf(out.current) > cfg.controller.drive.current_limit)
            bad_outputs++;
        if (switch_t < 0 && out.mode == 1) switch_t = t;
        if (fabs(out.current) > worst) worst = fabs(out.current);
        applied = out.current;
        plant_step(&p, &cfg.controller.drive, applied, dt);
    }
    double tc = contact(&p);
    printf("c touch: switch at %.3f s, final contact torque %.3f N*m (F_ref %.1f), "
           "estimate %.3f, max |I| %.2f A\n",
           switch_t, tc, cfg.controller.force_ref, out.external_torque, worst);
    CHECK(bad_outputs == 0);
    CHECK(switch_t > 3.0 && switch_t < 4.0);
    CHECK(out.mode == 1);
    CHECK(fabs(tc - cfg.controller.force_ref) < 0.05 * fabs(cfg.controller.force_ref));

    /* NaN input latches the fault: zero current, status FAULT, until reset. */
    CHECK(softtouch_step(&ctl, NAN, 0.0f, 0.0f, 0.0f, &out) == SOFTTOUCH_ERR_FAULT);
    CHECK(out.current == 0.0f && out.mode == 3 && out.fault == 1);
    CHECK(softtouch_step(&ctl, (float)p.tm, 0.0f, (float)p.tl, 0.0f, &out) == SOFTTOUCH_ERR_FAULT);
    CHECK(out.current == 0.0f);
    CHECK(softtouch_step(&ctl, (float)p.tm, 0.0f, (float)p.tl, 0.0f, NULL) == SOFTTOUCH_ERR_NULL);
    CHECK(softtouch_reset(&ctl, (float)p.tm) == SOFTTOUCH_OK);
    CHECK(softtouch_step(&ctl, (float)p.tm, 0.0f, (float)p.tl, 0.0f, &out) == SOFTTOUCH_OK);
    CHECK(isfinite(out.current) && fabsf(out.current) <= cfg.controller.drive.current_limit);
    /* Implausible current and infinite reference. */
    CHECK(softtouch_step(&ctl, (float)p.tm, 1e6f, (float)p.tl, 0.0f, &out) == SOFTTOUCH_ERR_FAULT);
    CHECK(out.fault == 3);
    CHECK(softtouch_reset(&ctl, (float)p.tm) == SOFTTOUCH_OK);
    CHECK(softtouch_step(&ctl, (float)p.tm, 0.0f, INFINITY, 0.0f, &out) == SOFTTOUCH_ERR_FAULT);
    CHECK(out.fault == 5 && out.current == 0.0f);

    /* Joint range: a link angle outside [position_min, position_max] holds (reason 5). */
    {
        softtouch_config_t rc = cfg;
        rc.controller.limits.position_min = -0.5f;
        rc.controller.limits.position_max = 0.5f;
        CHECK(softtouch_create(&ctl, &rc) == SOFTTOUCH_OK);
        float tm = 0.8f * rc.controller.drive.gear_ratio; /* link at 0.8 rad, no torsion */
        CHECK(softtouch_reset(&ctl, tm) == SOFTTOUCH_OK);
        CHECK(softtouch_step(&ctl, tm, 0.0f, 0.8f, 0.0f, &out) == SOFTTOUCH_OK);
        CHECK(out.mode == 2 && out.hold == 5);
        /* Inside the range: position mode, no hold. */
        CHECK(softtouch_reset(&ctl, 0.2f * rc.controller.drive.gear_ratio) == SOFTTOUCH_OK);
        CHECK(softtouch_step(&ctl, 0.2f * rc.controller.drive.gear_ratio, 0.0f, 0.2f, 0.0f, &out) == SOFTTOUCH_OK);
        CHECK(out.mode == 0 && out.hold == 0);
        rc.controller.limits.position_min = 1.0f;
        rc.controller.limits.position_max = -1.0f;
        CHECK(softtouch_create(&ctl, &rc) == SOFTTOUCH_ERR_OUT_OF_RANGE);
        rc.controller.limits.position_max = NAN;
        CHECK(softtouch_create(&ctl, &rc) == SOFTTOUCH_ERR_NON_FINITE);
    }

    printf("c checks: %d passed, %d failed\n", checks - failures, failures);
    return failures == 0 ? 0 : 1;
}
