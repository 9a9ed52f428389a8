//! The report as one self-contained HTML page: the summary tables, then each figure an inline SVG
//! drawn with plotters (no external assets, no script). Series are decimated for drawing only
//! (min/max per pixel column, [`super::series::envelope`]); every number in the tables is over
//! all samples.

use super::series::{self, bin_mean, envelope, envelope_max, innovation_labels, runs, Axes, ErrorSeries, SourceSeries};
use super::{Flight, ModeOrigin, ReportError, Summary, SETTLE_S};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Figure width, px.
const WIDTH_PX: u32 = 1000;
/// Height of one panel, px.
const PANEL_PX: u32 = 230;
const C_COR: RGBColor = RGBColor(31, 78, 156);
const C_RAW: RGBColor = RGBColor(217, 95, 2);
const C_BAND: RGBColor = RGBColor(120, 170, 215);
const C_GATE: RGBColor = RGBColor(200, 30, 30);
const C_EXPECT: RGBColor = RGBColor(40, 140, 60);
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 78, 156),
    RGBColor(217, 95, 2),
    RGBColor(27, 158, 119),
    RGBColor(117, 112, 179),
    RGBColor(231, 41, 138),
    RGBColor(102, 166, 30),
    RGBColor(166, 118, 29),
    RGBColor(80, 80, 80),
];

/// What the page says about where its data came from.
#[derive(Clone, Debug, Default)]
pub struct Meta {
    pub title: String,
    /// One line per input (file and what was read from it).
    pub inputs: Vec<String>,
}

/// The rendered page and how many figures (one `<svg>` each) it holds.
#[derive(Clone, Debug)]
pub struct Report {
    pub html: String,
    pub figures: usize,
}

fn err<E: std::fmt::Display>(e: E) -> ReportError {
    ReportError::Render(e.to_string())
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Draw one figure of `w`×`h` px into an SVG string.
fn figure(w: u32, h: u32, draw: impl FnOnce(&Area) -> Result<(), ReportError>) -> Result<String, ReportError> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok(s)
}

pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn fmt(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "—".into()
    }
}

/// A tick label: plain decimals (trailing zeros dropped, no "-0") from 0.001 to 10⁶, an exponent
/// otherwise.
fn tick(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return "0".into();
    }
    if !(1e-3..1e6).contains(&a) {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        return format!("{m}e{e}");
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A number for a caption: three significant digits.
fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return fmt(v, 0);
    }
    let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    if d > 6 {
        format!("{v:.2e}")
    } else {
        format!("{v:.d$}")
    }
}

/// The faint grid between the labelled lines.
const LIGHT: RGBColor = RGBColor(246, 246, 246);

/// Columns of decimation for a panel `w` px wide (one per pixel of the plotting area).
fn columns(w: u32) -> usize {
    (w.saturating_sub(90)).max(100) as usize
}

/// The 3σ band is drawn whole when it is at most this many times the largest error; wider, the
/// y range follows the error and the band fills the panel (said in its legend).
const BAND_FIT: f64 = 4.0;

/// Symmetric y half-range fitted after the settle time, and the band's 3σ maximum when the band
/// goes beyond it: the error, and its 3σ band unless that is more than [`BAND_FIT`] times wider.
fn half_range(t: &[f64], v: &[f64], sigma: Option<(&[f64], &[f64])>) -> (f64, Option<f64>) {
    let after = |t: &[f64], v: &[f64]| {
        let m = t.iter().zip(v).filter(|(t, v)| **t > SETTLE_S && v.is_finite()).map(|(_, v)| v.abs()).fold(0.0f64, f64::max);
        if m > 0.0 {
            m
        } else {
            v.iter().filter(|v| v.is_finite()).map(|v| v.abs()).fold(0.0f64, f64::max)
        }
    };
    let e = after(t, v);
    let b = sigma.map_or(0.0, |(ts, s)| 3.0 * after(ts, s));
    let (m, clipped) = if e > 0.0 && b > BAND_FIT * e { (1.25 * e, Some(b)) } else { (1.1 * e.max(b), None) };
    (if m > 0.0 { m } else { 1.0 }, clipped)
}

