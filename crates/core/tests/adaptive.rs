//! The adaptive contact loop (`ForceLaw::Adaptive`) on the reference plant: stable and
//! settled with a stiffness 3x off in either direction, and re-settled when the surface
//! softens during the contact (a crushing box), with the estimate following it.

mod common;

use common::*;
use nalgebra::SVector;
use softtouch_core::contact::ContactPlant;
use softtouch_core::dynamics::LinkChain;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::predict::{predict_touch, TouchSpec};
use softtouch_core::supervisor::{Controller, ControllerConfig, ForceLaw, Mode, Reference};
use softtouch_core::{example, JointDrive};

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
    let mut cfg = touch_config();
    cfg.force_law = ForceLaw::Adaptive;
    let drive = cfg.drives[0];
    let mut p = plant(3e3);
    let mut ctl = Controller::new(cfg, model(&drive)).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let series = ContactPlant::of(&drive);
    let (mut before, mut after) = (0.0, 0.0);
    for k in 0..9000 {
        let out = ctl.step(&meas, &approach(k as f64 * DT));
        assert!(out.fault.is_none());
        if k == 5000 {
            assert_eq!(out.joints[0].mode, Mode::Force);
            assert!((p.contact_torque()[0] + 20.0).abs() < 1.0);
            before = out.joints[0].contact.stiffness;
            // the box gives way: the same surface at a third of its stiffness
            p.set_wall(
                0,
                Some(Wall {
                    position: WALL,
                    stiffness: 1e3,
                    damping: 2.0,
                }),
            );
        }
        meas = p.step(&out.current);
        if k == 8999 {
            assert_eq!(out.joints[0].mode, Mode::Force);
            let f = p.contact_torque()[0];
            assert!((f + 20.0).abs() < 1.0, "re-settled at -20 N·m: {f}");
            after = out.joints[0].contact.stiffness;
        }
    }
    let (want_before, want_after) = (series.series_stiffness(3e3), series.series_stiffness(1e3));
    println!("stiffness estimate {before:.0} -> {after:.0} N·m/rad (true {want_before:.0} -> {want_after:.0})");
    // The switch's secant reads stiff (the safe side: a slower loop): the approach slows
    // after the onset while the link's inertia still loads the surface (1.49x measured).
    let first = before / want_before;
    assert!((1.0..1.6).contains(&first), "{before} vs {want_before}");
    assert!(
        (after / want_after - 1.0).abs() < 0.3,
        "{after} vs {want_after}"
    );
}

/// The speed loop's integrator in series with a stiff surface: the paper's I-PD is
/// predicted to take seconds where the adaptive loop takes a fraction of one.
#[test]
fn the_paper_i_pd_is_predicted_slow_on_a_stiff_surface() {
    let spec = TouchSpec::new(1e5, 30.0, -0.25);
    let mut c = ControllerConfig::new(1e-3, [elbow()]);
    let ipd = predict_touch(&c, &spec).unwrap();
    c.force_law = ForceLaw::Adaptive;
    let adaptive = predict_touch(&c, &spec).unwrap();
    let fast = adaptive.settle_s.unwrap();
    assert!(fast < 0.5, "{adaptive:?}");
    assert!(ipd.settle_s.is_none_or(|s| s > 5.0 * fast), "{ipd:?}");
}

/// A biased estimate marks a contact onset in free space (a load the model does not know,
/// read as 5 N·m of push: over the 3 N·m onset level, under `F_th`), so the approach slows
/// after it; the joint must still end where its reference stops, the travel the slowdown
/// took back made up after it.
#[test]
fn an_onset_in_free_space_leaves_no_position_error() {
    let mut cfg = touch_config();
    cfg.force_law = ForceLaw::Adaptive;
    let drive = cfg.drives[0];
    let mut p = ReferencePlant::new(
        [PlantJoint {
            load_torque: -5.0,
            ..PlantJoint::free(drive)
        }],
        DT,
        10,
    )
    .unwrap();
    p.set_rest(&SVector::from([START]));
    let mut ctl = Controller::new(cfg, model(&drive)).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let goal = START - 0.2;
    let mut largest_lag: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * DT;
        let mut r = approach(t);
        if r.position[0] <= goal {
            r = Reference {
                position: SVector::from([goal]),
                velocity: SVector::zeros(),
            };
        }
        let out = ctl.step(&meas, &r);
        assert_eq!(out.joints[0].mode, Mode::Position);
        assert!(out.joints[0].external_torque < -3.0 || t < 0.2);
        meas = p.step(&out.current);
        largest_lag = largest_lag.max(p.link_angle()[0] - r.position[0]);
    }
    // without the slowdown the joint follows within 2 mrad; it lagged by more
    assert!(largest_lag > 0.005, "{largest_lag}");
    let end = p.link_angle()[0];
    assert!((end - goal).abs() < 1e-3, "{end} vs {goal}");
}

