//! The paper's figures (Fig. 7-10, 13-16) as PNG: per run (one column each), the touching
//! joint's load position, load velocity, reaction torque with its reference, and the
//! sensorless estimate against the ground truth, with the switch to force control marked by
//! a vertical line; below them a zoom on the touch: the first 100 ms after first contact at
//! the physics rate ([`softtouch_sim::ScenarioResult::impact`]), with the impact peak
//! annotated (value and time) and the impact floor. The 1 kHz records miss the impact peak
//! (it lasts a few physics steps); the reaction-torque panel marks it too. Legends sit in a
//! strip above each panel, never over the data. Text uses DejaVu Sans compiled into the
//! binary (the `dejavu` crate), so no system font is needed.

use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use softtouch_sim::scenario::{IMPACT_LEAD, IMPACT_WINDOW};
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

/// How a series is drawn (and shown in its legend).
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Solid,
    Dashed,
    /// A filled dot at each point.
    Dot,
}

struct Series {
    name: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    kind: Kind,
}

impl Series {
    fn new(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor, kind: Kind) -> Self {
        Series {
            name: name.into(),
            points,
            color,
            kind,
        }
    }
}

const TRUE: RGBColor = RGBColor(20, 20, 20);
const EST: RGBColor = RGBColor(214, 39, 40);
const REF: RGBColor = RGBColor(31, 119, 180);
const SWITCH: RGBColor = RGBColor(44, 160, 44);
const FLOOR: RGBColor = RGBColor(148, 103, 189);
const PEAK: RGBColor = RGBColor(255, 127, 14);

/// The impact peak of the trace: its signed value (N·m) and time (s).
fn impact_peak(r: &ScenarioResult) -> Option<(f64, f64)> {
    let tr = &r.impact;
    let (_, t) = tr.peak()?;
    let k = tr.time.iter().position(|&x| x == t)?;
    Some((tr.contact_torque[k], t))
}

/// The rate of the physics steps, Hz, as text.
fn physics_rate(r: &ScenarioResult) -> String {
    let hz = 1.0 / r.config.physics_dt;
    if hz >= 1000.0 {
        format!("{} kHz", (hz / 100.0).round() / 10.0)
    } else {
        format!("{hz:.0} Hz")
    }
}

fn series(r: &ScenarioResult, row: usize) -> Vec<Series> {
    let j = r.touch_joint;
    let pick = |f: &dyn Fn(&softtouch_sim::Record) -> f64| -> Vec<(f64, f64)> {
        r.records.iter().map(|x| (x.t, f(x))).collect()
    };
    match row {
        0 => vec![
            Series::new("true θL", pick(&|x| x.link_angle[j]), TRUE, Kind::Solid),
            Series::new(
                "observer estimate",
                pick(&|x| x.est_link_angle[j]),
                EST,
                Kind::Dashed,
            ),
        ],
        1 => vec![
            Series::new("true ωL", pick(&|x| x.link_speed[j]), TRUE, Kind::Solid),
            Series::new(
                "observer estimate",
                pick(&|x| x.est_link_speed[j]),
                EST,
                Kind::Dashed,
            ),
        ],
        2 => {
            let t0 = switch_time(r).unwrap_or(0.0);
            let t1 = r.records.last().map_or(0.0, |x| x.t);
            let mut v = vec![
                Series::new(
                    "reaction torque τext (true, 1 kHz)",
                    pick(&|x| x.contact_torque[j]),
                    TRUE,
                    Kind::Solid,
                ),
                Series::new(
                    format!("reference Fref = {} N·m", r.config.force_ref),
                    vec![(t0, r.config.force_ref), (t1, r.config.force_ref)],
                    REF,
                    Kind::Dashed,
                ),
            ];
            if let Some((p, tp)) = impact_peak(r) {
                v.push(Series::new(
                    format!("impact peak {p:.1} N·m ({}, zoom below)", physics_rate(r)),
                    vec![(tp, p)],
                    PEAK,
                    Kind::Dot,
                ));
            }
            v
        }
        _ => vec![
            Series::new(
                "ground truth τext",
                pick(&|x| x.contact_torque[j]),
                TRUE,
                Kind::Solid,
            ),
            Series::new(
                "sensorless estimate (eq. 5)",
                pick(&|x| x.est_external_torque[j]),
                EST,
                Kind::Solid,
            ),
        ],
    }
}