/// The gap that breaks a drawn line: three pixel columns or five sample periods, whichever is longer.
fn gap_s(t0: f64, t1: f64, cols: usize, t: &[f64]) -> f64 {
    let period = if t.len() > 1 { (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64 } else { 0.0 };
    (3.0 * (t1 - t0) / cols as f64).max(5.0 * period)
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Swatch {
    Line(RGBColor),
    Band,
    Dot(RGBColor),
    Cross(RGBColor),
    Dashed(RGBColor),
}

/// Legend text size, px, and the width of one character of it (plotters' naive text layout has
/// no font metrics, so the strip is laid out with an average width).
const LEGEND_FONT_PX: u32 = 13;
const LEGEND_CHAR_PX: i32 = 6;

/// The figure's legend as rows across its top (never over the data); the rest of the figure is
/// returned for the panels.
fn legend<'a>(root: &Area<'a>, entries: &[(Swatch, String)]) -> Result<Area<'a>, ReportError> {
    let (w, _) = root.dim_in_pixel();
    let width = |label: &str| 28 + label.chars().count() as i32 * LEGEND_CHAR_PX + 22;
    let mut rows = vec![Vec::new()];
    let mut x = 80;
    for e in entries {
        if x + width(&e.1) > w as i32 - 10 && !rows.last().is_some_and(|r: &Vec<_>| r.is_empty()) {
            rows.push(Vec::new());
            x = 80;
        }
        rows.last_mut().expect("one row at least").push((x, e));
        x += width(&e.1);
    }
    let strip = 8 + 20 * rows.len() as u32;
    let (top, rest) = root.split_vertically(strip);
    for (r, row) in rows.iter().enumerate() {
        let y = 14 + 20 * r as i32;
        for (x, (sw, label)) in row {
            let x = *x;
            match sw {
                Swatch::Line(c) => top.draw(&PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(2))),
                Swatch::Band => top.draw(&Rectangle::new([(x, y - 6), (x + 22, y + 6)], C_BAND.mix(0.45).filled())),
                Swatch::Dot(c) => top.draw(&Circle::new((x + 11, y), 3, c.filled())),
                Swatch::Cross(c) => top.draw(&Cross::new((x + 11, y), 4, c.stroke_width(1))),
                Swatch::Dashed(c) => top
                    .draw(&PathElement::new(vec![(x, y), (x + 8, y)], c.stroke_width(2)))
                    .and_then(|_| top.draw(&PathElement::new(vec![(x + 14, y), (x + 22, y)], c.stroke_width(2)))),
            }
            .map_err(err)?;
            top.draw(&Text::new(label.clone(), (x + 28, y - 7), ("sans-serif", LEGEND_FONT_PX))).map_err(err)?;
        }
    }
    Ok(rest)
}

/// The height of a figure of `panels` panels of `panel_px` under a legend of about `rows` rows.
fn height(panels: u32, panel_px: u32, rows: u32) -> u32 {
    panels * panel_px + 8 + 20 * rows
}

struct Panel<'a> {
    caption: String,
    y_desc: &'a str,
    t: (f64, f64),
    half_y: f64,
    /// The band's 3σ maximum when it is beyond the panel's range.
    band_beyond: Option<f64>,
}

type Linear = Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

/// Every panel's frame: its caption, margins and axis-label areas (`y_label_px` wide).
fn frame<'a, 'b>(area: &'a Area<'b>, caption: &str, y_label_px: u32) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, ("sans-serif", 15)).margin(8).margin_right(24).x_label_area_size(32).y_label_area_size(y_label_px);
    b
}

/// The grid and labels of a linear panel of y range ±`half_y`; a tick within a millionth of the
/// range of 0 is 0 (the axis steps leave rounding residue such as −2.78e-17).
fn mesh(chart: &mut ChartContext<SVGBackend, Linear>, y_desc: &str, half_y: f64) -> Result<(), ReportError> {
    let y_tick = move |v: &f64| if v.abs() < 1e-6 * half_y { "0".to_string() } else { tick(v) };
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc(y_desc)
        .x_label_formatter(&tick)
        .y_label_formatter(&y_tick)
        .light_line_style(LIGHT)
        .draw()
        .map_err(err)
}

