//! Physics checks that could fail (run with `cargo test --release`).

use nalgebra::Vector3;
use softtouch_sim::environment::{PAPER_JOINT, PAPER_TOUCH_ANGLE};
use softtouch_sim::{
    ArmModel, EnvironmentConfig, Plate, SensorOptions, Sim, SimOptions, DEFAULT_PHYSICS_DT, NJ,
};

fn quiet() -> SensorOptions {
    SensorOptions {
        encoder_counts: 0,
        current_noise_rms: 0.0,
        delay_samples: 0,
    }
}

/// Times (s) of the zero crossings of a sampled signal, linearly interpolated.
fn zero_crossings(t: &[f64], x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..x.len() {
        if (x[k - 1] < 0.0) != (x[k] < 0.0) {
            let s = x[k - 1] / (x[k - 1] - x[k]);
            out.push(t[k - 1] + s * (t[k] - t[k - 1]));
        }
    }
    out
}

/// (a) Free oscillation of joint 1 (base yaw: gravity does not act on it; the pitch joints
/// are held by their springs and do not couple at the reference pose), friction and damping
/// of joint 1 removed, motor current zero after a short pulse: the torsion oscillates at the
/// two-inertia resonance `sqrt(K_S (1/J_L + 1/(R_g² J_M)))` with `J_L = H_11`.
#[test]
fn free_oscillation_matches_two_inertia_resonance() {
    let mut model = ArmModel::bundled();
    let j = &mut model.joints[0];
    j.damping = 0.0;
    j.friction = 0.0;
    j.drive.torsion_damping = 0.0;
    j.drive.motor_damping = 0.0;
    let q0 = [0.0; NJ];
    let opts = SimOptions {
        sensor: quiet(),
        initial_pose: q0,
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for k in 0..1500 {
        let mut cmd = hold;
        cmd[0] = if k < 5 { 2.0 } else { 0.0 };
        sim.step(cmd);
        if k >= 50 {
            let g = sim.truth();
            t.push(g.time);
            x.push(g.torsion[0]);
        }
    }
    let z = zero_crossings(&t, &x);
    assert!(z.len() > 20, "{} crossings", z.len());
    let f_meas = (z.len() - 1) as f64 / 2.0 / (z[z.len() - 1] - z[0]);
    let d = model.joint_drives()[0];
    let f_th = d.resonance() / (2.0 * std::f64::consts::PI);
    let err = (f_meas - f_th).abs() / f_th;
    println!(
        "joint1 free oscillation: measured {f_meas:.3} Hz, two-inertia {f_th:.3} Hz, error {:.3} %",
        100.0 * err
    );
    assert!(err < 0.03, "measured {f_meas} Hz vs {f_th} Hz");
    assert!((10.0..30.0).contains(&f_th));
}

/// Load torque `c(q)` by hand: `c_j = −a_j · Σ_{k≥j} (c_k − o_j) × m_k g` from the URDF
/// frames (the model's own forward kinematics, itself checked against rapier's body poses).
fn gravity_by_hand(model: &ArmModel, q: &[f64; NJ]) -> [f64; NJ] {
    let f = model.link_frames(q);
    std::array::from_fn(|j| {
        let a = f[j].rotation * model.joints[j].axis;
        let mut s = Vector3::zeros();
        for k in j..NJ {
            let c = f[k].point(&model.joints[k].com);
            s += (c - f[j].origin).cross(&(model.joints[k].mass * model.gravity));
        }
        -a.dot(&s)
    })
}

/// The gravity torque `c(q)` the rapier multibody holds still with: the sim's holding
/// currents at `q` (probed on rapier worlds) times `R_g K_T`, N·m.
fn rapier_gravity(model: &ArmModel, q: &[f64; NJ]) -> [f64; NJ] {
    let opts = SimOptions {
        initial_pose: *q,
        ..SimOptions::default()
    };
    let sim = Sim::new(model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    std::array::from_fn(|i| {
        let d = &model.joints[i].drive;
        hold[i] * d.gear_ratio * d.torque_constant
    })
}

/// (b) Static joint torques under gravity: rapier's (probed) gravity torque equals the hand
/// formula, and so does the model's (`ArmModel::gravity_torque`, to rounding); at the zero pose it equals the number from the URDF masses; and a sim started in
/// equilibrium holds still with `K_S θ_S = c(q)`.
#[test]
fn gravity_torques_match_hand_formula_and_springs_hold_the_arm() {
    let model = ArmModel::bundled();
    for q in [
        [0.0, 0.0, 0.0],
        [0.4, -0.6, 1.0],
        [-1.0, 0.8, -0.525],
        [0.0, 0.0, 0.3],
    ] {
        let c = rapier_gravity(&model, &q);
        let h = gravity_by_hand(&model, &q);
        let m = model.gravity_torque(&q);
        for j in 0..NJ {
            assert!(
                (m[j] - h[j]).abs() < 1e-9,
                "q {q:?} joint {j}: model {m:?} hand {h:?}"
            );
            let tol = 0.01 * h[j].abs().max(0.5);
            assert!(
                (c[j] - h[j]).abs() < tol,
                "q {q:?} joint {j}: rapier {c:?} hand {h:?}"
            );
        }
    }
    // Zero pose, URDF numbers: forearm 7 kg at x 0.18 m, tool 3 kg at x 0.40 + 0.04 m, both
    // relative to the elbow and to the shoulder (the elbow is straight above the shoulder).
    let c_by_urdf = (7.0 * 0.18 + 3.0 * 0.44) * 9.81;
    let c = model.gravity_torque(&[0.0; NJ]);
    assert!(c[0].abs() < 1e-9, "{c:?}");
    assert!(
        (c[1] - c_by_urdf).abs() < 0.01 * c_by_urdf,
        "{c:?} vs {c_by_urdf}"
    );
    assert!(
        (c[2] - c_by_urdf).abs() < 0.01 * c_by_urdf,
        "{c:?} vs {c_by_urdf}"
    );

    let q = [0.3, -0.4, 0.6];
    let opts = SimOptions {
        sensor: quiet(),
        initial_pose: q,
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    for _ in 0..1000 {
        sim.step(hold);
    }
    let g = sim.truth();
    let c = gravity_by_hand(&model, &q);
    for j in 0..NJ {
        assert!(
            (g.link_angle[j] - q[j]).abs() < 1e-6,
            "drift {:?}",
            g.link_angle
        );
        let ks = model.joints[j].drive.stiffness;
        let spring = ks * g.torsion[j];
        assert!(
            (spring - c[j]).abs() < 0.01 * c[j].abs().max(0.5),
            "joint {j}: {spring} vs {}",
            c[j]
        );
    }
}

/// (c) The plate's static deflection under a known force matches its springs: the tip is
/// held at a fixed depth, the plate settles, and force, plate deflection and indentation
/// follow `K_c`, `K_m` in series. For cardboard the permanent crush follows the hardening
/// law and stays after unloading.
#[test]
fn plate_static_deflection_matches_springs() {
    let model = ArmModel::bundled();
    for env in [
        EnvironmentConfig::concrete(),
        EnvironmentConfig::styrofoam(),
    ] {
        let mut plate = Plate::from_config(&env, &model).unwrap().unwrap();
        let p = plate.params;
        let force = 40.0;
        let depth = force / p.series_stiffness();
        let r = model.tool.radius;
        let c = plate.point + (r - depth) * plate.normal;
        let mut last = Default::default();
        for _ in 0..40_000 {
            last = plate.step(&c, &Vector3::zeros(), r, 1e-4);
        }
        let f = last.force.norm();
        let (u, e, _) = plate.static_response(f);
        assert!((f - force).abs() < 0.01 * force, "force {f}");
        assert!((plate.u - u).abs() < 0.01 * u.abs(), "u {} vs {u}", plate.u);
        assert!(((last.penetration - plate.yielded) - e).abs() < 0.01 * e);
    }
    // Cardboard: push to 60 N (above the 25 N yield), then let go.
    let env = EnvironmentConfig::cardboard();
    let mut plate = Plate::from_config(&env, &model).unwrap().unwrap();
    let p = plate.params;
    let force = 60.0;
    let k_y =
        1.0 / (1.0 / p.contact_stiffness + 1.0 / p.hardening_stiffness + 1.0 / p.mount_stiffness);
    let fy = p.yield_force.unwrap();
    let depth = fy / p.contact_stiffness + fy / p.mount_stiffness + (force - fy) / k_y;
    let r = model.tool.radius;
    // Quasi-static loading (a sudden indentation would over-crush before the mount gives).
    let ramp = 20_000;
    let mut last = Default::default();
    for k in 0..40_000 {
        let s = (k as f64 / ramp as f64).min(1.0);
        let c = plate.point + (r - s * depth) * plate.normal;
        let v = if k < ramp {
            -depth / (ramp as f64 * 1e-4) * plate.normal
        } else {
            Vector3::zeros()
        };
        last = plate.step(&c, &v, r, 1e-4);
    }
    let f = last.force.norm();
    let (u, _, y) = plate.static_response(f);
    assert!((f - force).abs() < 0.01 * force, "force {f}");
    assert!((plate.u - u).abs() < 0.01 * u.abs());
    assert!(
        (plate.yielded - y).abs() < 0.01 * y,
        "yielded {} vs {y}",
        plate.yielded
    );
    let y0 = plate.yielded;
    let away = plate.point + (r + 0.05) * plate.normal;
    for _ in 0..20_000 {
        plate.step(&away, &Vector3::zeros(), r, 1e-4);
    }
    assert!(plate.u.abs() < 1e-6);
    assert_eq!(plate.yielded, y0, "the crush is permanent");
    assert!(y0 > 0.005, "{y0}");
}

/// An open-loop push: the elbow starts `gap` rad above the touch and is driven down with a
/// constant current giving `push` N·m on top of the holding current. Joints 1 and 2 are held
/// by a motor-side PD on the true motor angle (link-side equivalent 2e4 N·m/rad, 200
/// N·m·s/rad; without it the contact reaction would swing the shoulder, which a constant
/// current does not hold). Returns the contact torque at the elbow, sampled every control
/// period for `duration` s.
fn push_run(
    env: EnvironmentConfig,
    physics_dt: f64,
    gap: f64,
    push: f64,
    duration: f64,
) -> (Sim, Vec<f64>) {
    let model = ArmModel::bundled();
    let mut q = softtouch_sim::environment::PAPER_START_POSE;
    q[PAPER_JOINT] = PAPER_TOUCH_ANGLE + gap;
    let opts = SimOptions {
        physics_dt,
        sensor: quiet(),
        initial_pose: q,
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, env, opts).unwrap();
    let hold = sim.holding_current();
    let m0 = sim.truth().motor_angle;
    let d = &model.joints[PAPER_JOINT].drive;
    let n = (duration / opts.control_dt).round() as usize;
    let mut tau = Vec::with_capacity(n);
    for _ in 0..n {
        let g = sim.truth();
        let mut cmd = hold;
        for j in 0..PAPER_JOINT {
            let dj = &model.joints[j].drive;
            let r2 = dj.gear_ratio * dj.gear_ratio;
            let tm = -(2e4 / r2) * (g.motor_angle[j] - m0[j]) - (200.0 / r2) * g.motor_speed[j];
            cmd[j] += tm / dj.torque_constant;
        }
        cmd[PAPER_JOINT] += push / (d.gear_ratio * d.torque_constant);
        sim.step(cmd);
        tau.push(sim.truth().contact_torque[PAPER_JOINT]);
    }
    (sim, tau)
}

fn peak_and_final(tau: &[f64]) -> (f64, f64) {
    let peak = tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    let tail = &tau[tau.len() - 100..];
    (peak, tail.iter().sum::<f64>() / tail.len() as f64)
}

/// (d) Convergence: the open-loop push into concrete gives the same contact torque peak and
/// final value (mean of the last 0.1 s) within 2 % at half the default physics step.
#[test]
fn contact_converges_at_half_the_default_step() {
    // A slow touch (10 mm gap) and a fast one (52 mm gap, ~1.5 rad/s at the touch).
    for gap in [0.02, 0.1] {
        let (_, a) = push_run(
            EnvironmentConfig::concrete(),
            DEFAULT_PHYSICS_DT,
            gap,
            -20.0,
            1.5,
        );
        let (_, b) = push_run(
            EnvironmentConfig::concrete(),
            DEFAULT_PHYSICS_DT / 2.0,
            gap,
            -20.0,
            1.5,
        );
        let (pa, fa) = peak_and_final(&a);
        let (pb, fb) = peak_and_final(&b);
        println!(
            "gap {gap}: dt {DEFAULT_PHYSICS_DT:e}: peak {pa:.3} final {fa:.3}; dt/2: peak {pb:.3} \
             final {fb:.3}; diff peak {:.3} % final {:.3} %",
            100.0 * (pa - pb).abs() / pb,
            100.0 * (fa - fb).abs() / fb.abs()
        );
        assert!(
            fa < -5.0,
            "pushing in the negative direction gives a negative torque: {fa}"
        );
        assert!((pa - pb).abs() < 0.02 * pb, "peak {pa} vs {pb}");
        assert!((fa - fb).abs() < 0.02 * fb.abs(), "final {fa} vs {fb}");
    }
}

/// The sweep that fixed [`DEFAULT_PHYSICS_DT`]: prints peak/final differences against half
/// the step for several candidate steps (`cargo test --release -- --ignored --nocapture`).
#[test]
#[ignore]
fn physics_step_sweep() {
    for (name, env, gap) in [
        ("concrete", EnvironmentConfig::concrete(), 0.02),
        ("concrete (far)", EnvironmentConfig::concrete(), 0.1),
        ("styrofoam", EnvironmentConfig::styrofoam(), 0.02),
        ("cardboard", EnvironmentConfig::cardboard(), 0.02),
    ] {
        for dt in [1e-3, 5e-4, 2.5e-4, 1e-4] {
            let (_, a) = push_run(env, dt, gap, -20.0, 1.5);
            let (_, b) = push_run(env, dt / 2.0, gap, -20.0, 1.5);
            let (pa, fa) = peak_and_final(&a);
            let (pb, fb) = peak_and_final(&b);
            println!(
                "{name}: dt {dt:e}: peak {pa:.3} vs {pb:.3} ({:.3} %), final {fa:.3} vs {fb:.3} ({:.3} %)",
                100.0 * (pa - pb).abs() / pb,
                100.0 * (fa - fb).abs() / fb.abs()
            );
        }
    }
}

/// The push lands where the springs say: at rest on concrete, the plate's deflection is
/// `−F/K_m` and the contact torque is `−L F` (lever L ⟂ normal).
#[test]
fn pushing_arm_deflects_plate_as_its_springs_say() {
    let (sim, _) = push_run(
        EnvironmentConfig::concrete(),
        DEFAULT_PHYSICS_DT,
        0.01,
        -20.0,
        2.0,
    );
    let g = sim.truth();
    let plate = sim.plate().unwrap();
    let f = Vector3::from(g.contact_force).norm();
    let (u, e, _) = plate.static_response(f);
    assert!(f > 10.0, "{f}");
    assert!(
        (g.plate_deflection - u).abs() < 0.01 * u.abs(),
        "{} vs {u}",
        g.plate_deflection
    );
    assert!(
        (g.penetration - e).abs() < 0.01 * e,
        "{} vs {e}",
        g.penetration
    );
    let lever = 0.52;
    let tau = g.contact_torque[PAPER_JOINT];
    assert!(
        (tau + lever * f).abs() < 0.01 * lever * f,
        "{tau} vs {}",
        -lever * f
    );
}

/// (e) Reproducibility: the same seed gives the same sensor stream bit for bit; another seed
/// gives other noise (but the same quantised angles when the noise is only on currents).
#[test]
fn same_seed_same_sensors_other_seed_other_noise() {
    let model = ArmModel::bundled();
    let run = |seed: u64| {
        let opts = SimOptions {
            seed,
            ..SimOptions::default()
        };
        let mut sim = Sim::new(&model, EnvironmentConfig::concrete(), opts).unwrap();
        let mut cmd = sim.holding_current();
        cmd[PAPER_JOINT] -= 0.2;
        (0..300).map(|_| sim.step(cmd)).collect::<Vec<_>>()
    };
    let a = run(7);
    let b = run(7);
    let c = run(8);
    assert_eq!(a, b);
    assert!(a.iter().zip(&c).any(|(x, y)| x.current != y.current));
    assert!(a
        .iter()
        .zip(&c)
        .all(|(x, y)| x.motor_angle == y.motor_angle));
    let q = 2.0 * std::f64::consts::PI / (1u64 << 17) as f64;
    for s in &a {
        for m in s.motor_angle {
            let n = m / q;
            assert!((n - n.round()).abs() < 1e-6, "not a whole count: {n}");
        }
    }
    // Noise level: measured minus actual current has the configured rms.
    let opts = SimOptions {
        seed: 3,
        sensor: SensorOptions {
            delay_samples: 0,
            ..SensorOptions::default()
        },
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    let mut sq = 0.0;
    let n = 2000;
    for _ in 0..n {
        let s = sim.step(hold);
        let g = sim.truth();
        sq += (s.current[1] - g.current[1]).powi(2);
    }
    let rms = (sq / n as f64).sqrt();
    assert!((rms - 0.01).abs() < 0.001, "rms {rms}");
}

/// One control sample of delay: a step in the current command shows in the measured
/// current one period later than in the true current.
#[test]
fn measurements_are_one_sample_late() {
    let model = ArmModel::bundled();
    let opts = SimOptions {
        sensor: SensorOptions {
            current_noise_rms: 0.0,
            ..SensorOptions::default()
        },
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    let mut cmd = hold;
    cmd[0] = 1.0;
    let s1 = sim.step(cmd);
    let t1 = sim.truth();
    let s2 = sim.step(cmd);
    assert!(
        (s1.current[0] - hold[0]).abs() < 1e-12,
        "first sample is the old state"
    );
    assert!(t1.current[0] > 0.9);
    assert!((s2.current[0] - t1.current[0]).abs() < 1e-12);
}

/// A short bounce on a stiff surface (K_en = 1e6 N·m/rad, `SurfaceParams::for_joint_stiffness`):
/// the elbow is pushed down for 30 ms from 0.02 rad above the touch, then the push stops
/// and it bounces off. Sampling the truth at every physics step (control period = physics
/// step) checks the sim's physics-rate statistics exactly; the 1 kHz view (every 20th
/// sample) misses part of the peak.
#[test]
fn physics_rate_peak_and_short_bounces_are_tracked() {
    use softtouch_sim::SurfaceParams;
    let model = ArmModel::bundled();
    let surface = SurfaceParams::for_joint_stiffness(1e6, &model).unwrap();
    let env = EnvironmentConfig::custom(surface);
    let k = env.touch_stiffness(&model).unwrap().unwrap();
    assert!((k - 1e6).abs() < 1e-6 * 1e6, "K_en {k}");
    let dt = 5e-5;
    let mut q = softtouch_sim::environment::PAPER_START_POSE;
    q[PAPER_JOINT] = PAPER_TOUCH_ANGLE + 0.02;
    let opts = SimOptions {
        control_dt: dt,
        physics_dt: dt,
        sensor: quiet(),
        initial_pose: q,
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&model, env, opts).unwrap();
    let hold = sim.holding_current();
    let m0 = sim.truth().motor_angle;
    let d = &model.joints[PAPER_JOINT].drive;
    let n = (0.3 / dt).round() as usize;
    let (mut force, mut tau) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let g = sim.truth();
        let mut cmd = hold;
        for j in 0..PAPER_JOINT {
            let dj = &model.joints[j].drive;
            let r2 = dj.gear_ratio * dj.gear_ratio;
            let tm = -(2e4 / r2) * (g.motor_angle[j] - m0[j]) - (200.0 / r2) * g.motor_speed[j];
            cmd[j] += tm / dj.torque_constant;
        }
        if (k as f64) * dt < 0.03 {
            cmd[PAPER_JOINT] -= 20.0 / (d.gear_ratio * d.torque_constant);
        }
        sim.step(cmd);
        let g = sim.truth();
        force.push(g.contact_force.iter().any(|f| *f != 0.0));
        tau.push(g.contact_torque[PAPER_JOINT]);
    }
    let st = *sim.contact_stats();
    // Count by hand from every physics step.
    let first = force.iter().position(|c| *c).expect("it touches");
    let mut seps = 0;
    let mut apart = 0;
    for w in force[first..].windows(2) {
        if w[0] && !w[1] {
            seps += 1;
        }
    }
    for c in &force[first..] {
        if !c {
            apart += 1;
        }
    }
    let contact_steps = force[first..].iter().take_while(|c| **c).count();
    println!(
        "first contact {:?} s, first contact lasts {} steps ({:.1} ms), separations {}, apart {:.4} s",
        st.first_contact_time,
        contact_steps,
        contact_steps as f64 * dt * 1e3,
        st.separations,
        st.separated_time
    );
    assert!(seps >= 1, "it bounces");
    assert_eq!(st.separations, seps);
    assert!((st.separated_time - apart as f64 * dt).abs() < 1e-9);
    // The truth after step k is the contact of the physics step that started at k dt.
    assert!((st.first_contact_time.unwrap() - first as f64 * dt).abs() < 1e-9);
    assert!(
        contact_steps as f64 * dt < 0.01,
        "a bounce shorter than 10 ms"
    );
    let peak = tau.iter().fold(0.0f64, |a, t| a.max(t.abs()));
    assert_eq!(st.peak_contact_torque[PAPER_JOINT], peak);
    // What a 1 kHz log would show, for each of the 20 phases of its samples: the worst
    // misses more than 10 % of a 3 ms half-sine.
    let log_peak = |phase: usize| {
        tau.iter()
            .skip(phase)
            .step_by(20)
            .fold(0.0f64, |a, t| a.max(t.abs()))
    };
    let worst = (0..20).map(log_peak).fold(f64::INFINITY, f64::min);
    println!(
        "peak {peak:.1} N·m, 1 kHz samples {:.1} N·m, worst phase {worst:.1} N·m",
        log_peak(19)
    );
    assert!(peak > 1.1 * worst, "{peak} vs {worst}");
}

#[test]
fn surface_for_a_joint_stiffness_has_it() {
    use softtouch_sim::SurfaceParams;
    let model = ArmModel::bundled();
    for k_en in [1e2, 1e3, 5.07e4, 1e5, 1e6, 1e7] {
        let p = SurfaceParams::for_joint_stiffness(k_en, &model).unwrap();
        let k = EnvironmentConfig::custom(p)
            .touch_stiffness(&model)
            .unwrap()
            .unwrap();
        assert!((k - k_en).abs() <= 0.01 * k_en, "{k_en}: {k}");
        // Nearly rigid plate: the contact is 99 % of the compliance.
        assert!(p.mount_stiffness >= 100.0 * p.contact_stiffness * 0.999);
        assert!(p.yield_force.is_none() && p.contact_damping > 0.0);
    }
    for bad in [0.0, -1e3, f64::NAN, f64::INFINITY] {
        assert!(
            SurfaceParams::for_joint_stiffness(bad, &model).is_err(),
            "{bad}"
        );
    }
}
