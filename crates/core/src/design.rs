//! Gain design for the I-PD force loop from eq. 6-8, and its inverse.
//!
//! With an ideal speed loop and a spring environment the force loop is
//! `F/F_ref = K_fs2 K / ((1 + K_fsD1) s² + (K_fs3 K + K_fsP1) s + K_fs2 K)` (eq. 6), with
//! `K = K_en / R_g` for [`ForceSide::Motor`] and `K = K_en` for [`ForceSide::Link`]:
//! `ω_n = sqrt(K_fs2 K / (1 + K_fsD1))` (eq. 7), `ζ = (K_fs3 K + K_fsP1) / (2 ω_n (1 + K_fsD1))` (eq. 8).
//!
//! With a speed loop modelled as a first-order lag of bandwidth `ω_s` the loop becomes
//! third order, `s³/ω_s + (1 + K_fsD1) s² + (K_fs3 K + K_fsP1) s + K_fs2 K`, stable by
//! Routh iff `(1 + K_fsD1)(K_fs3 K + K_fsP1) ω_s > K_fs2 K`. That lag model hides the
//! real limit (torsion, sample delay, a speed loop of higher order): the force feedback
//! closes a loop whose crossover is about `ω_c = K_fs3 K`, and it needs `ω_c` well below
//! `ω_s`. [`ForceLoopAnalysis::speed_margin`] reports `ω_s / ω_c`; the inverse design
//! refuses a margin under the one asked for.
//!
//! For a stiff surface the dominant pole tends to `-K_fs2 / K_fs3` whatever `K_en` is
//! (1.6 rad/s with the paper's gains): robust to stiffness, and slow.

#[allow(unused_imports)]
use nalgebra::ComplexField;

use crate::error::{check_positive, check_range, Error};
use crate::force::{ForceGains, ForceSide};

/// A complex number `re + j im` (a pole), rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pole {
    /// Real part, rad/s.
    pub re: f64,
    /// Imaginary part, rad/s.
    pub im: f64,
}

/// The force loop for one stiffness, from eq. 6-8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceLoopAnalysis {
    /// `K`: the stiffness the loop sees, N·m/rad (`K_en / R_g` on the motor side).
    pub effective_stiffness: f64,
    /// `ω_n` (eq. 7), rad/s.
    pub natural_frequency: f64,
    /// `ζ` (eq. 8, with the `1 + K_fsD1` factor).
    pub damping: f64,
    /// The two poles of eq. 6, rad/s.
    pub poles: [Pole; 2],
    /// Real part of the slowest pole, rad/s (negative when stable).
    pub dominant_pole: f64,
    /// 2 % settling time of the step response of eq. 6, s.
    pub settling_time: f64,
    /// Overshoot of the step response of eq. 6 (0.1 = 10 %).
    pub overshoot: f64,
    /// `ω_c = K_fs3 K`: crossover of the force-feedback loop, rad/s.
    pub feedback_crossover: f64,
    /// `ω_s / ω_c`: how far the speed loop is above the force feedback (want ≥ 3).
    pub speed_margin: f64,
    /// Routh stability of the third-order loop with the speed loop as a first-order lag.
    pub stable_with_speed_loop: bool,
}

fn effective_stiffness(k_en: f64, side: ForceSide, gear_ratio: f64) -> f64 {
    match side {
        ForceSide::Motor => k_en / gear_ratio,
        ForceSide::Link => k_en,
    }
}