/// One linear panel: σ band (±3 × the max-per-column σ), lines (min/max per column), clipped to
/// the panel's y range (values beyond it are drawn at its edge).
fn draw_linear(area: &Area, p: &Panel, band: Option<(&[f64], &[f64])>, lines: &[(&[f64], &[f64], RGBColor)]) -> Result<(), ReportError> {
    let (w, _) = area.dim_in_pixel();
    let cols = columns(w);
    let (t0, t1) = p.t;
    let h = p.half_y;
    let caption = match p.band_beyond {
        Some(b) => format!("{} (±3σ reaches {}: beyond the frame)", p.caption, sig3(b)),
        None => p.caption.clone(),
    };
    let mut chart = frame(area, &caption, 70).build_cartesian_2d(t0..t1, -h..h).map_err(err)?;
    mesh(&mut chart, p.y_desc, h)?;
    let clip = |v: f64| v.clamp(-h, h);
    if let Some((ts, s)) = band {
        let pts = envelope_max(ts, s, t0, t1, cols);
        for run in runs(&pts, gap_s(t0, t1, cols, ts)) {
            let mut poly: Vec<(f64, f64)> = run.iter().map(|(t, s)| (*t, clip(3.0 * s))).collect();
            poly.extend(run.iter().rev().map(|(t, s)| (*t, clip(-3.0 * s))));
            chart.draw_series(std::iter::once(Polygon::new(poly, C_BAND.mix(0.45).filled()))).map_err(err)?;
        }
    }
    for (ts, v, color) in lines {
        let pts = envelope(ts, v, t0, t1, cols);
        for run in runs(&pts, gap_s(t0, t1, cols, ts)) {
            chart.draw_series(LineSeries::new(run.iter().map(|(t, v)| (*t, clip(*v))), color.stroke_width(1))).map_err(err)?;
        }
    }
    Ok(())
}

/// Velocity or position error: per axis, the corrected error in its ±3σ band, and beside it the
/// raw INS error (its own scale: it is usually far larger).
fn error_figure(s: &ErrorSeries, span: (f64, f64), what: &str, unit: &str) -> Result<String, ReportError> {
    let cols_n = if s.raw.is_some() { 2 } else { 1 };
    let mut entries = vec![(Swatch::Line(C_COR), "corrected − truth".to_string())];
    if s.sigma.is_some() {
        entries.push((Swatch::Band, "±3σ published by the filter".into()));
    } else {
        entries.push((Swatch::Band, "no σ published for this quantity: no band".into()));
    }
    if s.raw.is_some() {
        entries.push((Swatch::Line(C_RAW), "raw INS − truth (right, own scale)".into()));
    }
    figure(WIDTH_PX, height(2, PANEL_PX, 1), |root| {
        let area = legend(root, &entries)?;
        let panels = area.split_evenly((2, cols_n));
        for (k, axis) in ["east", "north"].iter().enumerate() {
            let pick = |a: &Axes| if k == 0 { a.e.clone() } else { a.n.clone() };
            let cor = pick(&s.corrected);
            let sig = s.sigma.as_ref().map(|a| (a.t_s.clone(), pick(a)));
            let (half, band_beyond) = half_range(&s.t_s, &cor, sig.as_ref().map(|(t, v)| (t.as_slice(), v.as_slice())));
            let y_desc = format!("{axis}, {unit}");
            let p = Panel { caption: format!("{what} {axis}: corrected − truth"), y_desc: &y_desc, t: span, half_y: half, band_beyond };
            let band = sig.as_ref().map(|(t, v)| (t.as_slice(), v.as_slice()));
            draw_linear(&panels[k * cols_n], &p, band, &[(&s.t_s, &cor, C_COR)])?;
            if let Some(raw) = &s.raw {
                let r = pick(raw);
                let p = Panel {
                    caption: format!("{what} {axis}: raw INS − truth"),
                    y_desc: &y_desc,
                    t: span,
                    half_y: half_range(&raw.t_s, &r, None).0,
                    band_beyond: None,
                };
                draw_linear(&panels[k * cols_n + 1], &p, None, &[(&raw.t_s, &r, C_RAW)])?;
            }
        }
        Ok(())
    })
}