/// The zoom on the touch: times in ms after first contact.
fn zoom_series(r: &ScenarioResult) -> Vec<Series> {
    let tr = &r.impact;
    let Some(t0) = tr.first_contact_s else {
        return Vec::new();
    };
    let ms = |t: f64| (t - t0) * 1e3;
    let (x0, x1) = zoom_range();
    let mut v = vec![
        Series::new(
            format!("true τext, every physics step ({})", physics_rate(r)),
            tr.time
                .iter()
                .zip(&tr.contact_torque)
                .map(|(&t, &f)| (ms(t), f))
                .collect(),
            TRUE,
            Kind::Solid,
        ),
        Series::new(
            "sensorless estimate (control rate)",
            tr.control_time
                .iter()
                .zip(&tr.estimate)
                .map(|(&t, &f)| (ms(t), f))
                .collect(),
            EST,
            Kind::Solid,
        ),
        Series::new(
            format!("Fref = {} N·m", r.config.force_ref),
            vec![(x0, r.config.force_ref), (x1, r.config.force_ref)],
            REF,
            Kind::Dashed,
        ),
    ];
    if let Some(f) = r.metrics.floor_ratio {
        let y = f * r.config.force_ref.abs() * r.config.force_ref.signum();
        v.push(Series::new(
            format!("impact floor {y:.1} N·m (lower bound)"),
            vec![(x0, y), (x1, y)],
            FLOOR,
            Kind::Dashed,
        ));
    }
    v
}

/// The zoom's time axis, ms after first contact.
fn zoom_range() -> (f64, f64) {
    (-IMPACT_LEAD * 1e3, IMPACT_WINDOW * 1e3)
}

/// The zoom's peak label: value and time, and the whole run's peak if it is elsewhere.
fn peak_label(r: &ScenarioResult) -> Option<(f64, f64, String)> {
    let (p, tp) = impact_peak(r)?;
    let t0 = r.impact.first_contact_s?;
    let mut s = format!("peak {p:.1} N·m at {:+.1} ms ({tp:.4} s)", (tp - t0) * 1e3);
    if let Some(run) = r.metrics.peak_ratio.map(|x| x * r.config.force_ref.abs()) {
        if run > p.abs() * (1.0 + 1e-9) {
            s.push_str(&format!("; whole run: {run:.1} N·m, later"));
        }
    }
    Some(((tp - t0) * 1e3, p, s))
}