/// The firmware's 3-DOF touch (`firmware/src/scenarios.rs`), on the host in f32: the core's
/// test arm ([`example::arm3`]) on the reference plant, each joint with its `H_ii` at the
/// start pose, its gravity load and its Coulomb friction; the base yaw approaches a
/// 1e4 N·m/rad wall at 0.25 rad/s and pushes with F_ref = -20 N·m. Its link is light
/// against its motor (`J_L` = 0.917 kg·m² against `J_M R_g²` = 3.0), so the speed loop's
/// placement gives it a torsion-rate gain of -634 N·m·s/rad, which the contact loop must
/// not keep (`contact::torsion_rate_gain`): with it the yaw bounced off the wall 0.16 s
/// after the contact and held on `ContactLost`.
#[test]
fn the_arms_light_yaw_settles_without_bouncing_off() {
    const WALL32: f32 = -0.5;
    let start = [WALL32 + 0.25 * 3.3, 0.3, -0.6];
    let chain: LinkChain<f32, 3> = example::arm3::<f32>().unwrap();
    let q0 = SVector::<f32, 3>::from(start);
    let h = chain.mass_matrix(&q0);
    let zero = SVector::<f32, 3>::zeros();
    let gravity = chain.inverse_dynamics(&q0, &zero, &zero);
    let mut drives = [JointDrive::<f64>::example().cast::<f32>(); 3];
    for (i, d) in drives.iter_mut().enumerate() {
        d.link_inertia = h[(i, i)];
    }
    let mut joints = [PlantJoint::free(drives[0]); 3];
    for (i, j) in joints.iter_mut().enumerate() {
        *j = PlantJoint {
            load_torque: gravity[i],
            coulomb: example::ARM3_COULOMB[i] as f32,
            coulomb_speed: example::ARM3_COULOMB_SPEED as f32,
            ..PlantJoint::free(drives[i])
        };
    }
    let k_en = 1e4;
    joints[0].wall = Some(Wall {
        position: WALL32,
        stiffness: k_en,
        damping: 0.002 * k_en,
    });
    let mut plant = ReferencePlant::new(joints, 1e-3, 10).unwrap();
    plant.set_rest(&q0);
    let mut cfg = ControllerConfig::<f32, 3>::new(1e-3, drives);
    cfg.force_joints = [true, false, false];
    cfg.force_law = ForceLaw::Adaptive;
    let mut ctl = Controller::new(cfg, chain).unwrap();
    let mut meas = plant.measure();
    ctl.reset(&meas.motor_angle);
    let (mut contact, mut settled, mut separated) = (None, None, false);
    for k in 0..5000 {
        let t = k as f32 * 1e-3;
        let r = approach(t as f64);
        let mut reference = Reference {
            position: q0,
            velocity: zero,
        };
        reference.position[0] = (r.position[0] - START) as f32 + start[0];
        reference.velocity[0] = r.velocity[0] as f32;
        let out = ctl.step(&meas, &reference);
        assert!(out.fault.is_none());
        meas = plant.step(&out.current);
        let f = plant.contact_torque()[0];
        if f < 0.0 && contact.is_none() {
            contact = Some(t);
        }
        separated |= contact.is_some() && f == 0.0;
        if (f + 20.0).abs() > 1.0 {
            settled = None;
        } else if settled.is_none() {
            settled = Some(t);
        }
    }
    assert_eq!(ctl.modes()[0], Mode::Force, "{:?}", ctl.modes());
    assert!(!separated, "lost the contact after touching it");
    let (contact, settled) = (contact.unwrap(), settled.expect("never within 5 %"));
    println!("contact {contact:.3} s, within 5 % from {settled:.3} s");
    assert!(settled - contact < 0.5, "{contact} {settled}");
}

/// The contact loop over links light and heavy against their motor, whose speed loops'
/// torsion-rate gains run from -955 to +3,569 N·m·s/rad (`contact::torsion_rate_gain`), on
/// the reference plant with 0.5 N·m of Coulomb friction: the example drive (`J_M R_g²` =
/// 3.0 kg·m²) with `J_L` from 0.3 to 8 kg·m², and the bundled arm's three drives (1.4, 2.9
/// and 0.6 kg·m²) with `J_L` from 0.3 to 4. Each touch on 1e2-1e6 N·m/rad ends in force
/// mode within 1 N·m of F_ref. (With the speed loop's `k_θ'` kept as it was, 25 of the
/// bundled drives' 60 touches failed: 24 held, one did not settle.) Not checked, and in `docs/adaptive.md`: `J_L` = 8 on
/// the stiff surfaces, whose impact at 0.25 rad/s passes the 150 N·m contact-torque limit.
#[test]
fn links_light_and_heavy_against_their_motor_settle() {
    let surfaces = [1e2, 1e3, 1e4, 1e5, 1e6];
    let example = |j: f64| JointDrive {
        link_inertia: j,
        ..JointDrive::example()
    };
    let mut drives: Vec<(JointDrive<f64>, Vec<f64>)> = [0.3, 0.5, 0.917, 1.5, 2.0, 4.0]
        .iter()
        .map(|&j| (example(j), surfaces.to_vec()))
        .collect();
    drives.push((example(8.0), vec![1e2, 1e3, 1e4]));
    for j in [0.3, 0.9, 2.0, 4.0] {
        let elbow = JointDrive {
            link_inertia: j,
            ..elbow()
        };
        for d in [base(j), shoulder(j), elbow] {
            drives.push((d, surfaces.to_vec()));
        }
    }
    for (drive, stiffnesses) in drives {
        for k_en in stiffnesses {
            let mut cfg = ControllerConfig::new(DT, [drive]);
            cfg.force_joints = [true];
            cfg.force_law = ForceLaw::Adaptive;
            let mut p = wall_plant(drive, k_en, 0.5);
            let mut ctl = Controller::new(cfg, model(&drive)).unwrap();
            ctl.reset(&p.measure().motor_angle);
            let mut meas = p.measure();
            for k in 0..6000 {
                let out = ctl.step(&meas, &approach(k as f64 * DT));
                assert!(out.fault.is_none());
                meas = p.step(&out.current);
            }
            let f = p.contact_torque()[0];
            let case = format!("{drive:?}, K_en {k_en:.0e}: {:?}, {f}", ctl.modes());
            assert_eq!(ctl.modes()[0], Mode::Force, "{case}");
            assert!((f + 20.0).abs() < 1.0, "{case}");
        }
    }
}
