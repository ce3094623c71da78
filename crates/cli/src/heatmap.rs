//! The grid benchmark's heatmaps (PNG): one row per method, two maps per row, surface
//! stiffness `K_en` across and approach speed down, each cell annotated with its value.
//!
//! Fixed colour scales (the same in every figure), piecewise linear between the stops and
//! clamped beyond them; the criterion's limit is always yellow, so passing cells are green
//! to yellow and failing ones orange to red:
//! - settle time: green at 0 s, yellow at 0.5 s (the limit), red at 2 s and above; a run
//!   that never settles is dark grey, marked `never`;
//! - peak/floor (`peak / max(|F_ref|, floor)`): green at 1.0 and below, yellow at 1.10
//!   (the limit), red at 2.0 and above.
//!
//! A cell that fails the map's criterion has a thick black border and `FAIL` under its
//! value. Each row's title gives the cells that pass all four criteria.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;
use softtouch_sim::Method;

use crate::grid::{summary, Cell, PEAK_LIMIT, SETTLE_LIMIT};
use crate::plot::{fonts, write_png, FONT};
use crate::Failure;

const GREEN: (f64, f64, f64) = (26.0, 152.0, 80.0);
const YELLOW: (f64, f64, f64) = (254.0, 224.0, 139.0);
const RED: (f64, f64, f64) = (215.0, 48.0, 39.0);
const NEVER: RGBColor = RGBColor(90, 90, 90);

/// The colour of `v` on the scale green at `lo`, yellow at `mid`, red at `hi`.
fn scale(v: f64, lo: f64, mid: f64, hi: f64) -> RGBColor {
    let mix = |a: (f64, f64, f64), b: (f64, f64, f64), s: f64| {
        let s = s.clamp(0.0, 1.0);
        RGBColor(
            (a.0 + s * (b.0 - a.0)).round() as u8,
            (a.1 + s * (b.1 - a.1)).round() as u8,
            (a.2 + s * (b.2 - a.2)).round() as u8,
        )
    };
    if v <= mid {
        mix(GREEN, YELLOW, (v - lo) / (mid - lo))
    } else {
        mix(YELLOW, RED, (v - mid) / (hi - mid))
    }
}

/// Which map.
#[derive(Clone, Copy)]
enum Map {
    Settle,
    Peak,
}

impl Map {
    fn title(self) -> &'static str {
        match self {
            Map::Settle => "settle time from first contact [s] (limit 0.5 s)",
            Map::Peak => "peak / max(|Fref|, floor) (limit 1.10)",
        }
    }
    /// Colour, text, and whether the cell fails this map's criterion.
    fn cell(self, c: &Cell) -> (RGBColor, String, bool) {
        match self {
            Map::Settle => match c.metrics.settle_s {
                Some(s) => (
                    scale(s, 0.0, SETTLE_LIMIT, 2.0),
                    format!("{s:.2}"),
                    !c.pass.pass_settle,
                ),
                None => (NEVER, "never".into(), true),
            },
            Map::Peak => match c.peak_over_floor {
                Some(p) => (
                    scale(p, 1.0, PEAK_LIMIT, 2.0),
                    format!("{p:.2}"),
                    !c.pass.pass_peak,
                ),
                None => (NEVER, "-".into(), true),
            },
        }
    }
    /// Colour bar stops: (value, label).
    fn stops(self) -> Vec<(f64, String)> {
        match self {
            Map::Settle => [0.0, 0.25, 0.5, 1.0, 1.5, 2.0]
                .iter()
                .map(|v| (*v, format!("{v}")))
                .collect(),
            Map::Peak => [1.0, 1.1, 1.25, 1.5, 1.75, 2.0]
                .iter()
                .map(|v| (*v, format!("{v}")))
                .collect(),
        }
    }
    fn colour(self, v: f64) -> RGBColor {
        match self {
            Map::Settle => scale(v, 0.0, SETTLE_LIMIT, 2.0),
            Map::Peak => scale(v, 1.0, PEAK_LIMIT, 2.0),
        }
    }
}

type DrawResult = Result<(), String>;

