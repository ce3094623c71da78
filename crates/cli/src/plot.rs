//! The paper's figures (Fig. 7-10, 13-16) as PNG: per run (one column each), the touching
//! joint's load position, load velocity, reaction torque with its reference, and the
//! sensorless estimate against the ground truth; the switch to force control is marked
//! with a vertical line. Text uses DejaVu Sans compiled into the binary (the `dejavu`
//! crate), so no system font is needed.

use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use softtouch_sim::ScenarioResult;

use crate::output::{create_part, write_error, Pending};
use crate::Failure;

/// The font family registered by [`fonts`].
pub const FONT: &str = "sans-serif";

/// Registers DejaVu Sans (once) as [`FONT`].
pub fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Time of the first switch to force control on the touching joint, s (the metric
/// `switch_s`: the start of the first control period in force mode).
pub fn switch_time(r: &ScenarioResult) -> Option<f64> {
    r.metrics.switch_s
}

struct Series {
    name: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
}

const TRUE: RGBColor = RGBColor(20, 20, 20);
const EST: RGBColor = RGBColor(214, 39, 40);
const REF: RGBColor = RGBColor(31, 119, 180);
const SWITCH: RGBColor = RGBColor(44, 160, 44);

fn series(r: &ScenarioResult, row: usize) -> Vec<Series> {
    let j = r.touch_joint;
    let pick = |f: &dyn Fn(&softtouch_sim::Record) -> f64| -> Vec<(f64, f64)> {
        r.records.iter().map(|x| (x.t, f(x))).collect()
    };
    match row {
        0 => vec![
            Series {
                name: "true θL".into(),
                points: pick(&|x| x.link_angle[j]),
                color: TRUE,
                dashed: false,
            },
            Series {
                name: "observer estimate".into(),
                points: pick(&|x| x.est_link_angle[j]),
                color: EST,
                dashed: true,
            },
        ],
        1 => vec![
            Series {
                name: "true ωL".into(),
                points: pick(&|x| x.link_speed[j]),
                color: TRUE,
                dashed: false,
            },
            Series {
                name: "observer estimate".into(),
                points: pick(&|x| x.est_link_speed[j]),
                color: EST,
                dashed: true,
            },
        ],
        2 => {
            let t0 = switch_time(r).unwrap_or(0.0);
            let t1 = r.records.last().map_or(0.0, |x| x.t);
            vec![
                Series {
                    name: "reaction torque τext (true)".into(),
                    points: pick(&|x| x.contact_torque[j]),
                    color: TRUE,
                    dashed: false,
                },
                Series {
                    name: format!("reference Fref = {} N·m", r.config.force_ref),
                    points: vec![(t0, r.config.force_ref), (t1, r.config.force_ref)],
                    color: REF,
                    dashed: true,
                },
            ]
        }
        _ => vec![
            Series {
                name: "ground truth τext".into(),
                points: pick(&|x| x.contact_torque[j]),
                color: TRUE,
                dashed: false,
            },
            Series {
                name: "sensorless estimate (eq. 5)".into(),
                points: pick(&|x| x.est_external_torque[j]),
                color: EST,
                dashed: false,
            },
        ],
    }
}

fn row_style(row: usize) -> (&'static str, SeriesLabelPosition) {
    match row {
        0 => ("load position θL [rad]", SeriesLabelPosition::UpperRight),
        1 => ("load velocity ωL [rad/s]", SeriesLabelPosition::LowerRight),
        2 => ("reaction torque [N·m]", SeriesLabelPosition::LowerLeft),
        _ => ("external torque [N·m]", SeriesLabelPosition::LowerLeft),
    }
}

/// Axis tick text: at most 3 decimals, no "-0".
fn tick(v: f64) -> String {
    let r = (v * 1000.0).round() / 1000.0;
    if r.abs() < 1e-9 {
        "0".to_string()
    } else {
        format!("{r}")
    }
}

type DrawResult = Result<(), String>;

fn range(all: &[&[Series]]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in all.iter().flat_map(|v| v.iter()) {
        for &(_, y) in &s.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-6);
    (lo - 0.08 * span, hi + 0.08 * span)
}

#[allow(clippy::too_many_arguments)]
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x_max: f64,
    (y0, y1): (f64, f64),
    ylabel: &str,
    legend: SeriesLabelPosition,
    data: &[Series],
    switch: Option<f64>,
) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(16)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(ylabel)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e)?;
    if let Some(ts) = switch {
        chart
            .draw_series(LineSeries::new(
                vec![(ts, y0), (ts, y1)],
                SWITCH.stroke_width(2),
            ))
            .map_err(e)?
            .label(format!("switch to force control, t = {ts:.3} s"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], SWITCH.stroke_width(2)));
    }
    for s in data {
        let style = s.color.stroke_width(2);
        let color = s.color;
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 5, style))
                .map_err(e)?
        } else {
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), style))
                .map_err(e)?
        };
        anno.label(s.name.clone()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
        });
    }
    chart
        .configure_series_labels()
        .position(legend)
        .margin(10)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, 14))
        .draw()
        .map_err(e)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    runs: &[(String, &ScenarioResult)],
) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(46);
    top.titled(title, (FONT, 24).into_font().style(FontStyle::Bold))
        .map_err(e)?;
    let x_max = runs
        .iter()
        .filter_map(|(_, r)| r.records.last().map(|x| x.t))
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let data: Vec<Vec<Vec<Series>>> = runs
        .iter()
        .map(|(_, r)| (0..4).map(|row| series(r, row)).collect())
        .collect();
    let ranges: Vec<(f64, f64)> = (0..4)
        .map(|row| {
            let all: Vec<&[Series]> = data.iter().map(|d| d[row].as_slice()).collect();
            range(&all)
        })
        .collect();
    let cols = body.split_evenly((1, runs.len()));
    for (c, col) in cols.iter().enumerate() {
        let (head, rest) = col.split_vertically(34);
        head.titled(&runs[c].0, (FONT, 20).into_font().style(FontStyle::Bold))
            .map_err(e)?;
        let switch = switch_time(runs[c].1);
        for (row, area) in rest.split_evenly((4, 1)).iter().enumerate() {
            let (label, legend) = row_style(row);
            panel(
                area,
                x_max,
                ranges[row],
                label,
                legend,
                &data[c][row],
                switch,
            )?;
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draws `runs` (one column each, with its title) as PNG for `dest`; returns the complete
/// file under its temporary name (see [`write_png`]).
pub fn figure(
    dest: &Path,
    title: &str,
    runs: &[(String, &ScenarioResult)],
) -> Result<Pending, Failure> {
    fonts();
    let (w, h) = (80 + 720 * runs.len() as u32, 1320u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root, title, runs)
            .map_err(|m| Failure(format!("cannot draw {}: {m}", dest.display())))?;
    }
    write_png(dest, w, h, &buf)
}

/// Writes an RGB buffer of `w` x `h` pixels as PNG for `dest`, under a unique temporary
/// name; returns it complete ([`Pending::commit`] renames it onto `dest`).
pub fn write_png(dest: &Path, w: u32, h: u32, buf: &[u8]) -> Result<Pending, Failure> {
    crate::output::check_output(dest)?;
    let (file, part) = create_part(dest)?;
    // Removes the part on any failure below.
    let pending = Pending::new(part, dest.to_path_buf());
    let enc_err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(e) => write_error(dest, &e),
        e => Failure(format!("cannot write {}: {e}", dest.display())),
    };
    let mut out = BufWriter::new(file);
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(enc_err)?;
        wr.write_image_data(buf).map_err(enc_err)?;
        wr.finish().map_err(enc_err)?;
    }
    out.flush().map_err(|e| write_error(dest, &e))?;
    let file = out.into_inner().map_err(|e| write_error(dest, e.error()))?;
    file.sync_all().map_err(|e| write_error(dest, &e))?;
    Ok(pending)
}
