//! The touch benchmark's table and JSON.

use serde::Serialize;
use softtouch_sim::{EnvName, Method, Metrics};

/// One row of the benchmark (`--json` keys: `env`, `method` and the [`Metrics`] fields).
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Environment.
    pub env: EnvName,
    /// Method.
    pub method: Method,
    /// The run's metrics (see `softtouch_sim::metrics`).
    #[serde(flatten)]
    pub metrics: Metrics,
}

impl Row {
    /// The row of one run.
    pub fn new(env: EnvName, method: Method, m: &Metrics) -> Self {
        Row {
            env,
            method,
            metrics: *m,
        }
    }
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x))
}

/// Settling time: `never` when in contact but not settled, `-` without contact.
pub fn settle(m: &Metrics) -> String {
    match (m.settle_s, m.first_contact_s) {
        (Some(v), _) => format!("{v:.2}"),
        (None, Some(_)) => "never".to_string(),
        _ => "-".to_string(),
    }
}

/// Lays out `cells` (header, units, then rows) in aligned columns, the first `left` of
/// them left-aligned, with a rule under the units.
pub fn align(cells: &[Vec<String>], left: usize) -> String {
    let n = cells.first().map_or(0, |r| r.len());
    let widths: Vec<usize> = (0..n)
        .map(|c| {
            cells
                .iter()
                .map(|row| row[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for (k, row) in cells.iter().enumerate() {
        let mut line = String::new();
        for c in 0..n {
            let cell = &row[c];
            let pad = widths[c] - cell.chars().count();
            if c < left {
                line.push_str(cell);
                line.push_str(&" ".repeat(pad));
            } else {
                line.push_str(&" ".repeat(pad));
                line.push_str(cell);
            }
            if c + 1 < n {
                line.push_str("  ");
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
        if k == 1 {
            let total: usize = widths.iter().sum::<usize>() + 2 * (n.max(1) - 1);
            out.push_str(&"-".repeat(total));
            out.push('\n');
        }
    }
    out
}

/// The aligned table, with a legend.
pub fn render(rows: &[Row]) -> String {
    let header = [
        "env",
        "method",
        "contact",
        "switch",
        "peak",
        "floor",
        "seps",
        "seps",
        "apart",
        "settle",
        "steady err",
        "ripple",
        "est rms",
        "est rms",
    ];
    let units = [
        "",
        "",
        "s",
        "s",
        "x|Fref|",
        "x|Fref|",
        "all",
        "switch",
        "s",
        "s",
        "%",
        "%",
        "contact %",
        "steady %",
    ];
    let mut cells: Vec<Vec<String>> = vec![
        header.iter().map(|s| s.to_string()).collect(),
        units.iter().map(|s| s.to_string()).collect(),
    ];
    let count = |v: Option<u32>| v.map_or("-".to_string(), |v| v.to_string());
    for r in rows {
        let m = &r.metrics;
        cells.push(vec![
            r.env.name().to_string(),
            r.method.name().to_string(),
            f(m.first_contact_s, 4),
            f(m.switch_s, 3),
            f(m.peak_ratio, 2),
            f(m.floor_ratio, 2),
            count(m.separations),
            count(m.separations_after_switch),
            f(m.separated_s, 3),
            settle(m),
            pct(m.steady_err_ratio),
            pct(m.ripple_ratio),
            pct(m.est_rms_contact_ratio),
            pct(m.est_rms_steady_ratio),
        ]);
    }
    let mut out = align(&cells, 2);
    out.push_str(
        "contact: first contact (physics rate); switch: first control period in force mode; peak: largest\n\
         |contact torque| of the run at the physics rate; floor: the impact floor (two-inertia joint, passive\n\
         until one period plus the sensor delay after the force reaches F_th, then pulled back with the drive's\n\
         full torque); seps: losses of contact after first contact (any duration), all / starting after the\n\
         switch; apart: time without contact after first contact; settle: from first contact until within\n\
         5 % of Fref for good; steady err: |mean - Fref| and ripple: rms about the mean, over the last 1 s;\n\
         est rms (sensorless estimate vs truth): from 50 ms after contact to the end, and over the last 2 s;\n\
         all in % of |Fref|.\n",
    );
    out
}
