//! Shared set-up of the benchmarks: closed-loop touch runs on the core's reference
//! plant, recorded as measurement/reference sequences so that a benchmark can replay
//! them through a fresh controller with only the control step in the timed region
//! (the controller is deterministic, so the replay reproduces the closed loop exactly).
//!
//! Scenarios (as the firmware's `touch1` / `touch3`): one joint of the example drive,
//! and a 3-DOF arm (base yaw, shoulder pitch, elbow pitch, 4 / 2.5 / 1.2 kg links and a
//! 1 kg tool) with the yaw touching a wall at -0.5 rad (K_en = 1e4 N·m/rad) and the
//! pitch joints holding; approach ramp to -0.25 rad/s, F_ref = -20 N·m.

use nalgebra::SVector;
use softtouch_core::dynamics::{DecoupledJoints, LinkChain, ManipulatorModel};
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig, Measurement, Reference};
use softtouch_core::{JointDrive, Real};

/// Control period, s.
pub const DT: f64 = 1e-3;
/// Wall position, rad.
pub const WALL: f64 = -0.5;
/// Wall stiffness, N·m/rad.
pub const K_EN: f64 = 1e4;

/// One recorded sample: what the controller saw.
pub type Sample<T, const N: usize> = (Measurement<T, N>, Reference<T, N>);

/// A controller ready to run, the plant it runs against and the touching joint's start.
pub struct Setup<T: Real, const N: usize, M> {
    /// Controller after `reset` at the plant's rest state.
    pub ctl: Controller<T, N, M>,
    /// Plant at rest at `start`.
    pub plant: ReferencePlant<T, N>,
    /// Start link angles, rad.
    pub start: [T; N],
}

/// The approach reference of joint 0 (offset from the start, rad; speed, rad/s).
pub fn approach(t: f64) -> (f64, f64) {
    if t < 0.2 {
        (-0.25 * t * t / 0.4, -0.25 * t / 0.2)
    } else {
        (-0.25 * (t - 0.1), -0.25)
    }
}

fn wall<T: Real>() -> Wall<T> {
    Wall {
        position: T::of(WALL),
        stiffness: T::of(K_EN),
        damping: T::of(0.002 * K_EN),
    }
}

/// The one-joint touch.
pub fn one_joint<T: Real>() -> Setup<T, 1, DecoupledJoints<T, 1>> {
    let drive: JointDrive<T> = JointDrive::example().cast();
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall()),
            ..PlantJoint::free(drive)
        }],
        T::of(DT),
        10,
    )
    .expect("plant");
    let start = [T::of(WALL + 0.25 * 3.3)];
    plant.set_rest(&SVector::from(start));
    let mut cfg = ControllerConfig::new(T::of(DT), [drive]);
    cfg.force_joints = [true];
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        T::of(0.01),
    )
    .expect("model");
    let mut ctl = Controller::new(cfg, model).expect("controller");
    ctl.reset(&plant.measure().motor_angle);
    Setup { ctl, plant, start }
}

/// Coulomb friction per joint (link side), N·m: the test arm's.
pub const COULOMB: [f64; 3] = softtouch_core::example::ARM3_COULOMB;

/// The small 3-DOF arm with a 1 kg tool (f64): the core's test arm
/// ([`softtouch_core::example::arm3`]), the firmware's `touch3` arm.
pub fn arm3() -> LinkChain<f64, 3> {
    softtouch_core::example::arm3().expect("arm")
}

/// The 3-DOF touch: plant joints with `J_L = H_ii` and the gravity load at the start pose.
pub fn three_dof<T: Real>() -> Setup<T, 3, LinkChain<T, 3>> {
    let chain = arm3();
    let start64 = [WALL + 0.25 * 3.3, 0.3, -0.6];
    let q0 = SVector::from(start64);
    let h = chain.mass_matrix(&q0);
    let z = SVector::<f64, 3>::zeros();
    let g = chain.inverse_dynamics(&q0, &z, &z);
    let example = JointDrive::example();
    let mut drives = [example.cast::<T>(); 3];
    let mut joints = [PlantJoint::free(example.cast::<T>()); 3];
    for i in 0..3 {
        let mut d = example;
        d.link_inertia = h[(i, i)];
        drives[i] = d.cast();
        joints[i] = PlantJoint {
            load_torque: T::of(g[i]),
            coulomb: T::of(COULOMB[i]),
            coulomb_speed: T::of(softtouch_core::example::ARM3_COULOMB_SPEED),
            ..PlantJoint::free(d.cast())
        };
    }
    joints[0].wall = Some(wall());
    let mut plant = ReferencePlant::new(joints, T::of(DT), 10).expect("plant");
    let start = start64.map(T::of);
    plant.set_rest(&SVector::from(start));
    let mut cfg = ControllerConfig::new(T::of(DT), drives);
    cfg.force_joints = [true, false, false];
    let mut ctl = Controller::new(cfg, chain.cast::<T>()).expect("controller");
    ctl.reset(&plant.measure().motor_angle);
    Setup { ctl, plant, start }
}

/// Runs the closed loop for `steps` samples (joint 0 approaches, the others hold) and
/// records what the controller saw. Returns the samples and the final contact torque
/// of joint 0 (N·m). The setup's controller is left untouched (a clone runs).
pub fn record<T: Real, const N: usize, M: ManipulatorModel<T, N> + Clone>(
    s: &Setup<T, N, M>,
    steps: usize,
) -> (Vec<Sample<T, N>>, f64) {
    let mut ctl = s.ctl.clone();
    let mut plant = s.plant;
    let mut meas = plant.measure();
    let mut log = Vec::with_capacity(steps);
    for k in 0..steps {
        let (p, v) = approach(k as f64 * DT);
        let mut r = Reference {
            position: SVector::from(s.start),
            velocity: SVector::zeros(),
        };
        r.position[0] += T::of(p);
        r.velocity[0] = T::of(v);
        log.push((meas, r));
        let out = ctl.step(&meas, &r);
        meas = plant.step(&out.current);
    }
    (log, plant.contact_torque()[0].to_f64())
}

/// Steps of a whole touch (approach from 0.825 rad at 0.25 rad/s, then force control).
pub const TOUCH_STEPS: usize = 8000;

/// The calling thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`): unlike a wall clock it
/// does not advance while the thread is preempted, so a timed region is not charged
/// with the time slices of other processes on a shared machine. One read is a system
/// call (about 0.3-1 µs): read it around many steps, not one.
pub fn thread_cpu_time() -> std::time::Duration {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    std::time::Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}
