//! The per-joint observer designs and speed-loop gains of a configuration
//! ([`ControllerDesigns`]), made by [`ControllerConfig::designs`] (f64: matrix exponential,
//! pole placement) and handed to [`Controller::from_designs`], which links none of that
//! code. [`ControllerDesigns::matches`] checks that designs made beforehand (on a host, at
//! build time) were made for a given configuration.

use nalgebra::SVector;

use super::bias::EstimateBias;
use super::momentum::residual_weight;
use super::ControllerConfig;
use crate::drive::JointDrive;
use crate::error::Error;
use crate::observer::{ObserverConfig, ObserverDesign};
use crate::speed_loop::{SpeedLoop, SpeedLoopGains};
use crate::Real;

#[cfg(doc)]
use super::Controller;

/// The observer designs and speed-loop gains of every joint, in the controller's scalar
/// `T`, together with the design inputs they were made from (the fields of
/// [`ControllerConfig`] the designs depend on, copied), so that
/// [`ControllerDesigns::matches`] can tell whether they fit a configuration.
///
/// Made by [`ControllerConfig::designs`]; all fields are public so that a build step can
/// write them out as a constant (the firmware's `build.rs` does).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerDesigns<T, const N: usize> {
    /// [`ControllerConfig::dt`] the observers were discretised at, s.
    pub dt: T,
    /// [`ControllerConfig::observer_bandwidth`] used, rad/s.
    pub observer_bandwidth: f64,
    /// [`ControllerConfig::speed_bandwidth`] used, rad/s.
    pub speed_bandwidth: f64,
    /// [`ControllerConfig::speed_state_feedback`] used.
    pub speed_state_feedback: bool,
    /// [`ControllerConfig::drives`]: the drives designed for.
    pub drives: [JointDrive<T>; N],
    /// Per joint: [`ObserverDesign::design`] (f64), cast to `T`.
    pub observers: [ObserverDesign<T>; N],
    /// Per joint: [`SpeedLoopGains::design`] (f64), cast to `T`.
    pub speed_gains: [SpeedLoopGains<T>; N],
    /// [`ControllerConfig::momentum_bandwidth`] used, rad/s.
    pub momentum_bandwidth: T,
    /// The momentum observer's weight `1 - exp(-K_O T)` at `momentum_bandwidth` and `dt`,
    /// in `T` (the `exp` that `MomentumObserver::new` computes), for the controller's
    /// [`MomentumObserver`](super::MomentumObserver).
    pub momentum_weight: T,
    /// Per joint: the speed loop's `1 / (R_g K_T)` and `I_max R_g K_T` of the drive, as
    /// f64 computes them, rounded to `T` (the constants `SpeedLoop::new` computes).
    pub speed_constants: [(T, T); N],
    /// [`OnlineBias::time_constant`](super::OnlineBias::time_constant) used, s.
    pub bias_time_constant: T,
    /// The online bias's warm-up and snapshot sample counts at `bias_time_constant` and
    /// `dt` (those `EstimateBias::new` computes; the update runs whether the bias is on or
    /// off).
    pub bias_counts: (u32, u32),
}