/// Height of the NIS panel, px: taller than the others, it spans decades.
const NIS_PANEL_PX: u32 = 280;
/// Bins of the NIS mean line across the span.
const NIS_BINS: usize = 100;

/// One source: each innovation component in its ±3σ band, and the NIS (log scale) with the gate
/// and the expected value (the dimension).
fn source_figure(s: &SourceSeries, gate: &super::Gate, span: (f64, f64)) -> Result<String, ReportError> {
    let entries = vec![
        (Swatch::Line(C_COR), "innovation".to_string()),
        (Swatch::Band, "±3 × innovation σ".into()),
        (Swatch::Dot(C_COR), "NIS, fused (min/max per pixel column)".into()),
        (Swatch::Line(BLACK), format!("NIS mean per {:.0} s", (span.1 - span.0) / NIS_BINS as f64)),
        (Swatch::Cross(C_GATE), "NIS, gated (each one)".into()),
        (Swatch::Line(C_GATE), "gate".into()),
        (Swatch::Dashed(C_EXPECT), "expected NIS mean = dimension".into()),
    ];
    figure(WIDTH_PX, height(s.dim as u32, PANEL_PX, 2) + NIS_PANEL_PX, |root| {
        let area = legend(root, &entries)?;
        let (h, _) = (area.dim_in_pixel().1, ());
        let (upper, nis_area) = area.split_vertically(h.saturating_sub(NIS_PANEL_PX));
        let panels = upper.split_evenly((s.dim.max(1), 1));
        let labels = innovation_labels(&s.name, s.dim);
        for k in 0..s.dim {
            let (half, band_beyond) = half_range(&s.t_s, &s.innovations[k], Some((&s.t_s, &s.innovation_std[k])));
            let p = Panel {
                caption: format!("{}: innovation {}", s.name, labels[k]),
                y_desc: "innovation",
                t: span,
                half_y: half,
                band_beyond,
            };
            draw_linear(&panels[k], &p, Some((&s.t_s, &s.innovation_std[k])), &[(&s.t_s, &s.innovations[k], C_COR)])?;
        }
        draw_nis(&nis_area, s, gate, span)
    })
}

