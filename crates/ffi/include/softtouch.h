/* softtouch: sensorless touch and force control of one flexible joint (f32).
 *
 * C entry points of the softtouch-ffi static library (libsofttouch_ffi.a). The
 * controller lives in storage the caller provides (softtouch_ctl_t): nothing is
 * allocated, every call is bounded in time, every pointer is checked for null.
 *
 *   softtouch_config_t cfg;  softtouch_ctl_t ctl;  softtouch_output_t out;
 *   softtouch_config_default(&cfg);           // example drive, Table II gains, 1 kHz
 *   cfg.gear_ratio = 50.0f; ...               // your drive
 *   if (softtouch_create(&ctl, &cfg) != SOFTTOUCH_OK) { ... }
 *   softtouch_reset(&ctl, encoder_angle);     // at rest
 *   every period: softtouch_step(&ctl, angle, current, ref_pos, ref_vel, &out);
 *                 apply out.current (A; 0 in fault mode)
 *
 * Units are SI: rad (motor side for the encoder angle, link side for references),
 * rad/s, A, N*m, s. A non-finite or implausible measurement latches the fault mode:
 * softtouch_step then returns SOFTTOUCH_ERR_FAULT and commands zero current until
 * softtouch_reset. Not thread-safe per controller: one caller at a time.
 */
#ifndef SOFTTOUCH_H
#define SOFTTOUCH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Opaque controller storage. The size is checked against the library at compile time
 * on the Rust side; softtouch_ctl_size() returns it for a run-time check. Storage must
 * be passed to softtouch_create before any other call (the other calls then check a
 * magic word and return SOFTTOUCH_ERR_NOT_CREATED after a failed create; zeroed
 * storage is safe to pass too). */
#define SOFTTOUCH_CTL_SIZE 1024
typedef struct softtouch_ctl {
    _Alignas(8) uint8_t opaque[SOFTTOUCH_CTL_SIZE];
} softtouch_ctl_t;

typedef enum softtouch_status {
    SOFTTOUCH_OK = 0,
    SOFTTOUCH_ERR_NULL = 1,         /* a pointer argument was NULL */
    SOFTTOUCH_ERR_NON_FINITE = 2,   /* a configuration value (or reset angle) is NaN/inf */
    SOFTTOUCH_ERR_OUT_OF_RANGE = 3, /* a configuration value is out of range */
    SOFTTOUCH_ERR_UNSTABLE = 4,     /* no stable design for this configuration */
    SOFTTOUCH_ERR_NOT_CREATED = 5,  /* storage holds no controller */
    SOFTTOUCH_ERR_FAULT = 6         /* fault mode: zero current until softtouch_reset */
} softtouch_status_t;

/* Drive parameters, main gains and thresholds. Field order and types match the
 * library's #[repr(C)] struct. */
typedef struct softtouch_config {
    float dt;                 /* control period, s (1e-6 .. 0.1) */
    float rotor_inertia;      /* J_M, kg*m^2 (motor side) */
    float motor_damping;      /* D_M, N*m*s/rad (motor side) */
    float gear_ratio;         /* R_g, motor turns per link turn */
    float torque_constant;    /* K_T, N*m/A */
    float stiffness;          /* K_S, N*m/rad (link side) */
    float torsion_damping;    /* D_S, N*m*s/rad */
    float link_inertia;       /* J_Ln, kg*m^2 (link side) */
    float link_damping;       /* D_L, N*m*s/rad */
    float current_limit;      /* A */
    float load_torque;        /* constant gravity/load torque of the model, N*m */
    float coulomb;            /* Coulomb friction of the model, N*m */
    float coulomb_speed;      /* its smoothing speed, rad/s (> 0) */
    float observer_bandwidth; /* rad/s */
    float speed_bandwidth;    /* speed-loop poles, rad/s */
    float k_pp;               /* D-PD position gain, 1/s */
    float k_pd;               /* D-PD torsion-rate gain */
    float f_pd;               /* D-PD velocity feed-forward */
    float k_fsp1;             /* I-PD K_fsP1, 1/s */
    float k_fsd1;             /* I-PD K_fsD1 */
    float k_fs2;              /* I-PD K_fs2, rad/(N*m*s^2) */
    float k_fs3;              /* I-PD K_fs3, rad/(N*m*s) */
    float force_ref;          /* F_ref, N*m */
    float switch_threshold;   /* F_th, N*m, same sign as F_ref */
    float brake_duration;     /* s, 0 = off */
    float brake_gain;         /* gain on the measured speed */
    uint8_t force_enabled;    /* 1: may switch to force control, 0: position only */
    uint8_t integrator_init;  /* 0 zero, 1 compensated (eq. 9-10), 2 bumpless */
    float position_min;       /* lowest allowed estimated link angle, rad (link side);
                                 beyond it the joint holds (hold = 5). Default -10;
                                 -INFINITY for none. NaN: SOFTTOUCH_ERR_NON_FINITE */
    float position_max;       /* highest allowed, rad; default 10; must be above
                                 position_min (else SOFTTOUCH_ERR_OUT_OF_RANGE) */
} softtouch_config_t;

typedef struct softtouch_output {
    float current;         /* current command, A: finite, within the limit */
    float link_angle;      /* estimated link angle, rad */
    float link_speed;      /* estimated link speed, rad/s */
    float external_torque; /* estimated external torque (eq. 5), N*m */
    float speed_ref;       /* speed reference, rad/s (motor side) */
    uint8_t mode;          /* 0 position, 1 force, 2 hold, 3 fault */
    uint8_t fault;         /* 0 none, 1 non-finite input, 2 implausible angle,
                              3 implausible current, 4 encoder jump,
                              5 non-finite reference, 6 non-finite output */
    uint8_t hold;          /* why it holds (mode 2): 0 not holding, 1 contact lost,
                              2 contact torque, 3 moving torque (collision), 4 speed,
                              5 position (outside [position_min, position_max]) */
} softtouch_output_t;

/* Fills *out with the defaults. */
softtouch_status_t softtouch_config_default(softtouch_config_t *out);
/* Validates *cfg and builds a controller in *ctl. */
softtouch_status_t softtouch_create(softtouch_ctl_t *ctl, const softtouch_config_t *cfg);
/* Starts at rest at the measured motor angle (rad, motor side); clears a fault. */
softtouch_status_t softtouch_reset(softtouch_ctl_t *ctl, float motor_angle);
/* One sample. Writes *out also in fault mode. */
softtouch_status_t softtouch_step(softtouch_ctl_t *ctl, float motor_angle, float current,
                                  float ref_position, float ref_velocity,
                                  softtouch_output_t *out);
/* sizeof(softtouch_ctl_t) as the library was built. */
size_t softtouch_ctl_size(void);

#ifdef __cplusplus
}
#endif

#endif /* SOFTTOUCH_H */
