//! The two touches as run on the target, each parameterised by the force-mode law: the
//! binaries `touch1` / `touch3` ([`ForceLaw::IPd`], the paper's) and `touch1_adaptive` /
//! `touch3_adaptive` ([`ForceLaw::Adaptive`]) are one call each to [`touch1`] /
//! [`touch3`], with the designs `build.rs` made on the host for the scenario (the law is
//! not a design input: same observers and speed loops for both laws); `touch1_momentum` /
//! `touch3_momentum` are the I-PD touches with the generalized-momentum observer
//! ([`Estimator::Momentum`], not a design input either).

use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{ControllerDesigns, Estimator, ForceLaw};

use crate::scenarios::{self, ArmModel, ARM_START, COULOMB, COULOMB_SPEED, DT, K_EN, WALL};
use crate::{controller, fail, print_arm3, report, run1, run3, setup, Histogram, Scenario, Timed};

/// One flexible joint (the core's example drive) touches a spring-damper wall on the f32
/// reference plant: approach at -0.25 rad/s, switch at F_th = -15 N·m, push
/// F_ref = -20 N·m, in force mode with `law`. Prints
/// `step_instructions joints=1 scalar=f32 median=N max=N`; exits 1 unless the contact
/// torque ends within 5 % of F_ref (no fault).
///
/// The controller is built by `Controller::from_designs` from `designs`, made on the host
/// by `build.rs` for `scenarios::touch1` (so the f64 design code is not linked).
pub fn touch1(law: ForceLaw, estimator: Estimator, designs: &ControllerDesigns<f32, 1>) -> ! {
    let timer = setup();
    let sc1 = match scenarios::touch1(law, estimator) {
        Ok(s) => s,
        Err((what, e)) => fail(what, e),
    };
    let wall = Wall {
        position: WALL,
        stiffness: K_EN,
        damping: 0.002 * K_EN,
    };
    let joint = PlantJoint {
        wall: Some(wall),
        ..PlantJoint::free(sc1.drive)
    };
    let mut plant = match ReferencePlant::new([joint], DT, 10) {
        Ok(p) => p,
        Err(e) => fail(b"plant", e),
    };
    let cfg = sc1.cfg;
    let mut ctl = match controller(designs, cfg, sc1.model) {
        Ok(c) => c,
        Err(e) => fail(b"controller", e),
    };
    let sc = Scenario {
        start: [WALL + 0.25 * 3.3],
        touch: 0,
        force_ref: cfg.force_ref[0],
        seconds: 8.0,
        dt: DT,
    };
    let mut hist = Histogram::new();
    let o = run1(&timer, &mut Timed(&mut ctl), &mut plant, &sc, &mut hist);
    report(1, law, estimator, sc.force_ref, &o)
}

/// A small 3-DOF arm (base yaw, shoulder pitch, elbow pitch; 4 / 2.5 / 1.2 kg links and a
/// 1 kg tool, 0.25 m column, 0.4 m upper arm, 0.3 m forearm) with the core's example
/// flexible-joint drive on every axis, in force mode with `law`. The controller's model
/// is the full `LinkChain` (RNEA with gravity, Coriolis/centrifugal and Coulomb
/// friction); the plant is the f32 reference plant with each joint's true link inertia
/// set to `H_ii` at the start pose, its gravity load set to `c_i` there and the same
/// Coulomb friction. The arm, drives and configuration are `scenarios::touch3(arm, law, estimator)`
/// with `arm` the generated `ARM3`: `build.rs` validated the arm and computed `H_ii` and
/// `c_i` on the host (`scenarios::arm_model`), and the chain is rebuilt here with
/// `LinkChain::from_validated_parts`. The controller is built by
/// `Controller::from_designs` from `designs`, made on the host for it.
///
/// The base yaw (joint index 0) touches a wall and pushes with F_ref = -20 N·m; the
/// pitch joints hold their start angles. The yaw is the touching joint because its
/// gravity load is zero and the pitch joints' gravity loads do not change with yaw, so
/// the decoupled reference plant represents this motion exactly (a pitch joint that
/// travels would see its gravity change, which the plant cannot model).
/// Prints `step_instructions joints=3 scalar=f32 median=N max=N`; exits 1 unless the
/// contact torque ends within 5 % of F_ref (no fault).
pub fn touch3(
    law: ForceLaw,
    estimator: Estimator,
    designs: &ControllerDesigns<f32, 3>,
    arm: &ArmModel,
) -> ! {
    let timer = setup();
    // The arm was built and validated on the host (build.rs): no f64 here.
    let arm = scenarios::touch3(arm, law, estimator);
    let (drives, gravity) = (arm.drives, arm.gravity);
    let mut joints = [PlantJoint::free(drives[0]); 3];
    for (i, (d, j)) in drives.iter().zip(joints.iter_mut()).enumerate() {
        *j = PlantJoint {
            load_torque: gravity.get(i).copied().unwrap_or(0.0),
            coulomb: COULOMB.get(i).copied().unwrap_or(0.0),
            coulomb_speed: COULOMB_SPEED,
            ..PlantJoint::free(*d)
        };
    }
    joints[0].wall = Some(Wall {
        position: WALL,
        stiffness: K_EN,
        damping: 0.002 * K_EN,
    });
    let mut plant = match ReferencePlant::new(joints, DT, 10) {
        Ok(p) => p,
        Err(e) => fail(b"plant", e),
    };
    let cfg = arm.cfg;
    let mut ctl = match controller(designs, cfg, arm.chain) {
        Ok(c) => c,
        Err(e) => fail(b"controller", e),
    };
    let sc = Scenario {
        start: ARM_START,
        touch: 0,
        force_ref: cfg.force_ref[0],
        seconds: 8.0,
        dt: DT,
    };
    let mut hist = Histogram::new();
    let o = run3(&timer, &mut Timed(&mut ctl), &mut plant, &sc, &mut hist);
    print_arm3(
        [
            drives[0].link_inertia,
            drives[1].link_inertia,
            drives[2].link_inertia,
        ],
        gravity,
    );
    report(3, law, estimator, sc.force_ref, &o)
}
