//! The input checks of every sample and the fault latch: [`Controller::check`] (a fast
//! pass that proves a measurement and reference good), [`Controller::find_fault`] (the
//! first failed check, in the order of [`Fault`]'s variants) and
//! [`Controller::fault_into`] (latches a fault and writes the zero-current output).

use nalgebra::SVector;

use super::{Controller, Fault, JointTerms, Measurement, Mode, Reference, StepOutput};
use crate::dynamics::ManipulatorModel;
use crate::Real;

impl<T: Real, const N: usize, M: ManipulatorModel<T, N>> Controller<T, N, M> {
    /// The measurement and reference checks: a fast pass that only proves them all
    /// good (each test a branch to [`Controller::find_fault`]; NaN fails each
    /// comparison), and [`Controller::find_fault`] for the fault to report otherwise.
    #[inline(always)]
    pub(super) fn check(
        &self,
        meas: &Measurement<T, N>,
        reference: &Reference<T, N>,
    ) -> Option<Fault> {
        let lim = &self.cfg.limits;
        for i in 0..N {
            let (a, c) = (meas.motor_angle[i], meas.current[i]);
            let (p, v) = (reference.position[i], reference.velocity[i]);
            // `x - x` is 0 for a finite `x` and NaN otherwise: both finite iff the two
            // differences compare equal (one compare for the two)
            if zero_if_finite(p) != zero_if_finite(v) {
                return self.find_fault(meas, reference);
            }
            // one test and branch to `find_fault` each (NaN fails each comparison)
            let angle_ok = a.abs() <= lim.motor_angle;
            if !angle_ok {
                return self.find_fault(meas, reference);
            }
            let current_ok = c.abs() <= self.consts[i].plausible_current;
            if !current_ok {
                return self.find_fault(meas, reference);
            }
            let step_ok = (a - self.joints[i].last_motor_angle).abs() <= self.max_step;
            if self.started && !step_ok {
                return self.find_fault(meas, reference);
            }
        }
        None
    }

    /// The first failed check (joint by joint, in the order of [`Fault`]'s docs), if any.
    #[inline(never)]
    #[cold]
    fn find_fault(&self, meas: &Measurement<T, N>, reference: &Reference<T, N>) -> Option<Fault> {
        let lim = &self.cfg.limits;
        for i in 0..N {
            let joint = i as u8;
            if !(reference.position[i].is_finite() && reference.velocity[i].is_finite()) {
                return Some(Fault::NonFiniteReference { joint });
            }
            let (a, c) = (meas.motor_angle[i], meas.current[i]);
            if !(a.is_finite() && c.is_finite()) {
                return Some(Fault::NonFiniteInput { joint });
            }
            if a.abs() > lim.motor_angle {
                return Some(Fault::ImplausibleAngle { joint });
            }
            if c.abs() > self.consts[i].plausible_current {
                return Some(Fault::ImplausibleCurrent { joint });
            }
            if self.started && (a - self.joints[i].last_motor_angle).abs() > self.max_step {
                return Some(Fault::EncoderJump { joint });
            }
        }
        None
    }

    /// Latches `fault` (if none is latched yet) and writes the fault output: zero
    /// current, every joint in [`Mode::Fault`] with its last estimate.
    pub(super) fn fault_into(&mut self, fault: Fault, out: &mut StepOutput<T, N>) {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
        for (jt, obs) in out.joints.iter_mut().zip(self.observers.iter()) {
            *jt = JointTerms {
                mode: Mode::Fault,
                estimate: obs.estimate(),
                ..JointTerms::default()
            };
        }
        out.current = SVector::zeros();
        self.last_current = SVector::zeros();
        out.fault = self.fault;
    }
}

/// `x - x`: 0 for a finite `x`, NaN for an infinite or NaN one.
#[allow(clippy::eq_op)]
#[inline(always)]
fn zero_if_finite<T: Real>(x: T) -> T {
    x - x
}
