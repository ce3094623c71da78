//! The touch benchmark's table and JSON.

use serde::Serialize;
use softtouch_sim::{EnvName, Method, Metrics};

/// One row of the benchmark (`--json` keys).
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Environment.
    pub env: EnvName,
    /// Method.
    pub method: Method,
    /// Peak |contact torque| in the first second over |F_ref|.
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
    /// Time of first contact, s (table only).
    #[serde(skip)]
    pub first_contact_s: Option<f64>,
}

impl Row {
    /// The row of one run.
    pub fn new(env: EnvName, method: Method, m: &Metrics) -> Self {
        Row {
            env,
            method,
            peak_ratio: m.peak_ratio,
            rebounds: m.rebounds,
            zero_force_s: m.zero_force_s,
            settle_s: m.settle_s,
            steady_err_ratio: m.steady_err_ratio,
            est_rms_ratio: m.est_rms_ratio,
            floor_ratio: m.floor_ratio,
            first_contact_s: m.first_contact_s,
        }
    }
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x))
}

/// The aligned table, with a legend.
pub fn render(rows: &[Row]) -> String {
    let header = [
        "env",
        "method",
        "contact",
        "peak",
        "floor",
        "rebounds",
        "zero-force",
        "settle",
        "steady err",
        "est rms",
    ];
    let units = ["", "", "s", "x|Fref|", "x|Fref|", "", "s", "s", "%", "%"];
    let mut cells: Vec<Vec<String>> = vec![
        header.iter().map(|s| s.to_string()).collect(),
        units.iter().map(|s| s.to_string()).collect(),
    ];
    for r in rows {
        cells.push(vec![
            r.env.name().to_string(),
            r.method.name().to_string(),
            f(r.first_contact_s, 2),
            f(r.peak_ratio, 2),
            f(r.floor_ratio, 2),
            r.rebounds.map_or("-".to_string(), |v| v.to_string()),
            f(r.zero_force_s, 2),
            r.settle_s.map_or(
                if r.first_contact_s.is_some() {
                    "never".to_string()
                } else {
                    "-".to_string()
                },
                |v| format!("{v:.2}"),
            ),
            pct(r.steady_err_ratio),
            pct(r.est_rms_ratio),
        ]);
    }
    let n = header.len();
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
            if c < 2 {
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
            let total: usize = widths.iter().sum::<usize>() + 2 * (n - 1);
            out.push_str(&"-".repeat(total));
            out.push('\n');
        }
    }
    out.push_str(
        "contact: first contact; peak: largest |contact torque| in the first second; floor: the impact's\n\
         physical floor v*sqrt(K_en*J_L); rebounds: separations after contact; zero-force: time under 10 %\n\
         of |Fref| after contact; settle: until within 5 % of Fref for good; steady err and est rms\n\
         (sensorless estimate vs truth): over the last 2 s, in % of |Fref|.\n",
    );
    out
}