impl<T: Real, const N: usize> ControllerDesigns<T, N> {
    /// Whether `cfg` has exactly, bit for bit, the design inputs these designs were made
    /// for: `dt`, `observer_bandwidth`, `speed_bandwidth`, `speed_state_feedback`,
    /// `momentum_bandwidth`, `online_bias.time_constant` and every field of every drive (a
    /// NaN matches nothing). The other fields of `cfg`
    /// (gains, limits, force law, ...) are not design inputs.
    ///
    /// Cheap (comparisons only, no design code, no f64 arithmetic on an f32 `T`): call it
    /// before [`Controller::from_designs`] wherever the designs and the configuration
    /// come from different places (the firmware does, at start-up), since
    /// `from_designs` does not (see there). It checks the labels, not the designs
    /// themselves: that `observers` and `speed_gains` are what
    /// [`ControllerConfig::designs`] makes from those inputs is the maker's promise
    /// (a host test or build step can compare them with a fresh `cfg.designs()`).
    pub fn matches(&self, cfg: &ControllerConfig<T, N>) -> bool {
        // Bit equality without `to_bits` on `T`: equal and of the same sign is the same
        // bits for every non-NaN float (binary floats have one encoding per value, and
        // the sign tells 0.0 from -0.0).
        let same = |a: T, b: T| a == b && a.is_sign_negative() == b.is_sign_negative();
        let same_drive = |a: &JointDrive<T>, b: &JointDrive<T>| {
            same(a.rotor_inertia, b.rotor_inertia)
                && same(a.motor_damping, b.motor_damping)
                && same(a.gear_ratio, b.gear_ratio)
                && same(a.torque_constant, b.torque_constant)
                && same(a.stiffness, b.stiffness)
                && same(a.torsion_damping, b.torsion_damping)
                && same(a.link_inertia, b.link_inertia)
                && same(a.link_damping, b.link_damping)
                && same(a.current_limit, b.current_limit)
        };
        same(self.dt, cfg.dt)
            && self.observer_bandwidth.to_bits() == cfg.observer_bandwidth.to_bits()
            && self.speed_bandwidth.to_bits() == cfg.speed_bandwidth.to_bits()
            && self.speed_state_feedback == cfg.speed_state_feedback
            && same(self.momentum_bandwidth, cfg.momentum_bandwidth)
            && same(self.bias_time_constant, cfg.online_bias.time_constant)
            && self
                .drives
                .iter()
                .zip(cfg.drives.iter())
                .all(|(a, b)| same_drive(a, b))
    }
}

impl<T: Real, const N: usize> ControllerConfig<T, N> {
    /// The designs [`Controller::new`] makes for this configuration: per joint, the
    /// observer ([`ObserverDesign::design`] at `observer_bandwidth` and `dt`) and the
    /// speed-loop gains ([`SpeedLoopGains::design`] at `speed_bandwidth`), computed in
    /// f64 and cast to `T`, the momentum observer's weight `1 - exp(-K_O T)` (in `T`), the
    /// speed loops' two constants and the online bias's two sample counts (as
    /// `SpeedLoop::new` and `EstimateBias::new` compute them), with the design inputs they
    /// were made from; for [`Controller::from_designs`]. The last three are computed
    /// unchecked (`validate` checks their inputs; on inputs it refuses they are not
    /// specified).
    pub fn designs(&self) -> Result<ControllerDesigns<T, N>, Error> {
        let ocfg = ObserverConfig {
            bandwidth: self.observer_bandwidth,
            dt: self.dt.to_f64(),
        };
        let zero = ObserverDesign {
            a_d: nalgebra::SMatrix::zeros(),
            b_d: SVector::zeros(),
            gain: SVector::zeros(),
        };
        let mut observers = [zero; N];
        let mut gains = [SpeedLoopGains {
            k_p: 0.0,
            k_i: 0.0,
            k_torsion: 0.0,
            k_torsion_rate: 0.0,
        }; N];
        for i in 0..N {
            let d = self.drives[i].cast::<f64>();
            observers[i] = ObserverDesign::design(&d, &ocfg)?;
            gains[i] = SpeedLoopGains::design(&d, self.speed_bandwidth, self.speed_state_feedback)?;
        }
        Ok(ControllerDesigns {
            dt: self.dt,
            observer_bandwidth: self.observer_bandwidth,
            speed_bandwidth: self.speed_bandwidth,
            speed_state_feedback: self.speed_state_feedback,
            drives: self.drives,
            observers: observers.map(|o| o.cast()),
            speed_gains: gains.map(|g| g.cast()),
            momentum_bandwidth: self.momentum_bandwidth,
            momentum_weight: residual_weight(self.momentum_bandwidth, self.dt),
            speed_constants: self.drives.map(|d| SpeedLoop::constants(&d)),
            bias_time_constant: self.online_bias.time_constant,
            bias_counts: EstimateBias::<T, N>::counts(self.online_bias.time_constant, self.dt),
        })
    }
}
