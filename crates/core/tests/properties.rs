//! Property tests: whatever the measurement, the current command is finite and within
//! its limit, and the modes only change along the documented transitions.

mod common;

use common::*;
use nalgebra::SVector;
use proptest::prelude::*;
use softtouch_core::supervisor::{Controller, Measurement, Mode, Reference};

fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -100.0..100.0f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

fn allowed(from: Mode, to: Mode) -> bool {
    use Mode::*;
    from == to
        || matches!(
            (from, to),
            (Position, Force) | (Position, Hold) | (Force, Hold) | (_, Fault)
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn current_is_finite_and_bounded(samples in prop::collection::vec((any_value(), any_value(), any_value()), 1..200), warmup in 0usize..4000) {
        let cfg = touch_config();
        let limit = cfg.drives[0].current_limit;
        let mut p = plant(3e3);
        let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
        ctl.reset(&p.measure().motor_angle);
        let mut meas = p.measure();
        let mut mode = Mode::Position;
        // A sane run first (maybe into force control), then arbitrary samples.
        for k in 0..warmup {
            let out = ctl.step(&meas, &approach(k as f64 * DT));
            prop_assert!(allowed(mode, out.joints[0].mode));
            mode = out.joints[0].mode;
            meas = p.step(&out.current);
        }
        for (angle, current, reference) in samples {
            let m = Measurement { motor_angle: SVector::from([meas.motor_angle[0] + angle * 1e-3 * angle.abs()]), current: SVector::from([current]) };
            let r = Reference { position: SVector::from([reference]), velocity: SVector::from([reference]) };
            let out = ctl.step(&m, &r);
            prop_assert!(out.current[0].is_finite());
            prop_assert!(out.current[0].abs() <= limit);
            prop_assert!(allowed(mode, out.joints[0].mode), "{:?} -> {:?}", mode, out.joints[0].mode);
            mode = out.joints[0].mode;
        }
    }
}
