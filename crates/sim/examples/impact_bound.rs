//! How low an impact peak any controller could reach, per grid cell: the passive
//! two-inertia joint of [`softtouch_sim::impact::PassiveImpact`] (the model of the grid's
//! impact floor) until a detection time `t_d` after first contact, then the motor
//! retracting at the drive's full torque (current limit) until the contact torque has
//! peaked. Printed for `t_d` = the floor's (the true torque passes |F_th|, plus one period
//! and the sensor delay) and `t_d` = the switch of a given method's run (`METHOD`, default
//! adaptive), beside that run's peak, all over `max(|F_ref|, floor)`. If even the first is
//! above 1.10 the peak criterion cannot be met by any law; if the second is, the lag of the
//! detection decides the peak, not the law after the switch.
//! `cargo run --release -p softtouch-sim --example impact_bound -- [K,...] [V,...]`

use softtouch_sim::environment::contact_physics_dt;
use softtouch_sim::impact::PassiveImpact;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

/// The largest contact torque (N·m) with full retract (`retract` N·m, link side) from `t_d` s.
fn bounded_peak(p: &PassiveImpact, v: f64, t_d: f64, retract: f64) -> f64 {
    let h = 1e-6;
    let force = |x: &[f64; 6]| {
        let d = x[2] - x[4];
        if d <= 0.0 {
            0.0
        } else {
            (p.contact_stiffness * d + p.contact_damping * (x[3] - x[5])).max(0.0)
        }
    };
    let der = |x: &[f64; 6], u: f64| -> [f64; 6] {
        let f = force(x);
        let ts = p.joint_stiffness * (x[0] - x[2]) + p.joint_damping * (x[1] - x[3]);
        [
            x[1],
            (u - ts - p.motor_damping * (x[1] - v)) / p.motor_inertia,
            x[3],
            (ts - p.link_damping * (x[3] - v) - f) / p.link_inertia,
            x[5],
            (f - p.mount_stiffness * x[4] - p.mount_damping * x[5]) / p.plate_inertia,
        ]
    };
    let mut x = [0.0, v, 0.0, v, 0.0, 0.0];
    let mut peak = 0.0f64;
    for k in 0..2_000_000 {
        let t = k as f64 * h;
        let f = force(&x);
        peak = peak.max(f);
        if k > 0 && f <= 0.0 && x[2] - x[4] <= 0.0 {
            break;
        }
        let u = if t >= t_d { -retract } else { 0.0 };
        let add = |a: &[f64; 6], b: &[f64; 6], s: f64| -> [f64; 6] {
            std::array::from_fn(|i| a[i] + s * b[i])
        };
        let k1 = der(&x, u);
        let k2 = der(&add(&x, &k1, h / 2.0), u);
        let k3 = der(&add(&x, &k2, h / 2.0), u);
        let k4 = der(&add(&x, &k3, h), u);
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        // stop once the force has clearly passed its peak after the retract started
        if t > t_d && f < 0.5 * peak {
            break;
        }
    }
    peak
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let list = |i: usize, d: &str| -> Vec<f64> {
        args.get(i)
            .map_or(d, |s| s.as_str())
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let method: Method = std::env::var("METHOD")
        .unwrap_or("adaptive".into())
        .parse()
        .unwrap();
    let model = ArmModel::bundled();
    println!(
        "{:>7} {:>5} {:>8} {:>8} {:>10} {:>10} {:>8}",
        "K_en", "v", "t_th ms", "t_sw ms", "best@th", "best@sw", "run"
    );
    for k_en in list(1, "1e2,1e3,1e4,1e5,1e6") {
        for v in list(2, "0.25,0.5,1.0") {
            let cfg = ScenarioConfig {
                env: EnvName::Custom,
                custom: SurfaceParams::for_joint_stiffness(k_en, &model)
                    .unwrap()
                    .into(),
                physics_dt: contact_physics_dt(&model, k_en, 1e-3),
                method,
                approach_speed: -v,
                ..Default::default()
            };
            let env = cfg.environment();
            let p = PassiveImpact::new(&model, &env).unwrap().unwrap();
            if k_en == 1e2 && v == 0.25 {
                eprintln!(
                    "J_L {:.3} kg·m², J_M R_g² {:.3} kg·m², K_S {} N·m/rad",
                    p.link_inertia, p.motor_inertia, p.joint_stiffness
                );
            }
            let fr = cfg.force_ref.abs();
            let th = cfg.switch_threshold.abs();
            let d = &model.joint_drives()[softtouch_sim::environment::PAPER_JOINT];
            let retract = d.current_limit * d.torque_constant * d.gear_ratio;
            // the floor's detection time: F passes |F_th| (passive), plus 2 control periods
            let mut t_th = f64::INFINITY;
            {
                let mut lo = 0.0;
                let mut hi = 2.0;
                // passive peak up to t: bisection on "peak before t reaches th"
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    // with retract at a huge time the run is passive
                    let pk = bounded_peak_until(&p, v, mid);
                    if pk >= th {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                if hi < 2.0 {
                    t_th = hi;
                }
            }
            let blind = cfg.control_dt * 2.0;
            let r = softtouch_sim::run(&model, &cfg).unwrap();
            let m = r.metrics;
            let floor = m.floor_ratio.unwrap_or(0.0).max(1.0) * fr;
            let t_sw = m.switch_s.unwrap_or(f64::NAN) - m.first_contact_s.unwrap_or(f64::NAN);
            // no threshold crossing: the passive contact never reaches |F_th| (the
            // controller pushes it there), so the floor's detection time does not exist
            let best_th = if t_th.is_finite() {
                format!("{:.2}", bounded_peak(&p, v, t_th + blind, retract) / floor)
            } else {
                "-".to_string()
            };
            let t_th = if t_th.is_finite() {
                format!("{:.1}", (t_th + blind) * 1e3)
            } else {
                "-".to_string()
            };
            let best_sw = bounded_peak(&p, v, t_sw, retract);
            println!(
                "{k_en:7.0e} {v:5} {t_th:>8} {:8.1} {best_th:>10} {:10.2} {:8.2}",
                t_sw * 1e3,
                best_sw / floor,
                m.peak_ratio.unwrap_or(0.0) * fr / floor
            );
        }
    }
}

/// The passive peak over `[0, t]`, N·m.
fn bounded_peak_until(p: &PassiveImpact, v: f64, t: f64) -> f64 {
    // passive (no retract) but stopped at t: retract of zero from t, peak tracked only to t
    let h = 1e-6;
    let mut x = [0.0, v, 0.0, v, 0.0, 0.0];
    let mut peak = 0.0f64;
    let n = (t / h) as usize;
    for _ in 0..n {
        let d = x[2] - x[4];
        let f = if d <= 0.0 {
            0.0
        } else {
            (p.contact_stiffness * d + p.contact_damping * (x[3] - x[5])).max(0.0)
        };
        peak = peak.max(f);
        let ts = p.joint_stiffness * (x[0] - x[2]) + p.joint_damping * (x[1] - x[3]);
        let a = [
            x[1],
            (-ts - p.motor_damping * (x[1] - v)) / p.motor_inertia,
            x[3],
            (ts - p.link_damping * (x[3] - v) - f) / p.link_inertia,
            x[5],
            (f - p.mount_stiffness * x[4] - p.mount_damping * x[5]) / p.plate_inertia,
        ];
        x = std::array::from_fn(|i| x[i] + h * a[i]);
    }
    peak
}