fn row_label(row: usize) -> &'static str {
    match row {
        0 => "load position θL [rad]",
        1 => "load velocity ωL [rad/s]",
        2 => "reaction torque [N·m]",
        3 => "external torque [N·m]",
        _ => "torque [N·m]",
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

/// One legend entry: its sample (line, dashes or dot) and text.
struct Entry {
    name: String,
    color: RGBColor,
    kind: Kind,
    width: u32,
}

const LEGEND_FONT: u32 = 14;
const LEGEND_LINE: i32 = 20;
const LEGEND_SAMPLE: i32 = 24;
/// Left edge of the plotting area in a panel (margin + y label area), px.
const PLOT_LEFT: i32 = 8 + 70;

/// Lays `entries` out in rows across `width` px from [`PLOT_LEFT`]: the top-left of each.
fn legend_layout(entries: &[Entry], width: i32) -> Vec<(i32, i32)> {
    let (mut x, mut y) = (PLOT_LEFT, 2);
    let mut out = Vec::with_capacity(entries.len());
    for e in entries {
        let w = LEGEND_SAMPLE + 6 + e.width as i32 + 18;
        if x > PLOT_LEFT && x + w > width {
            x = PLOT_LEFT;
            y += LEGEND_LINE;
        }
        out.push((x, y));
        x += w;
    }
    out
}

/// Splits a legend strip (as high as the entries need) off the top of `area`, draws the
/// legend in it and returns the rest.
fn with_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, Kind)],
) -> Result<DrawingArea<DB, Shift>, String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let font: TextStyle = (FONT, LEGEND_FONT).into();
    let measured: Vec<Entry> = entries
        .iter()
        .map(|(name, color, kind)| {
            let width = area.estimate_text_size(name, &font).map_or(0, |s| s.0);
            Entry {
                name: name.clone(),
                color: *color,
                kind: *kind,
                width,
            }
        })
        .collect();
    let width = area.dim_in_pixel().0 as i32;
    let pos = legend_layout(&measured, width);
    let rows = pos.last().map_or(0, |p| (p.1 - 2) / LEGEND_LINE + 1);
    let (strip, rest) = area.split_vertically((rows * LEGEND_LINE + 6) as u32);
    for (en, &(x, y)) in measured.iter().zip(&pos) {
        let mid = y + LEGEND_LINE / 2;
        let style = en.color.stroke_width(2);
        match en.kind {
            Kind::Solid => strip
                .draw(&PathElement::new(
                    vec![(x, mid), (x + LEGEND_SAMPLE, mid)],
                    style,
                ))
                .map_err(e)?,
            Kind::Dashed => {
                for k in 0..3 {
                    let a = x + k * 9;
                    strip
                        .draw(&PathElement::new(vec![(a, mid), (a + 6, mid)], style))
                        .map_err(e)?;
                }
            }
            Kind::Dot => strip
                .draw(&Circle::new(
                    (x + LEGEND_SAMPLE / 2, mid),
                    5,
                    en.color.filled(),
                ))
                .map_err(e)?,
        }
        strip
            .draw(&Text::new(
                en.name.clone(),
                (x + LEGEND_SAMPLE + 6, y + 2),
                font.clone(),
            ))
            .map_err(e)?;
    }
    Ok(rest)
}

/// The annotation of a point: where it is, its text.
struct Annotation {
    at: (f64, f64),
    text: String,
}

/// One panel: the legend strip above, the chart below. `marks` are vertical lines (x, label,
/// colour); `note` is written beside its point, in a band beyond the data kept free for it.
#[allow(clippy::too_many_arguments)]
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    xlabel: &str,
    ylabel: &str,
    data: &[Series],
    marks: &[(f64, String, RGBColor)],
    note: Option<&Annotation>,
) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut entries: Vec<(String, RGBColor, Kind)> = marks
        .iter()
        .map(|(_, l, c)| (l.clone(), *c, Kind::Solid))
        .collect();
    entries.extend(data.iter().map(|s| (s.name.clone(), s.color, s.kind)));
    let area = with_legend(area, &entries)?;
    // A band beyond the data for the note, on the side of its point.
    let (d0, d1) = (y0, y1);
    let (mut y0, mut y1) = (y0, y1);
    if let Some(n) = note {
        let band = 0.2 * (y1 - y0);
        if n.at.1 < 0.5 * (y0 + y1) {
            y0 -= band;
        } else {
            y1 += band;
        }
    }
    let mut chart = ChartBuilder::on(&area)
        .margin(8)
        .margin_right(16)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e)?;
    for (x, _, color) in marks {
        chart
            .draw_series(LineSeries::new(
                vec![(*x, y0), (*x, y1)],
                color.stroke_width(2),
            ))
            .map_err(e)?;
    }
    for s in data {
        let style = s.color.stroke_width(2);
        let pts = s.points.iter().copied();
        match s.kind {
            Kind::Dashed => chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                .map(|_| ()),
            Kind::Solid => chart.draw_series(LineSeries::new(pts, style)).map(|_| ()),
            Kind::Dot => chart
                .draw_series(pts.map(|p| Circle::new(p, 5, s.color.filled())))
                .map(|_| ()),
        }
        .map_err(e)?;
    }
    if let Some(n) = note {
        // The text in the band (beyond every data point), left-aligned at the point
        // (right-aligned in the right half), with a leader line from the point.
        let below = n.at.1 < 0.5 * (d0 + d1);
        let ty = if below { d0 } else { d1 };
        let h = if n.at.0 < 0.5 * (x0 + x1) {
            HPos::Left
        } else {
            HPos::Right
        };
        let v = if below { VPos::Top } else { VPos::Bottom };
        let style = (FONT, 15)
            .into_font()
            .style(FontStyle::Bold)
            .color(&PEAK)
            .pos(Pos::new(h, v));
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![n.at, (n.at.0, ty)],
                PEAK.stroke_width(1),
            )))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Circle::new(n.at, 6, PEAK.filled())))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                n.text.clone(),
                (n.at.0, ty),
                style,
            )))
            .map_err(e)?;
    }
    Ok(())
}

