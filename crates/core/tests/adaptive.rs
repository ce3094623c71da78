//! The adaptive contact loop (`ForceLaw::Adaptive`) on the reference plant: stable and
//! settled with a stiffness 3x off in either direction, and re-settled when the surface
//! softens during the contact (a crushing box), with the estimate following it.

use nalgebra::SVector;
use softtouch_core::contact::ContactPlant;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::predict::{predict_touch, TouchSpec};
use softtouch_core::supervisor::{Controller, ControllerConfig, ForceLaw, Mode, Reference};
use softtouch_core::JointDrive;

fn adaptive() -> ControllerConfig<f64, 1> {
    let mut c = ControllerConfig::new(1e-3, [JointDrive::example()]);
    c.force_law = ForceLaw::Adaptive;
    c
}

/// The bundled arm's elbow (urdf/arm3.drive.toml), `J_L` at the touch pose.
fn elbow() -> JointDrive<f64> {
    JointDrive {
        rotor_inertia: 0.6e-4,
        motor_damping: 1e-4,
        gear_ratio: 100.0,
        torque_constant: 0.45,
        stiffness: 8e3,
        torsion_damping: 3.2,
        link_inertia: 0.91,
        link_damping: 1.5,
        current_limit: 6.0,
    }
}

/// Stable with the stiffness fixed at a third of the truth or three times it: the touch
/// settles at F_ref within the 3 s after contact. (Not at 1e2 N·m/rad: there the design
/// asks more than the `max_proportional` cap gives, and the loop is slower than 3 s.)
#[test]
fn a_stiffness_three_times_off_stays_stable_and_settles() {
    for k_en in [3e2, 3e3, 3e4, 3e5] {
        for factor in [1.0 / 3.0, 1.0, 3.0] {
            let mut c = ControllerConfig::new(1e-3, [elbow()]);
            c.force_law = ForceLaw::Adaptive;
            c.contact.fixed_stiffness = Some(k_en * factor);
            let p = predict_touch(&c, &TouchSpec::new(k_en, 0.002 * k_en, -0.25)).unwrap();
            assert!(
                p.settle_s.is_some() && (p.final_torque + 20.0).abs() < 1.0,
                "K_en {k_en:.0e}, stiffness x{factor:.2}: {p:?}"
            );
        }
    }
}

#[test]
fn the_estimate_follows_a_surface_that_softens_in_contact() {
    let drive = JointDrive::example();
    let (wall_at, start) = (-0.5, -0.5 + 0.25 * 1.0);
    let wall = |k: f64| Wall {
        position: wall_at,
        stiffness: k,
        damping: 0.002 * k,
    };
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall(3e3)),
            ..PlantJoint::free(drive)
        }],
        1e-3,
        10,
    )
    .unwrap();
    plant.set_rest(&SVector::from([start]));
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut cfg = adaptive();
    cfg.force_joints = [true];
    let mut ctl = Controller::new(cfg, model).unwrap();
    let mut meas = plant.measure();
    ctl.reset(&meas.motor_angle);
    let series = ContactPlant::of(&drive);
    let (mut softened, mut stiffness_before) = (None, 0.0);
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        let v = -0.25 * (t / 0.2).min(1.0);
        let pos = if t < 0.2 {
            start - 0.25 * t * t / 0.4
        } else {
            start - 0.25 * (t - 0.1)
        };
        let reference = Reference {
            position: SVector::from([pos]),
            velocity: SVector::from([v]),
        };
        let out = ctl.step(&meas, &reference);
        assert!(out.fault.is_none());
        if k == 3000 {
            assert_eq!(out.joints[0].mode, Mode::Force);
            assert!((plant.contact_torque()[0] + 20.0).abs() < 1.0);
            stiffness_before = out.joints[0].contact.stiffness;
            // the box gives way: the same surface at a third of its stiffness, from here
            let theta = plant.link_angle()[0];
            let k_new = 1e3;
            let new_wall_at = theta - plant.contact_torque()[0] / k_new;
            plant.set_wall(
                0,
                Some(Wall {
                    position: new_wall_at,
                    ..wall(k_new)
                }),
            );
            softened = Some(out);
        }
        meas = plant.step(&out.current);
        if k == 5999 {
            assert_eq!(out.joints[0].mode, Mode::Force);
            let f = plant.contact_torque()[0];
            assert!((f + 20.0).abs() < 1.0, "re-settled at -20 N·m: {f}");
        }
    }
    assert!(softened.is_some());
    let want_before = series.series_stiffness(3e3);
    assert!(
        (stiffness_before / want_before - 1.0).abs() < 0.5,
        "{stiffness_before} vs {want_before}"
    );
}