/// Analyses the force loop for environment stiffness `k_en` (N·m/rad, link side),
/// gains, side, gear ratio and speed-loop bandwidth `speed_bandwidth` (rad/s).
pub fn analyze_force_loop(
    gains: &ForceGains<f64>,
    k_en: f64,
    side: ForceSide,
    gear_ratio: f64,
    speed_bandwidth: f64,
) -> Result<ForceLoopAnalysis, Error> {
    gains.validate()?;
    check_positive(k_en, "design.k_en")?;
    check_positive(gear_ratio, "design.gear_ratio")?;
    check_positive(speed_bandwidth, "design.speed_bandwidth")?;
    let k = effective_stiffness(k_en, side, gear_ratio);
    let a2 = 1.0 + gains.k_fsd1;
    let a1 = gains.k_fs3 * k + gains.k_fsp1;
    let a0 = gains.k_fs2 * k;
    let wn = (a0 / a2).sqrt();
    let zeta = a1 / (2.0 * wn * a2);
    let disc = a1 * a1 - 4.0 * a2 * a0;
    let poles = if disc >= 0.0 {
        let s = disc.sqrt();
        [
            Pole {
                re: (-a1 + s) / (2.0 * a2),
                im: 0.0,
            },
            Pole {
                re: (-a1 - s) / (2.0 * a2),
                im: 0.0,
            },
        ]
    } else {
        let s = (-disc).sqrt() / (2.0 * a2);
        [
            Pole {
                re: -a1 / (2.0 * a2),
                im: s,
            },
            Pole {
                re: -a1 / (2.0 * a2),
                im: -s,
            },
        ]
    };
    let dominant_pole = poles[0].re.max(poles[1].re);
    let feedback_crossover = gains.k_fs3 * k;
    let (settle_norm, overshoot) = normalized_step_metrics(zeta);
    Ok(ForceLoopAnalysis {
        effective_stiffness: k,
        natural_frequency: wn,
        damping: zeta,
        poles,
        dominant_pole,
        settling_time: settle_norm / wn,
        overshoot,
        feedback_crossover,
        speed_margin: if feedback_crossover > 0.0 {
            speed_bandwidth / feedback_crossover
        } else {
            f64::INFINITY
        },
        stable_with_speed_loop: a2 * a1 * speed_bandwidth > a0,
    })
}

/// What to ask of [`design_force_gains`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceDesignSpec {
    /// Nominal environment stiffness, N·m/rad (link side).
    pub k_en: f64,
    /// Wanted 2 % settling time, s.
    pub settling_time: f64,
    /// Wanted damping ratio `ζ` (0.3 to 3).
    pub damping: f64,
    /// Side of the gains.
    pub side: ForceSide,
    /// Gear ratio `R_g`.
    pub gear_ratio: f64,
    /// Speed-loop bandwidth, rad/s.
    pub speed_bandwidth: f64,
    /// Smallest acceptable `ω_s / ω_c`. Default 3.
    pub min_speed_margin: f64,
    /// `K_fsP1` and `K_fsD1` to keep (Table II: 0.5 and 0.005).
    pub k_fsp1: f64,
    /// See `k_fsp1`.
    pub k_fsd1: f64,
}

/// The inverse of eq. 7-8: `K_fs2` and `K_fs3` for the settling time and damping asked,
/// keeping `K_fsP1`, `K_fsD1`. Fails with `Unstable` if the damping asked is below what
/// `K_fsP1` alone gives, or if the speed loop is not fast enough for it.
pub fn design_force_gains(spec: &ForceDesignSpec) -> Result<ForceGains<f64>, Error> {
    check_positive(spec.k_en, "design.k_en")?;
    check_positive(spec.settling_time, "design.settling_time")?;
    check_range(spec.damping, 0.3, 3.0, "design.damping")?;
    check_positive(spec.gear_ratio, "design.gear_ratio")?;
    check_positive(spec.speed_bandwidth, "design.speed_bandwidth")?;
    check_positive(spec.min_speed_margin, "design.min_speed_margin")?;
    let k = effective_stiffness(spec.k_en, spec.side, spec.gear_ratio);
    let a2 = 1.0 + spec.k_fsd1;
    // For a fixed ζ the settling time scales exactly as 1/ω_n.
    let (settle_norm, _) = normalized_step_metrics(spec.damping);
    let wn = settle_norm / spec.settling_time;
    let k_fs2 = wn * wn * a2 / k;
    let k_fs3 = (2.0 * spec.damping * wn * a2 - spec.k_fsp1) / k;
    if k_fs3 < 0.0 {
        return Err(Error::Unstable("design.k_fs3"));
    }
    let gains = ForceGains {
        k_fsp1: spec.k_fsp1,
        k_fsd1: spec.k_fsd1,
        k_fs2,
        k_fs3,
    };
    gains.validate()?;
    if spec.speed_bandwidth < spec.min_speed_margin * k_fs3 * k {
        return Err(Error::Unstable("design.speed_bandwidth"));
    }
    Ok(gains)
}