fn draw_nis(area: &Area, s: &SourceSeries, gate: &super::Gate, span: (f64, f64)) -> Result<(), ReportError> {
    let (w, _) = area.dim_in_pixel();
    let cols = columns(w);
    let (t0, t1) = span;
    let finite: Vec<f64> = s.nis.iter().copied().filter(|v| v.is_finite() && *v > 0.0).collect();
    let dim = s.dim.max(1) as f64;
    let hi = finite.iter().copied().fold(gate.threshold.unwrap_or(dim) * 3.0, f64::max);
    let lo = (dim * 1e-3).max(finite.iter().copied().fold(f64::INFINITY, f64::min)).min(0.1);
    let floor = |v: f64| v.clamp(lo, hi);
    let gated_n = s.gated.iter().filter(|g| **g).count();
    let gate_text = match (gate.threshold, gate.probability) {
        (Some(g), Some(p)) => format!("gate {} = χ²({} dof) quantile at p = {p}", sig3(g), s.dim),
        _ => "no gate".into(),
    };
    let mut chart = frame(area, &format!("{}: NIS (log scale); {gate_text}; {gated_n} gated", s.name), 70)
        .build_cartesian_2d(t0..t1, (lo..hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("NIS")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .light_line_style(LIGHT)
        .draw()
        .map_err(err)?;
    let fused_t: Vec<f64> = s.t_s.iter().zip(&s.gated).filter(|(_, g)| !**g).map(|(t, _)| *t).collect();
    let fused_v: Vec<f64> = s.nis.iter().zip(&s.gated).filter(|(_, g)| !**g).map(|(v, _)| *v).collect();
    let pts = envelope(&fused_t, &fused_v, t0, t1, cols);
    chart.draw_series(pts.iter().map(|(t, v)| Circle::new((*t, floor(*v)), 1, C_COR.filled()))).map_err(err)?;
    if let Some(g) = gate.threshold {
        chart.draw_series(LineSeries::new([(t0, g), (t1, g)], C_GATE.stroke_width(2))).map_err(err)?;
    }
    chart.draw_series(DashedLineSeries::new([(t0, dim), (t1, dim)], 6, 4, C_EXPECT.stroke_width(2))).map_err(err)?;
    // the mean per bin of 1 % of the span: where the NIS sits against its expected value
    let means = bin_mean(&fused_t, &fused_v, t0, t1, NIS_BINS);
    for run in runs(&means, gap_s(t0, t1, NIS_BINS, &fused_t)) {
        chart.draw_series(LineSeries::new(run.iter().map(|(t, v)| (*t, floor(*v))), BLACK.stroke_width(2))).map_err(err)?;
    }
    let gated = s.t_s.iter().zip(&s.nis).zip(&s.gated).filter(|(_, g)| **g).map(|((t, v), _)| (*t, *v));
    chart.draw_series(gated.map(|(t, v)| Cross::new((t, floor(v)), 4, C_GATE.stroke_width(1)))).map_err(err)?;
    Ok(())
}

/// Known modes, lowest first on the timeline's axis; others follow in order of appearance.
const MODE_ORDER: [&str; 5] = ["ins_only", "diss", "gnss", "gnss_diss", "autonomous"];

fn mode_figure(f: &Flight, span: (f64, f64)) -> Result<String, ReportError> {
    let (switches, _) = f.mode_timeline();
    let mut names: Vec<String> = MODE_ORDER.iter().map(|s| s.to_string()).collect();
    let first = f.corrected.first().map(|c| f.mode_names[c.mode as usize].clone());
    for m in switches.iter().map(|s| &s.mode).chain(first.as_ref()) {
        if !names.contains(m) {
            names.push(m.clone());
        }
    }
    let level = |m: &str| names.iter().position(|n| n == m).unwrap_or(0) as f64;
    let (t0, t1) = span;
    let mut step: Vec<(f64, f64)> = Vec::new();
    let mut cur = first.as_deref().or(switches.first().map(|s| s.mode.as_str())).map(level);
    if let Some(c) = cur {
        step.push((t0, c));
    }
    for s in &switches {
        let l = level(&s.mode);
        if let Some(c) = cur {
            step.push((s.t_s.clamp(t0, t1), c));
        }
        step.push((s.t_s.clamp(t0, t1), l));
        cur = Some(l);
    }
    if let Some(c) = cur {
        step.push((t1, c));
    }
    let entries = vec![(Swatch::Line(C_COR), "mode".to_string()), (Swatch::Dot(C_GATE), "switch (reasons in the table below)".into())];
    figure(WIDTH_PX, height(1, PANEL_PX + 20, 1), |root| {
        let area = legend(root, &entries)?;
        let names2 = names.clone();
        let mut chart = frame(&area, "mode", 90).build_cartesian_2d(t0..t1, -0.5..(names.len() as f64 - 0.5)).map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time, s")
            .x_label_formatter(&tick)
            .y_labels(names.len() * 2 + 1)
            .y_label_formatter(&move |v: &f64| {
                let r = v.round();
                if (v - r).abs() < 1e-6 && r >= 0.0 {
                    names2.get(r as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .light_line_style(LIGHT)
            .draw()
            .map_err(err)?;
        chart.draw_series(LineSeries::new(step.iter().copied(), C_COR.stroke_width(2))).map_err(err)?;
        chart.draw_series(switches.iter().map(|s| Circle::new((s.t_s.clamp(t0, t1), level(&s.mode)), 3, C_GATE.filled()))).map_err(err)?;
        Ok(())
    })
}

/// Rejections over time: gated updates per source from the estimates, and (with /diagnostics)
/// the node's counters by cause.
fn rejection_figure(f: &Flight, span: (f64, f64)) -> Result<String, ReportError> {
    /// One cumulative count: its legend, its points, and whether it is the node's (/diagnostics).
    struct Count {
        label: String,
        points: series::Cumulative,
        node: bool,
    }
    let mut lines: Vec<Count> = Vec::new();
    for (name, c) in series::gated_cumulative(f) {
        // a step per gated update, from 0 at the start to the total at the end
        let mut v = vec![(span.0, 0.0)];
        let mut last = 0.0;
        for (t, n) in c {
            v.push((t, last));
            v.push((t, n));
            last = n;
        }
        v.push((span.1, last));
        lines.push(Count { label: format!("{name}: gated, {last:.0}"), points: v, node: false });
    }
    for (s, cause, v) in series::diagnostic_counters(f) {
        // each report's count, held until the next report (a step, not a ramp between reports)
        let mut points = Vec::with_capacity(2 * v.len());
        for (k, p) in v.iter().enumerate() {
            if k > 0 {
                points.push((p.0, v[k - 1].1));
            }
            points.push(*p);
        }
        let total = v.last().map_or(0.0, |p| p.1);
        lines.push(Count { label: format!("{s}: {cause} (/diagnostics), {total:.0}"), points, node: true });
    }
    let entries: Vec<(Swatch, String)> =
        lines.iter().enumerate().map(|(k, l)| (Swatch::Line(PALETTE[k % PALETTE.len()]), l.label.clone())).collect();
    let rows = if f.diagnostics.is_empty() { 1 } else { 2 };
    figure(WIDTH_PX, height(rows, PANEL_PX, 2), |root| {
        let area = legend(root, &entries)?;
        let panels = area.split_evenly((rows as usize, 1));
        let pick = |node: bool| lines.iter().enumerate().filter(|(_, l)| l.node == node).map(|(k, l)| (k, &l.points)).collect::<Vec<_>>();
        cumulative_panel(&panels[0], "gated updates per source (ErrorEstimate.gated), cumulative", span, &pick(false))?;
        if rows == 2 {
            let node = pick(true);
            let caption = if node.is_empty() {
                "counters by cause (/diagnostics): no rejection counted"
            } else {
                "counters by cause (/diagnostics), cumulative, as of each report"
            };
            cumulative_panel(&panels[1], caption, span, &node)?;
        }
        Ok(())
    })
}

fn cumulative_panel(area: &Area, caption: &str, span: (f64, f64), lines: &[(usize, &Vec<(f64, f64)>)]) -> Result<(), ReportError> {
    let hi = lines.iter().flat_map(|(_, v)| v.iter().map(|p| p.1)).fold(0.0f64, f64::max).max(1.0) * 1.15;
    let mut chart = frame(area, caption, 70).build_cartesian_2d(span.0..span.1, 0.0..hi).map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("count")
        .x_label_formatter(&tick)
        .y_label_formatter(&|v: &f64| if (v - v.round()).abs() < 1e-9 { format!("{v:.0}") } else { String::new() })
        .light_line_style(LIGHT)
        .draw()
        .map_err(err)?;
    for (k, v) in lines {
        let c = PALETTE[k % PALETTE.len()];
        chart.draw_series(LineSeries::new(v.iter().copied(), c.stroke_width(2))).map_err(err)?;
    }
    Ok(())
}

fn summary_html(s: &Summary, f: &Flight) -> String {
    let mut h = String::new();
    let v = &s.velocity_rms_mps;
    let p = &s.position_rms_m;
    let ratio = |r: f64, c: f64| if r > 0.0 && c.is_finite() { fmt(c / r, 4) } else { "—".into() };
    h.push_str(&format!(
        "<h2>Summary</h2>\n<table>\n<caption>Error RMS per horizontal axis, √(mean(δE² + δN²)/2), after the first {:.0} s, at the stamps where corrected, truth (and INS) agree within 1 µs</caption>\n\
         <tr><th>quantity</th><th>raw INS</th><th>corrected</th><th>corrected / raw</th><th>samples</th></tr>\n\
         <tr><td>velocity, m/s</td><td id=\"vel-rms-raw\">{}</td><td id=\"vel-rms-corrected\">{}</td><td>{}</td><td>{}</td></tr>\n\
         <tr><td>position, m</td><td id=\"pos-rms-raw\">{}</td><td id=\"pos-rms-corrected\">{}</td><td>{}</td><td>{}</td></tr>\n</table>\n",
        s.settle_s,
        fmt(v.raw, 4),
        fmt(v.corrected, 4),
        ratio(v.raw, v.corrected),
        v.samples,
        fmt(p.raw, 3),
        fmt(p.corrected, 3),
        ratio(p.raw, p.corrected),
        p.samples
    ));
    h.push_str(&format!(
        "<table>\n<caption>Aid sources: one error estimate per update (fused or gated); NIS mean over the fused updates after {:.0} s against its expected value, the dimension</caption>\n\
         <tr><th>source</th><th>dimension</th><th>updates</th><th>fused</th><th>gated</th><th>NIS mean</th><th>expected</th><th>gate probability</th><th>gate threshold</th><th>gate from</th></tr>\n",
        s.settle_s
    ));
    for src in &s.sources {
        let pct = |n: usize| if src.updates > 0 { format!("{:.2} %", 100.0 * n as f64 / src.updates as f64) } else { "—".into() };
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} (n = {})</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&src.name),
            src.dim,
            src.updates,
            pct(src.fused),
            pct(src.gated),
            fmt(src.nis_mean, 3),
            src.nis_count,
            src.dim,
            src.gate.probability.map_or("none".into(), |p| p.to_string()),
            src.gate.threshold.map_or("none".into(), |t| fmt(t, 3)),
            esc(&src.gate.origin)
        ));
    }
    h.push_str("</table>\n");
    let total: f64 = s.mode_time_s.iter().map(|(_, d)| d).sum();
    h.push_str(&format!(
        "<table>\n<caption>Time in each mode (from {})</caption>\n<tr><th>mode</th><th>time, s</th><th>share</th></tr>\n",
        s.mode_origin.map_or("no mode information", ModeOrigin::describe)
    ));
    for (m, d) in &s.mode_time_s {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{:.2}</td><td>{:.1} %</td></tr>\n",
            esc(m),
            d,
            if total > 0.0 { 100.0 * d / total } else { 0.0 }
        ));
    }
    h.push_str("</table>\n");
    let [nc, ne, nt, ni, nd] = s.counts;
    h.push_str(&format!(
        "<p class=\"counts\">Read: {nc} corrected samples, {ne} error estimates, {nt} truth samples, {ni} INS samples, {nd} aid statuses of /diagnostics; {} mode events; span {}.</p>\n",
        f.mode_events.len(),
        s.span_s.map_or("—".into(), |(a, b)| format!("{a:.2}–{b:.2} s"))
    ));
    h
}