#[allow(clippy::too_many_arguments)]
fn map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    which: Map,
    cells: &[&Cell],
    stiffness: &[f64],
    speeds: &[f64],
) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let center = Pos::new(HPos::Center, VPos::Center);
    let text = |size: u32| (FONT, size).into_font().color(&BLACK).pos(center);
    area.draw(&Text::new(which.title(), (w / 2, 16), text(16)))
        .map_err(e)?;
    // Grid area: left margin for the speed labels, bottom for K_en labels and the bar.
    let (x0, y0, x1, y1) = (90, 36, w - 20, h - 110);
    let nx = stiffness.len().max(1) as i32;
    let ny = speeds.len().max(1) as i32;
    let (cw, ch) = ((x1 - x0) / nx, (y1 - y0) / ny);
    for (iy, &v) in speeds.iter().enumerate() {
        let y = y0 + iy as i32 * ch + ch / 2;
        area.draw(&Text::new(format!("{v}"), (x0 - 30, y), text(15)))
            .map_err(e)?;
    }
    area.draw(&Text::new(
        "speed [rad/s]",
        (14, y0 + (y1 - y0) / 2),
        (FONT, 14)
            .into_font()
            .transform(FontTransform::Rotate270)
            .color(&BLACK)
            .pos(center),
    ))
    .map_err(e)?;
    for (ix, &k) in stiffness.iter().enumerate() {
        let x = x0 + ix as i32 * cw + cw / 2;
        area.draw(&Text::new(format!("{k:.0e}"), (x, y1 + 14), text(15)))
            .map_err(e)?;
    }
    area.draw(&Text::new(
        "surface stiffness K_en [N·m/rad]",
        (x0 + (x1 - x0) / 2, y1 + 36),
        text(14),
    ))
    .map_err(e)?;
    for (iy, &v) in speeds.iter().enumerate() {
        for (ix, &k) in stiffness.iter().enumerate() {
            let Some(c) = cells.iter().find(|c| c.k_en == k && c.speed == v) else {
                continue;
            };
            let (colour, label, fail) = which.cell(c);
            let (cx0, cy0) = (x0 + ix as i32 * cw, y0 + iy as i32 * ch);
            let (cx1, cy1) = (cx0 + cw, cy0 + ch);
            area.draw(&Rectangle::new([(cx0, cy0), (cx1, cy1)], colour.filled()))
                .map_err(e)?;
            let ink = if colour == NEVER { WHITE } else { BLACK };
            let (mx, my) = ((cx0 + cx1) / 2, (cy0 + cy1) / 2);
            let bold = (FONT, 20)
                .into_font()
                .style(FontStyle::Bold)
                .color(&ink)
                .pos(center);
            let dy = if fail { -10 } else { 0 };
            area.draw(&Text::new(label, (mx, my + dy), bold))
                .map_err(e)?;
            if fail {
                area.draw(&Text::new(
                    "FAIL",
                    (mx, my + 14),
                    (FONT, 14).into_font().color(&ink).pos(center),
                ))
                .map_err(e)?;
                area.draw(&Rectangle::new(
                    [(cx0 + 2, cy0 + 2), (cx1 - 2, cy1 - 2)],
                    BLACK.stroke_width(4),
                ))
                .map_err(e)?;
            }
            area.draw(&Rectangle::new(
                [(cx0, cy0), (cx1, cy1)],
                WHITE.stroke_width(1),
            ))
            .map_err(e)?;
        }
    }
    // Colour bar.
    let stops = which.stops();
    let (lo, hi) = (stops[0].0, stops[stops.len() - 1].0);
    let (bx0, bx1, by0, by1) = (x0, x1 - 90, h - 56, h - 36);
    for px in bx0..bx1 {
        let v = lo + (hi - lo) * (px - bx0) as f64 / (bx1 - bx0) as f64;
        area.draw(&Rectangle::new(
            [(px, by0), (px + 1, by1)],
            which.colour(v).filled(),
        ))
        .map_err(e)?;
    }
    area.draw(&Rectangle::new(
        [(bx0, by0), (bx1, by1)],
        BLACK.stroke_width(1),
    ))
    .map_err(e)?;
    for (v, label) in &stops {
        let px = bx0 + ((v - lo) / (hi - lo) * (bx1 - bx0) as f64).round() as i32;
        area.draw(&PathElement::new(vec![(px, by1), (px, by1 + 5)], BLACK))
            .map_err(e)?;
        let l = if *v == hi {
            format!("≥{label}")
        } else {
            label.clone()
        };
        area.draw(&Text::new(l, (px, by1 + 14), text(13)))
            .map_err(e)?;
    }
    if matches!(which, Map::Settle) {
        area.draw(&Rectangle::new(
            [(bx1 + 20, by0), (bx1 + 40, by1)],
            NEVER.filled(),
        ))
        .map_err(e)?;
        area.draw(&Text::new(
            "never",
            (bx1 + 45, (by0 + by1) / 2),
            (FONT, 13)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(e)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cells: &[Cell],
    methods: &[Method],
    stiffness: &[f64],
    speeds: &[f64],
) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(50);
    top.titled(
        "softtouch bench-touch --grid: touch quality over surface stiffness and approach speed",
        (FONT, 22).into_font().style(FontStyle::Bold),
    )
    .map_err(e)?;
    let rows = body.split_evenly((methods.len().max(1), 1));
    let sums = summary(cells, methods);
    for ((row, &m), (_, pass, total)) in rows.iter().zip(methods).zip(sums) {
        let (head, rest) = row.split_vertically(34);
        head.titled(
            &format!("{m}: {pass}/{total} cells pass all four criteria"),
            (FONT, 19).into_font().style(FontStyle::Bold),
        )
        .map_err(e)?;
        let of: Vec<&Cell> = cells.iter().filter(|c| c.method == m).collect();
        let halves = rest.split_evenly((1, 2));
        map(&halves[0], Map::Settle, &of, stiffness, speeds)?;
        map(&halves[1], Map::Peak, &of, stiffness, speeds)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draws the heatmaps of `cells` as PNG for `dest`; returns the complete file under its
/// temporary name (see [`crate::plot::write_png`]).
pub fn heatmap(
    dest: &Path,
    cells: &[Cell],
    methods: &[Method],
    stiffness: &[f64],
    speeds: &[f64],
) -> Result<crate::output::Pending, Failure> {
    fonts();
    let cell_w = 120u32;
    let cell_h = 62u32;
    let map_w = 110 + cell_w * stiffness.len() as u32;
    let w = (2 * map_w).max(900);
    let row_h = 34 + 36 + 110 + cell_h * speeds.len() as u32;
    let h = 50 + row_h * methods.len().max(1) as u32;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root, cells, methods, stiffness, speeds)
            .map_err(|m| Failure(format!("cannot draw {}: {m}", dest.display())))?;
    }
    write_png(dest, w, h, &buf)
}
