//! The predicted touch ([`softtouch_core::predict`]) of an elbow-like joint over surface
//! stiffness, for the paper's I-PD and the adaptive contact loop.
//! `cargo run --release -p softtouch-core --example predict`

use softtouch_core::predict::{predict_touch, TouchSpec};
use softtouch_core::supervisor::{ControllerConfig, ForceLaw};
use softtouch_core::JointDrive;

fn main() {
    // the bundled arm's elbow (urdf/arm3.drive.toml), J_L at the touch pose
    let drive = JointDrive {
        rotor_inertia: 0.6e-4,
        motor_damping: 1e-4,
        gear_ratio: 100.0,
        torque_constant: 0.45,
        stiffness: 8e3,
        torsion_damping: 3.2,
        link_inertia: 0.91,
        link_damping: 0.5,
        current_limit: 6.0,
    };
    let bw: f64 = std::env::var("BW")
        .ok()
        .map_or(30.0, |v| v.parse().unwrap());
    println!(
        "{:<9} {:>7} {:>5} {:>7} {:>7} {:>7} {:>9}",
        "law", "K_en", "v", "switch", "settle", "peak", "overshoot"
    );
    for (name, law) in [("i-pd", ForceLaw::IPd), ("adaptive", ForceLaw::Adaptive)] {
        for k_en in [1e2, 1e3, 1e4, 1e5, 1e6] {
            for v in [0.25, 1.0] {
                let mut c = ControllerConfig::new(1e-3, [drive]);
                c.force_law = law;
                c.contact.bandwidth = bw;
                let zeta = 0.05;
                let d_en = 2.0 * zeta * (k_en * drive.link_inertia).sqrt();
                let p = predict_touch(&c, &TouchSpec::new(k_en, d_en, -v)).unwrap();
                let f = |x: Option<f64>| x.map_or("never".to_string(), |v| format!("{v:.3}"));
                println!(
                    "{:<9} {:>7.0e} {:>5} {:>7} {:>7} {:>7.1} {:>9.3}",
                    name,
                    k_en,
                    v,
                    f(p.switch_s),
                    f(p.settle_s),
                    p.peak,
                    p.overshoot
                );
            }
        }
    }
}
