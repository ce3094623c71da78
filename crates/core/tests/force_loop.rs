//! The I-PD force loop with a fast speed loop against a spring wall matches eq. 6.
//!
//! A kinematic joint (ideal actuator, speed loop a first-order lag of 5000 rad/s) pushes
//! a linear spring; the I-PD (the crate's `ForceController`) sees the exact force. The
//! measured settling time and overshoot are compared with `design::analyze_force_loop`.

use softtouch_core::design::analyze_force_loop;
use softtouch_core::force::{ForceController, ForceGains, ForceSide};

fn step_response(k_en: f64, side: ForceSide) -> (f64, f64) {
    let gear = 100.0;
    let dt = 1e-4;
    let speed_bw = 5000.0;
    let f_ref = -20.0;
    let mut fc = ForceController::new(ForceGains::default(), side, gear, 1e9, dt).unwrap();
    fc.start(0.0, 0.0);
    let scale = fc.scale();
    let (mut theta, mut omega_link) = (0.0f64, 0.0f64);
    let horizon = 60.0;
    let n = (horizon / dt) as usize;
    let (mut last_out, mut peak) = (0.0, 0.0f64);
    for k in 0..n {
        let force = k_en * theta; // the spring: negative when pushed in
        let terms = fc.step(f_ref, force, theta, omega_link);
        // speed loop: first-order lag of the link speed towards ω_ref (side units / scale)
        let target = terms.output / scale;
        omega_link += (target - omega_link) * (speed_bw * dt);
        theta += omega_link * dt;
        let y = force / f_ref;
        peak = peak.max(y);
        if (y - 1.0).abs() > 0.02 {
            last_out = k as f64 * dt;
        }
    }
    (last_out, (peak - 1.0).max(0.0))
}

#[test]
fn settling_and_overshoot_match_eq6_from_1e2_to_1e5() {
    for side in [ForceSide::Motor, ForceSide::Link] {
        let stiffnesses: &[f64] = match side {
            ForceSide::Motor => &[1e2, 1e3, 1e4, 1e5],
            // Link side: the paper's K_fs3 makes the feedback loop faster than any real
            // speed loop past ~1e3 N·m/rad; with the ideal 5000 rad/s lag it still holds.
            ForceSide::Link => &[1e2, 1e3, 1e4],
        };
        for &k_en in stiffnesses {
            let a = analyze_force_loop(&ForceGains::default(), k_en, side, 100.0, 5000.0).unwrap();
            let (ts, os) = step_response(k_en, side);
            println!(
                "{side:?} K_en {k_en:.0e}: ζ {:.3} ω_n {:.3}; settling {ts:.3} s (eq. 6: {:.3}), overshoot {:.4} (eq. 6: {:.4})",
                a.damping, a.natural_frequency, a.settling_time, os, a.overshoot
            );
            assert!(
                (ts - a.settling_time).abs() <= 0.03 * a.settling_time,
                "settling {ts} vs {}",
                a.settling_time
            );
            assert!(
                (os - a.overshoot).abs() <= 0.01 + 0.03 * a.overshoot,
                "overshoot {os} vs {}",
                a.overshoot
            );
        }
    }
}