/// Rows per column: four over the whole run, the zoom on the touch.
const ROWS: usize = 5;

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
        .map(|(_, r)| {
            let mut rows: Vec<Vec<Series>> = (0..ROWS - 1).map(|row| series(r, row)).collect();
            rows.push(zoom_series(r));
            rows
        })
        .collect();
    let ranges: Vec<(f64, f64)> = (0..ROWS)
        .map(|row| {
            let all: Vec<&[Series]> = data.iter().map(|d| d[row].as_slice()).collect();
            range(&all)
        })
        .collect();
    let cols = body.split_evenly((1, runs.len()));
    for (c, col) in cols.iter().enumerate() {
        let (head, rest) = col.split_vertically(34);
        let r = runs[c].1;
        head.titled(&runs[c].0, (FONT, 20).into_font().style(FontStyle::Bold))
            .map_err(e)?;
        let switch = switch_time(r);
        let h = rest.dim_in_pixel().1;
        let (whole, zoom) = rest.split_vertically(h * 3 / 4);
        for (row, area) in whole.split_evenly((ROWS - 1, 1)).iter().enumerate() {
            let marks: Vec<(f64, String, RGBColor)> = switch
                .map(|ts| {
                    (
                        ts,
                        format!("switch to force control, t = {ts:.3} s"),
                        SWITCH,
                    )
                })
                .into_iter()
                .collect();
            panel(
                area,
                (0.0, x_max),
                ranges[row],
                "time [s]",
                row_label(row),
                &data[c][row],
                &marks,
                None,
            )?;
        }
        let zoom_title = match r.impact.first_contact_s {
            Some(t0) => format!(
                "the touch: first {:.0} ms after first contact (t = {t0:.4} s)",
                IMPACT_WINDOW * 1e3
            ),
            None => "the touch: no contact".to_string(),
        };
        let (zhead, zoom) = zoom.split_vertically(26);
        zhead
            .titled(&zoom_title, (FONT, 16).into_font().style(FontStyle::Bold))
            .map_err(e)?;
        let t0 = r.impact.first_contact_s.unwrap_or(0.0);
        let (x0, x1) = zoom_range();
        let marks: Vec<(f64, String, RGBColor)> = switch
            .map(|ts| (ts - t0) * 1e3)
            .filter(|&x| x >= x0 && x <= x1)
            .map(|x| (x, format!("switch at {x:+.1} ms"), SWITCH))
            .into_iter()
            .collect();
        let note = peak_label(r).map(|(x, y, text)| Annotation { at: (x, y), text });
        panel(
            &zoom,
            (x0, x1),
            ranges[ROWS - 1],
            "time after first contact [ms]",
            row_label(ROWS - 1),
            &data[c][ROWS - 1],
            &marks,
            note.as_ref(),
        )?;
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
    let (w, h) = (80 + 720 * runs.len() as u32, 1720u32);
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
