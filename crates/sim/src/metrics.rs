//! The touch benchmark's metrics, from the ground-truth contact torque of the touching
//! joint (N·m, negative while pushing) sampled every `dt`.
//!
//! - `peak_ratio`: largest |contact torque| in the 1 s after first contact, over |F_ref|;
//! - `rebounds`: separations after first contact (|contact torque| under 2 % of |F_ref|
//!   for 10 ms or more, each counted once);
//! - `zero_force_s`: time after first contact with |contact torque| under 10 % of |F_ref|, s;
//! - `settle_s`: from first contact until the contact torque stays within 5 % of F_ref
//!   to the end, s (`None` if it never does);
//! - `steady_err_ratio`: mean |contact torque - F_ref| / |F_ref| over the last 2 s;
//! - `est_rms_ratio`: RMS of (estimate - contact torque) / |F_ref| over the last 2 s;
//! - `floor_ratio`: the impact's physical floor `v sqrt(K_en J_L)` over |F_ref|
//!   (`None` in free space).
//!
//! Without contact, every metric but `floor_ratio` is `None`.

use serde::Serialize;

/// The metrics of one run (see the module docs). Ratios are dimensionless, times in s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    /// Time of first contact, s.
    pub first_contact_s: Option<f64>,
    /// Peak |contact| in the first second over |F_ref|.
    pub peak_ratio: Option<f64>,
    /// Separations after first contact.
    pub rebounds: Option<u32>,
    /// Time near zero force after first contact, s.
    pub zero_force_s: Option<f64>,
    /// Settling time from first contact, s.
    pub settle_s: Option<f64>,
    /// Mean steady error over |F_ref| (last 2 s).
    pub steady_err_ratio: Option<f64>,
    /// RMS estimate error over |F_ref| (last 2 s).
    pub est_rms_ratio: Option<f64>,
    /// Physical impact floor over |F_ref|.
    pub floor_ratio: Option<f64>,
}

/// Computes [`Metrics`] from the contact torque and its estimate (same length), the
/// sample period `dt` (s), `F_ref` (N·m) and the impact floor `v sqrt(K_en J_L)` (N·m).
pub fn touch_metrics(
    contact: &[f64],
    estimate: &[f64],
    dt: f64,
    f_ref: f64,
    floor: Option<f64>,
) -> Metrics {
    let fr = f_ref.abs();
    let mut m = Metrics {
        floor_ratio: floor.map(|f| f / fr),
        ..Default::default()
    };
    let Some(first) = contact.iter().position(|c| *c != 0.0) else {
        return m;
    };
    m.first_contact_s = Some(first as f64 * dt);
    let one_second = ((1.0 / dt).round() as usize).max(1);
    let window = &contact[first..(first + one_second).min(contact.len())];
    m.peak_ratio = Some(window.iter().fold(0.0f64, |a, c| a.max(c.abs())) / fr);
    let (mut rebounds, mut below, mut counted) = (0u32, 0usize, false);
    let need = ((0.01 / dt).round() as usize).max(1);
    let mut zero = 0usize;
    let mut last_outside = None;
    for (k, c) in contact.iter().enumerate().skip(first) {
        if c.abs() < 0.02 * fr {
            below += 1;
            if below >= need && !counted {
                rebounds += 1;
                counted = true;
            }
        } else {
            below = 0;
            counted = false;
        }
        if c.abs() < 0.1 * fr {
            zero += 1;
        }
        if (c - f_ref).abs() > 0.05 * fr {
            last_outside = Some(k);
        }
    }
    m.rebounds = Some(rebounds);
    m.zero_force_s = Some(zero as f64 * dt);
    m.settle_s = match last_outside {
        None => Some(0.0),
        Some(k) if k + 1 < contact.len() => Some((k + 1 - first) as f64 * dt),
        Some(_) => None,
    };
    let tail = ((2.0 / dt).round() as usize)
        .min(contact.len() - first)
        .max(1);
    let start = contact.len() - tail;
    let err: f64 = contact[start..]
        .iter()
        .map(|c| (c - f_ref).abs())
        .sum::<f64>()
        / tail as f64;
    m.steady_err_ratio = Some(err / fr);
    let rms = (contact[start..]
        .iter()
        .zip(&estimate[start..])
        .map(|(c, e)| (e - c) * (e - c))
        .sum::<f64>()
        / tail as f64)
        .sqrt();
    m.est_rms_ratio = Some(rms / fr);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_synthetic_touch() {
        let dt = 1e-3;
        // 1 s free, a 60 N·m spike for 20 ms, 50 ms off the surface, then -20 exactly.
        let mut c = vec![0.0; 1000];
        c.extend(std::iter::repeat_n(-60.0, 20));
        c.extend(std::iter::repeat_n(0.0, 50));
        c.extend(std::iter::repeat_n(-20.0, 4000));
        let e = c.iter().map(|v| v + 0.2).collect::<Vec<_>>();
        let m = touch_metrics(&c, &e, dt, -20.0, Some(30.0));
        assert_eq!(m.first_contact_s, Some(1.0));
        assert_eq!(m.peak_ratio, Some(3.0));
        assert_eq!(m.rebounds, Some(1));
        assert!((m.zero_force_s.unwrap() - 0.05).abs() < 1e-9);
        assert!((m.settle_s.unwrap() - 0.07).abs() < 1e-9);
        assert_eq!(m.steady_err_ratio, Some(0.0));
        assert!((m.est_rms_ratio.unwrap() - 0.01).abs() < 1e-9);
        assert_eq!(m.floor_ratio, Some(1.5));
        let none = touch_metrics(&[0.0; 100], &[0.0; 100], dt, -20.0, None);
        assert_eq!(none.peak_ratio, None);
    }
}
