//! The state and disturbance observer converges to the reference plant's true state.

use nalgebra::SVector;
use softtouch_core::observer::{JointObserver, ObserverConfig};
use softtouch_core::plant::{PlantJoint, ReferencePlant};
use softtouch_core::JointDrive;

#[test]
fn converges_to_true_load_angle_speed_and_disturbance() {
    let drive = JointDrive::example();
    let load = 12.0; // N·m, unknown to the observer
    let dt = 1e-3;
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            load_torque: load,
            ..PlantJoint::free(drive)
        }],
        dt,
        10,
    )
    .unwrap();
    plant.set_rest(&SVector::from([0.2]));
    let mut obs = JointObserver::new(
        &drive,
        &ObserverConfig {
            bandwidth: 300.0,
            dt,
        },
    )
    .unwrap();
    // Wrong start: no load assumed.
    obs.reset(plant.measure().motor_angle[0], 0.0);
    let mut worst_after = [0.0f64; 3];
    let mut initial_error = 0.0;
    for k in 0..500 {
        let t = k as f64 * dt;
        // A current that holds the load on average and shakes the joint.
        let i = load / (drive.gear_ratio * drive.torque_constant) + 0.5 * (40.0 * t).sin();
        let m = plant.step(&SVector::from([i]));
        let e = obs.update(m.motor_angle[0], m.current[0]);
        if k == 0 {
            initial_error = (e.load_torque - load).abs();
        }
        if t >= 0.1 {
            worst_after[0] = worst_after[0].max((e.link_angle - plant.link_angle()[0]).abs());
            worst_after[1] = worst_after[1].max((e.link_speed - plant.link_speed()[0]).abs());
            worst_after[2] = worst_after[2].max((e.load_torque - load).abs());
        }
    }
    println!("initial load error {initial_error:.2} N·m; after 0.1 s: angle {:.2e} rad, speed {:.2e} rad/s, load {:.2e} N·m",
        worst_after[0], worst_after[1], worst_after[2]);
    assert!(
        initial_error > 5.0,
        "the test must start far from the truth"
    );
    assert!(worst_after[0] < 1e-5, "load angle error {}", worst_after[0]);
    assert!(worst_after[1] < 1e-3, "load speed error {}", worst_after[1]);
    assert!(
        worst_after[2] < 0.05,
        "disturbance error {}",
        worst_after[2]
    );
}

#[test]
fn f32_observer_tracks_f64_observer() {
    let drive = JointDrive::example();
    let cfg = ObserverConfig::default();
    let mut a = JointObserver::<f64>::new(&drive, &cfg).unwrap();
    let mut b = JointObserver::<f32>::new(&drive.cast(), &cfg).unwrap();
    a.reset(10.0, 0.0);
    b.reset(10.0, 0.0);
    let mut worst = 0.0f64;
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let angle = 10.0 + 2.0 * (3.0 * t).sin();
        let current = 0.3 * (7.0 * t).cos();
        let ea = a.update(angle, current);
        let eb = b.update(angle as f32, current as f32);
        worst = worst.max((ea.link_angle - eb.link_angle as f64).abs());
    }
    assert!(worst < 1e-4, "f32 vs f64 link angle {worst}");
}
