/* softtouch: sensorless touch and force control of one flexible joint (f32).
 *
 * C entry points of the softtouch-ffi static library (libsofttouch_ffi.a). The
 * controller lives in storage the caller provides (softtouch_ctl_t): nothing is
 * allocated, every call is bounded in time, every pointer is checked for null.
 *
 *   softtouch_config_t cfg;  softtouch_ctl_t ctl;  softtouch_output_t out;
 *   softtouch_config_default(&cfg);           // example drive, Table II gains, 1 kHz
 *   cfg.controller.drive.gear_ratio = 50.0f;  // your drive, any field of the core's config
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

/* The configuration: the core's ControllerConfig for one joint, field for field, with
 * the same names (see the Rust docs of softtouch_core::supervisor::ControllerConfig for
 * every field's meaning and default). A per-joint array is a scalar here, an enum a
 * uint8_t code, a flag a uint8_t 0/1. Field order and types match the library's
 * #[repr(C)] structs; softtouch_config_size() returns sizeof(softtouch_config_t) as the
 * library was built. Start from softtouch_config_default(): the defaults live in the
 * library, not here. */
typedef struct softtouch_drive {
    float rotor_inertia;   /* J_M, kg*m^2 (motor side) */
    float motor_damping;   /* D_M, N*m*s/rad (motor side) */
    float gear_ratio;      /* R_g, motor turns per link turn */
    float torque_constant; /* K_T, N*m/A */
    float stiffness;       /* K_S, N*m/rad (link side) */
    float torsion_damping; /* D_S, N*m*s/rad */
    float link_inertia;    /* J_Ln, kg*m^2 (link side); also the model's inertia */
    float link_damping;    /* D_L, N*m*s/rad */
    float current_limit;   /* A */
} softtouch_drive_t;

typedef struct softtouch_position_gains {
    float k_pp;       /* D-PD position gain, 1/s */
    float k_pd;       /* D-PD torsion-rate gain */
    float f_pd;       /* D-PD velocity feed-forward */
    uint8_t feedback; /* 0 load estimate (D-PD), 1 motor angle (P-PI baseline) */
} softtouch_position_gains_t;

typedef struct softtouch_force_gains {
    float k_fsp1; /* I-PD K_fsP1, 1/s */
    float k_fsd1; /* I-PD K_fsD1 */
    float k_fs2;  /* I-PD K_fs2, rad/(N*m*s^2) */
    float k_fs3;  /* I-PD K_fs3, rad/(N*m*s) */
} softtouch_force_gains_t;

typedef struct softtouch_contact_config { /* the adaptive contact loop (force_law 1) */
    float bandwidth;         /* omega_f, rad/s */
    float max_proportional;  /* cap on k_P */
    float min_stiffness;     /* N*m/rad */
    float estimate_step;     /* N*m */
    float estimate_weight;   /* (0, 1] */
    uint8_t track_stiffness; /* 0/1 */
    float fixed_stiffness;   /* N*m/rad instead of the estimate; 0: none (estimate) */
} softtouch_contact_config_t;

typedef struct softtouch_brake {
    float duration; /* s, 0 = off */
    float gain;     /* gain on the measured speed */
} softtouch_brake_t;

typedef struct softtouch_limits {
    float motor_angle;          /* largest plausible |theta_M|, rad */
    float current_factor;       /* largest plausible |I| / current limit */
    float motor_speed;          /* largest plausible encoder speed, rad/s */
    float force_travel;         /* rad from the touch angle: contact lost */
    float contact_lost_time;    /* s without push: contact lost */
    float contact_filter;       /* s, low-pass of the push for that check */
    float chatter_separations;  /* separations within chatter_window: chatter */
    float chatter_window;       /* s */
    float contact_torque;       /* N*m in force mode: back off (INFINITY: off) */
    float moving_torque;        /* N*m in position mode: back off (INFINITY: off) */
    float backoff;              /* rad */
    float link_speed;           /* rad/s: hold (INFINITY: off) */
    float position_min;         /* lowest allowed estimated link angle, rad (link side);
                                   beyond it the joint holds (hold = 5). -INFINITY: none.
                                   NaN: SOFTTOUCH_ERR_NON_FINITE */
    float position_max;         /* highest allowed, rad; must be above position_min
                                   (else SOFTTOUCH_ERR_OUT_OF_RANGE) */
    float force_speed;          /* largest force-mode speed reference, rad/s (link) */
    float transient_torque;     /* allowed impact torque, N*m (INFINITY: off) */
    float worst_case_stiffness; /* N*m/rad, for transient_torque */
} softtouch_limits_t;

typedef struct softtouch_online_bias { /* the estimate's bias learnt in free space (docs/observers.md) */
    uint8_t enabled;     /* 0/1 */
    float time_constant; /* s, (0, 10] */
    float limit;         /* largest |bias|, N*m (> 0; INFINITY: none) */
    float pose_gradient; /* largest model-error change per rad of motion, N*m/rad (>= 0; INFINITY: none) */
    float deviation;     /* a joint pauses while |low-passed estimate - bias| exceeds it, N*m (> 0; INFINITY: none) */
} softtouch_online_bias_t;

typedef struct softtouch_controller_config {
    float dt;                          /* control period, s (1e-6 .. 0.1) */
    softtouch_drive_t drive;
    double observer_bandwidth;         /* rad/s */
    double speed_bandwidth;            /* speed-loop poles, rad/s */
    uint8_t speed_state_feedback;      /* 0/1: torsion feedback in the speed loop */
    softtouch_position_gains_t position;
    softtouch_force_gains_t force;
    uint8_t force_side;                /* 0 motor, 1 link: side of the I-PD gains */
    uint8_t force_law;                 /* 0 I-PD (the paper's), 1 adaptive */
    softtouch_contact_config_t contact;
    uint8_t force_joint;               /* 1: may switch to force control, 0: position only */
    float force_ref;                   /* F_ref, N*m */
    float switch_threshold;            /* F_th, N*m, same sign as F_ref */
    float onset_fraction;              /* theta_0 capture level / |F_th| */
    uint8_t integrator_init;           /* 0 zero, 1 compensated (eq. 9-10), 2 bumpless */
    softtouch_brake_t brake;
    uint8_t feedforward;               /* 0/1: dynamics feed-forward */
    uint8_t compensate_delay;          /* 0/1: predict the one-sample measurement delay */
    float friction_speed_filter;       /* s, low-pass of the speed the friction model sees */
    uint8_t estimator;                 /* 0 reaction force observer (eq. 5), 1 generalized momentum */
    float momentum_bandwidth;          /* K_O of the momentum observer, rad/s (> 0) */
    softtouch_limits_t limits;
    uint8_t friction_compensation;     /* friction f at: 0 the speed estimate, 1 the speed reference, 2 the estimate with a stiction band */
    float friction_band;               /* half-width of that band, rad/s (0 .. 1) */
    softtouch_online_bias_t online_bias;
} softtouch_controller_config_t;

typedef struct softtouch_model { /* the joint's decoupled model (inertia: drive.link_inertia) */
    float load_torque;   /* constant gravity/load torque, N*m */
    float coulomb;       /* Coulomb friction, N*m */
    float coulomb_speed; /* its smoothing speed, rad/s (> 0) */
} softtouch_model_t;

typedef struct softtouch_config {
    softtouch_controller_config_t controller;
    softtouch_model_t model;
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
                              5 position (outside [position_min, position_max]),
                              6 chatter */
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
/* sizeof(softtouch_config_t) as the library was built. */
size_t softtouch_config_size(void);

#ifdef __cplusplus
}
#endif

#endif /* SOFTTOUCH_H */