const STYLE: &str = "body{font-family:DejaVu Sans,Arial,sans-serif;max-width:1040px;margin:1em auto;color:#222}\
table{border-collapse:collapse;margin:0.8em 0;font-size:13px}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}\
th{background:#eee}td:first-child{text-align:left}caption{text-align:left;font-size:13px;color:#444;padding:2px 0}\
figure{margin:1.5em 0}figcaption{font-size:13px;color:#333;max-width:1000px}p.counts{font-size:12px;color:#555}";

/// The whole page.
pub fn html(f: &Flight, meta: &Meta) -> Result<Report, ReportError> {
    let summary = f.summary();
    let span = summary.span_s.ok_or_else(|| ReportError::Render("the flight has no stamped message".into()))?;
    let span = if span.1 > span.0 { span } else { (span.0, span.0 + 1.0) };
    let mut figs: Vec<(String, String)> = Vec::new();
    let matching = "Errors at the stamps where a truth sample and the corrected sample agree within 1 µs (STAMP_TOL_S): exact stamps, no interpolation \
                    (a decimated truth gives fewer points, not interpolated ones).";
    let decim = "Drawn decimated: per pixel column the minimum and maximum sample (bands: the maximum σ), so every extreme is drawn; \
                 all statistics use every sample.";
    let clip = format!(
        "The y range is fitted to the data after the first {SETTLE_S:.0} s; earlier (larger) values are drawn at the frame's edge."
    );
    for (s, what, unit) in [(series::velocity_errors(f), "velocity", "m/s"), (series::position_errors(f), "position", "m")] {
        let svg = error_figure(&s, span, what, unit)?;
        let raw =
            if s.raw.is_some() { "Right: the raw INS error at the same stamps (own scale)." } else { "No INS in the input: no raw error." };
        let truth =
            if s.t_s.is_empty() { "<b>No truth in the input (or no stamp shared with it): nothing to compare against.</b> " } else { "" };
        figs.push((
            svg,
            format!(
                "{truth}{} error, corrected navigation − truth, east and north, {unit}. {}. {raw} {matching} {decim} {clip}",
                cap(what),
                esc(&s.sigma_note)
            ),
        ));
    }
    for src in series::sources(f) {
        let gate = f.gates.gate(&src.name, src.dim);
        let svg = source_figure(&src, &gate, span)?;
        let g = match (gate.threshold, gate.probability) {
            (Some(t), Some(p)) => format!(
                "Gate line: the χ² quantile for {} degrees of freedom at probability {p} = {t:.3} (aid::gate), the probability from {}.",
                src.dim,
                esc(&gate.origin)
            ),
            _ => format!("No gate line: {} gives no gate for this source.", esc(&gate.origin)),
        };
        figs.push((
            svg,
            format!(
                "{}: innovations (ErrorEstimate.innovations) in ±3 × innovation σ (innovation_std_devs), and the NIS with its gate and its expected mean (the dimension, {}). {g} {decim}",
                esc(&src.name),
                src.dim
            ),
        ));
    }
    let (switches, origin) = f.mode_timeline();
    let mut table = String::from("<table>\n<tr><th>time, s</th><th>mode</th><th>reason</th></tr>\n");
    const MAX_ROWS: usize = 200;
    for s in switches.iter().take(MAX_ROWS) {
        table.push_str(&format!("<tr><td>{:.3}</td><td>{}</td><td>{}</td></tr>\n", s.t_s, esc(&s.mode), esc(&s.reason)));
    }
    if switches.len() > MAX_ROWS {
        table.push_str(&format!("<tr><td colspan=\"3\">… and {} more switches</td></tr>\n", switches.len() - MAX_ROWS));
    }
    table.push_str("</table>\n");
    figs.push((
        mode_figure(f, span)? + &table,
        format!(
            "Mode timeline from {}: {} switches; before the first, the first corrected sample's mode.",
            origin.map_or("no mode information", ModeOrigin::describe),
            switches.len()
        ),
    ));
    let diag_note = if f.diagnostics.is_empty() {
        "No /diagnostics in the input: the node's counters by cause are not shown."
    } else {
        "Below: the node's per-source counters by cause from /diagnostics (rejected_gate, rejected_invalid, refused, late, duplicate; causes that stay 0 are left out)."
    };
    figs.push((
        rejection_figure(f, span)?,
        format!("Rejections over time. Above: gated updates per source from the error estimates' gated flags. {diag_note}"),
    ));
    let mut h = String::with_capacity(1 << 20);
    h.push_str(&format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(&meta.title),
        esc(&meta.title)
    ));
    h.push_str("<ul>\n");
    for i in &meta.inputs {
        h.push_str(&format!("<li>{}</li>\n", esc(i)));
    }
    h.push_str("</ul>\n");
    h.push_str(&summary_html(&summary, f));
    h.push_str("<h2>Figures</h2>\n");
    let figures = figs.len();
    for (k, (svg, caption)) in figs.into_iter().enumerate() {
        h.push_str(&format!("<figure id=\"fig{}\">\n{svg}\n<figcaption>Figure {}. {caption}</figcaption>\n</figure>\n", k + 1, k + 1));
    }
    h.push_str("</body>\n</html>\n");
    Ok(Report { html: h, figures })
}

fn cap(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_uppercase().collect::<String>() + c.as_str()).unwrap_or_default()
}
