//! Any sequence of measurements and references, finite or not, into the 3-joint f32
//! and f64 controllers: the current is always finite and within its limit, and the
//! supervisor never panics. `cargo +nightly fuzz run control_step`
#![no_main]

use libfuzzer_sys::fuzz_target;
use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::supervisor::{Controller, ControllerConfig, Measurement, Reference};
use softtouch_core::JointDrive;

fn values(data: &[u8]) -> impl Iterator<Item = f64> + '_ {
    data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
}

fn check<T: softtouch_core::Real>(data: &[u8]) {
    let drive = JointDrive::example().cast::<T>();
    let mut cfg = ControllerConfig::<T, 3>::new(T::of(1e-3), [drive; 3]);
    cfg.force_joints = [true, false, true];
    let model = DecoupledJoints::new(SVector::from([T::of(2.0); 3]), SVector::zeros(), SVector::zeros(), T::of(0.01));
    let Ok(model) = model else { return };
    let Ok(mut ctl) = Controller::new(cfg, model) else { return };
    let limit = drive.current_limit;
    let mut v = values(data);
    ctl.reset(&SVector::from([T::of(30.0); 3]));
    loop {
        let mut next = [T::zero(); 12];
        for slot in next.iter_mut() {
            match v.next() {
                Some(x) => *slot = T::of(x),
                None => return,
            }
        }
        let m = Measurement { motor_angle: SVector::from([next[0], next[1], next[2]]), current: SVector::from([next[3], next[4], next[5]]) };
        let r = Reference { position: SVector::from([next[6], next[7], next[8]]), velocity: SVector::from([next[9], next[10], next[11]]) };
        let out = ctl.step(&m, &r);
        for i in 0..3 {
            assert!(out.current[i].is_finite() && out.current[i].abs() <= limit);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    check::<f64>(data);
    check::<f32>(data);
});