/// Settling time (2 %, in units of 1/ω_n) and overshoot of `ω_n²/(s² + 2ζω_n s + ω_n²)`.
fn normalized_step_metrics(zeta: f64) -> (f64, f64) {
    let step = |t: f64| -> f64 {
        if zeta < 1.0 - 1e-9 {
            let wd = (1.0 - zeta * zeta).sqrt();
            1.0 - (-zeta * t).exp() * ((wd * t).cos() + zeta / wd * (wd * t).sin())
        } else if zeta > 1.0 + 1e-9 {
            let s = (zeta * zeta - 1.0).sqrt();
            let (p1, p2) = (-zeta + s, -zeta - s);
            1.0 + (p2 * (p1 * t).exp() - p1 * (p2 * t).exp()) / (p1 - p2)
        } else {
            1.0 - (-t).exp() * (1.0 + t)
        }
    };
    let slowest = if zeta < 1.0 {
        zeta
    } else {
        zeta - (zeta * zeta - 1.0).sqrt()
    };
    let horizon = 12.0 / slowest.max(1e-6);
    let n = 40_000;
    let (mut last_out, mut peak) = (0.0, 0.0f64);
    for i in 0..=n {
        let t = horizon * i as f64 / n as f64;
        let y = step(t);
        peak = peak.max(y);
        if (y - 1.0).abs() > 0.02 {
            last_out = t;
        }
    }
    (last_out + horizon / n as f64, (peak - 1.0).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_gains_on_a_stiff_surface_tend_to_the_robust_pole() {
        let g = ForceGains::default();
        let a = analyze_force_loop(&g, 1e7, ForceSide::Link, 100.0, 100.0).unwrap();
        assert!((a.dominant_pole + g.k_fs2 / g.k_fs3).abs() < 0.01, "{a:?}");
    }

    #[test]
    fn normalized_metrics_match_textbook() {
        // ζ = 0.5: overshoot exp(-πζ/sqrt(1-ζ²)) = 16.3 %.
        let (_, os) = normalized_step_metrics(0.5);
        assert!((os - 0.163).abs() < 1e-3, "{os}");
        // ζ = 1: settling (2 %) at ω_n t = 5.83.
        let (ts, os) = normalized_step_metrics(1.0);
        assert!((ts - 5.834).abs() < 0.01 && os == 0.0, "{ts}");
    }

    #[test]
    fn design_round_trips_through_analysis() {
        let spec = ForceDesignSpec {
            k_en: 2e4,
            settling_time: 0.8,
            damping: 0.9,
            side: ForceSide::Motor,
            gear_ratio: 100.0,
            speed_bandwidth: 60.0,
            min_speed_margin: 3.0,
            k_fsp1: 0.5,
            k_fsd1: 0.005,
        };
        let g = design_force_gains(&spec).unwrap();
        let a = analyze_force_loop(
            &g,
            spec.k_en,
            spec.side,
            spec.gear_ratio,
            spec.speed_bandwidth,
        )
        .unwrap();
        assert!(
            (a.settling_time - 0.8).abs() < 0.01 && (a.damping - 0.9).abs() < 1e-9,
            "{a:?}"
        );
        let too_fast = ForceDesignSpec {
            settling_time: 0.01,
            ..spec
        };
        assert_eq!(
            design_force_gains(&too_fast),
            Err(Error::Unstable("design.speed_bandwidth"))
        );
    }
}
