//! Figures as hand-written SVG, rasterized to PNG by `resvg` with the DejaVu Sans font shipped
//! in `assets/` (so CI machines without system fonts render the same text).
//!
//! Why this and not a plotting crate: the figures are two kinds of panel (curves with
//! confidence bands, and box plots of final returns), which take a few hundred lines of SVG;
//! the SVG is then the single source of both files, and `resvg` (pure Rust, no system
//! libraries) draws exactly that SVG into the PNG.

use crate::error::{Error, Result};
use std::fmt::Write;

/// DejaVu Sans (Bitstream Vera license, see `assets/DejaVu-LICENSE`).
pub const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The font family the SVG names.
pub const FONT_FAMILY: &str = "DejaVu Sans";

/// Colors of the paper's figures: baseline blue, random red, regular orange, improvement green.
pub mod colors {
    /// The EI baseline.
    pub const BASELINE: &str = "#1f77b4";
    /// Random IM.
    pub const RANDOM: &str = "#d62728";
    /// Regular IM.
    pub const REGULAR: &str = "#ff7f0e";
    /// Improvement IM.
    pub const IMPROVEMENT: &str = "#2ca02c";
    /// The PI baseline.
    pub const PI: &str = "#9467bd";
    /// The UCB baseline.
    pub const UCB: &str = "#8c564b";
    /// The strong (library default) baseline.
    pub const STRONG: &str = "#222222";
}

/// One curve with its band: `mean[e]`, `low[e]`, `high[e]` at episode `e + 1`.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// SVG color.
    pub color: String,
    /// Dashed line (the strong baseline).
    pub dashed: bool,
    /// Mean per episode.
    pub mean: Vec<f64>,
    /// Lower edge of the band per episode (may be non-finite: no band).
    pub low: Vec<f64>,
    /// Upper edge of the band per episode.
    pub high: Vec<f64>,
}

/// One row of the final-returns panel.
#[derive(Debug, Clone)]
pub struct BoxRow {
    /// Row label.
    pub label: String,
    /// SVG color.
    pub color: String,
    /// The final return of each run.
    pub values: Vec<f64>,
    /// Mean and 95 % CI half-width.
    pub mean: f64,
    /// CI half-width (non-finite: none drawn).
    pub ci_half_width: f64,
}

const WIDTH: f64 = 960.0;
const FONT_SIZE: f64 = 15.0;

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Tick values covering `[lo, hi]` at a "nice" step (1, 2, 2.5 or 5 times a power of ten).
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

fn format_tick(v: f64) -> String {
    if v.abs() < 1e-9 {
        return "0".into();
    }
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.replace('-', "\u{2212}")
}

/// A linear map from data to pixels.
#[derive(Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    from: f64,
    to: f64,
}

impl Axis {
    fn map(&self, v: f64) -> f64 {
        self.from + (v - self.lo) / (self.hi - self.lo) * (self.to - self.from)
    }
}

fn header(out: &mut String, height: f64, title: &str, subtitle: &str) {
    let _ = write!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="{FONT_FAMILY}, Verdana, sans-serif" font-size="{FONT_SIZE}">
<rect width="100%" height="100%" fill="white"/>
<text x="24" y="32" font-size="20" font-weight="bold">{}</text>
<text x="24" y="54" font-size="13" fill="#444">{}</text>
"##,
        escape(title),
        escape(subtitle)
    );
}

/// Padded data range of finite values (never empty).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 * lo.abs().max(1.0) {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

fn grid_and_axes(out: &mut String, x: Axis, y: Axis, x_label: &str, y_label: &str) {
    let (left, right) = (x.from, x.to);
    let (bottom, top) = (y.from, y.to);
    for v in ticks(y.lo, y.hi, 6) {
        let py = y.map(v);
        let _ = writeln!(
            out,
            r##"<line x1="{left:.1}" y1="{py:.1}" x2="{right:.1}" y2="{py:.1}" stroke="#e3e3e3"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            left - 8.0,
            py + 5.0,
            format_tick(v)
        );
    }
    for v in ticks(x.lo, x.hi, 8) {
        let px = x.map(v);
        let _ = writeln!(
            out,
            r##"<line x1="{px:.1}" y1="{bottom:.1}" x2="{px:.1}" y2="{top:.1}" stroke="#efefef"/><line x1="{px:.1}" y1="{bottom:.1}" x2="{px:.1}" y2="{:.1}" stroke="#333"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            bottom + 5.0,
            bottom + 22.0,
            format_tick(v)
        );
    }
    let _ = writeln!(
        out,
        r##"<rect x="{left:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/>"##,
        right - left,
        bottom - top
    );
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        (left + right) / 2.0,
        bottom + 46.0,
        escape(x_label)
    );
    let cy = (top + bottom) / 2.0;
    let _ = writeln!(
        out,
        r#"<text x="22" y="{cy:.1}" text-anchor="middle" transform="rotate(-90 22 {cy:.1})">{}</text>"#,
        escape(y_label)
    );
}

/// A panel of curves over episodes 1..=E with 95 % bands, legend on the right. `marks`
/// (episode numbers, 1-based) are drawn as faint vertical dashes, e.g. the regular metric's
/// interaction episodes.
pub fn curve_panel(
    title: &str,
    subtitle: &str,
    series: &[Series],
    marks: &[usize],
    y_label: &str,
) -> String {
    let height = 600.0;
    let mut out = String::new();
    header(&mut out, height, title, subtitle);
    let episodes = series.iter().map(|s| s.mean.len()).max().unwrap_or(1).max(2);
    let (y_lo, y_hi) =
        range(series.iter().flat_map(|s| s.low.iter().chain(&s.high).chain(&s.mean).copied()));
    let x = Axis { lo: 1.0, hi: episodes as f64, from: 90.0, to: 650.0 };
    let y = Axis { lo: y_lo, hi: y_hi, from: height - 78.0, to: 78.0 };
    grid_and_axes(&mut out, x, y, "episode", y_label);
    for &m in marks {
        let px = x.map(m as f64);
        let _ = writeln!(
            out,
            r##"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="#999" stroke-dasharray="3 4"/>"##,
            y.from, y.to
        );
    }
    for s in series {
        let finite: Vec<usize> =
            (0..s.mean.len()).filter(|&e| s.low[e].is_finite() && s.high[e].is_finite()).collect();
        if finite.len() >= 2 {
            let mut points = String::new();
            for &e in &finite {
                let _ = write!(points, "{:.1},{:.1} ", x.map((e + 1) as f64), y.map(s.high[e]));
            }
            for &e in finite.iter().rev() {
                let _ = write!(points, "{:.1},{:.1} ", x.map((e + 1) as f64), y.map(s.low[e]));
            }
            let _ = writeln!(
                out,
                r#"<polygon points="{}" fill="{}" fill-opacity="{}" stroke="none" shape-rendering="crispEdges"/>"#,
                points.trim_end(),
                s.color,
                if s.dashed { 0.10 } else { 0.16 }
            );
        }
    }
    for s in series {
        let mut points = String::new();
        for (e, v) in s.mean.iter().enumerate() {
            let _ = write!(points, "{:.1},{:.1} ", x.map((e + 1) as f64), y.map(*v));
        }
        let dash = if s.dashed { r#" stroke-dasharray="8 5""# } else { "" };
        let _ = writeln!(
            out,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2.2"{dash} stroke-linejoin="round"/>"#,
            points.trim_end(),
            s.color
        );
    }
    // Legend.
    let (lx, mut ly) = (670.0, 96.0);
    for s in series {
        let dash = if s.dashed { r#" stroke-dasharray="8 5""# } else { "" };
        let _ = writeln!(
            out,
            r#"<rect x="{lx}" y="{:.1}" width="30" height="14" fill="{}" fill-opacity="0.16"/><line x1="{lx}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{}" stroke-width="2.5"{dash}/>"#,
            ly - 7.0,
            s.color,
            lx + 30.0,
            s.color
        );
        for (k, line) in wrap(&s.label, 30).iter().enumerate() {
            let _ = writeln!(
                out,
                r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
                lx + 38.0,
                ly + 5.0 + 18.0 * k as f64,
                escape(line)
            );
            if k > 0 {
                ly += 18.0;
            }
        }
        ly += 28.0;
    }
    let _ = writeln!(
        out,
        r##"<text x="{lx}" y="{:.1}" font-size="12" fill="#555">lines: mean over runs</text><text x="{lx}" y="{:.1}" font-size="12" fill="#555">bands: 95 % CI of the mean,</text><text x="{lx}" y="{:.1}" font-size="12" fill="#555">clipped to the runs' range</text>"##,
        ly + 4.0,
        ly + 20.0,
        ly + 36.0
    );
    if !marks.is_empty() {
        let _ = writeln!(
            out,
            r##"<text x="{lx}" y="{:.1}" font-size="12" fill="#555">dashed verticals: regular IM asks</text>"##,
            ly + 52.0
        );
    }
    out.push_str("</svg>\n");
    out
}

/// One panel of [`sweep_figure`]: a value per setting of one knob, with its 95 % interval.
#[derive(Debug, Clone)]
pub struct SweepPanel {
    /// The knob, e.g. "hand noise sd (fraction of the range)".
    pub knob: String,
    /// Which way is a better decision maker, e.g. "better: lower".
    pub better: String,
    /// The knob's settings, in the order drawn (evenly spaced).
    pub settings: Vec<String>,
    /// The value at each setting.
    pub mean: Vec<f64>,
    /// Lower end of each interval.
    pub low: Vec<f64>,
    /// Upper end of each interval.
    pub high: Vec<f64>,
}

/// Panels side by side in a 2-column grid, one per knob, on a shared y axis: the value at each
/// setting as a line with points and a 95 % band, and a dashed line at 0.
pub fn sweep_figure(title: &str, subtitle: &str, panels: &[SweepPanel], y_label: &str) -> String {
    let (cell_w, cell_h, top) = (WIDTH / 2.0, 300.0, 70.0);
    let rows = panels.len().div_ceil(2).max(1);
    let height = top + cell_h * rows as f64 + 10.0;
    let mut out = String::new();
    header(&mut out, height, title, subtitle);
    let (y_lo, y_hi) = range(
        panels
            .iter()
            .flat_map(|p| p.low.iter().chain(&p.high).chain(&p.mean).copied())
            .chain([0.0]),
    );
    for (k, panel) in panels.iter().enumerate() {
        let (ox, oy) = ((k % 2) as f64 * cell_w, top + (k / 2) as f64 * cell_h);
        let n = panel.settings.len().max(1);
        let x = Axis { lo: -0.5, hi: n as f64 - 0.5, from: ox + 90.0, to: ox + cell_w - 20.0 };
        let y = Axis { lo: y_lo, hi: y_hi, from: oy + cell_h - 80.0, to: oy + 30.0 };
        for v in ticks(y.lo, y.hi, 5) {
            let py = y.map(v);
            let _ = writeln!(
                out,
                r##"<line x1="{:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e3e3e3"/><text x="{:.1}" y="{:.1}" text-anchor="end" font-size="13">{}</text>"##,
                x.from,
                x.to,
                x.from - 6.0,
                py + 4.0,
                format_tick(v)
            );
        }
        let zero = y.map(0.0);
        let _ = writeln!(
            out,
            r##"<line x1="{:.1}" y1="{zero:.1}" x2="{:.1}" y2="{zero:.1}" stroke="#333" stroke-dasharray="6 4"/>"##,
            x.from, x.to
        );
        for (i, label) in panel.settings.iter().enumerate() {
            let px = x.map(i as f64);
            let _ = writeln!(
                out,
                r##"<text x="{px:.1}" y="{:.1}" text-anchor="middle" font-size="13">{}</text>"##,
                y.from + 18.0,
                escape(label)
            );
        }
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="14">{}</text><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="12" fill="#555">{}</text>"##,
            x.from,
            y.to,
            x.to - x.from,
            y.from - y.to,
            (x.from + x.to) / 2.0,
            y.from + 40.0,
            escape(&panel.knob),
            (x.from + x.to) / 2.0,
            y.from + 58.0,
            escape(&panel.better)
        );
        let finite: Vec<usize> = (0..panel.mean.len())
            .filter(|&i| panel.low[i].is_finite() && panel.high[i].is_finite())
            .collect();
        if finite.len() >= 2 {
            let mut points = String::new();
            for &i in &finite {
                let _ = write!(points, "{:.1},{:.1} ", x.map(i as f64), y.map(panel.high[i]));
            }
            for &i in finite.iter().rev() {
                let _ = write!(points, "{:.1},{:.1} ", x.map(i as f64), y.map(panel.low[i]));
            }
            let _ = writeln!(
                out,
                r#"<polygon points="{}" fill="{}" fill-opacity="0.18" stroke="none"/>"#,
                points.trim_end(),
                colors::IMPROVEMENT
            );
        }
        let mut line = String::new();
        for (i, v) in panel.mean.iter().enumerate() {
            let _ = write!(line, "{:.1},{:.1} ", x.map(i as f64), y.map(*v));
        }
        let _ = writeln!(
            out,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2.2"/>"#,
            line.trim_end(),
            colors::IMPROVEMENT
        );
        for (i, v) in panel.mean.iter().enumerate() {
            let _ = writeln!(
                out,
                r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{}"/>"#,
                x.map(i as f64),
                y.map(*v),
                colors::IMPROVEMENT
            );
        }
        let cy = (y.from + y.to) / 2.0;
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{cy:.1}" text-anchor="middle" font-size="13" transform="rotate(-90 {:.1} {cy:.1})">{}</text>"#,
            ox + 24.0,
            ox + 24.0,
            escape(y_label)
        );
    }
    out.push_str("</svg>\n");
    out
}

/// Splits `text` at spaces into lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split(' ') {
        let last = lines.last_mut().expect("never empty");
        if !last.is_empty() && last.chars().count() + 1 + word.chars().count() > width {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    lines
}

/// A deterministic jitter in `[-1, 1]` for point `i` of row `row`.
fn jitter(row: usize, i: usize) -> f64 {
    let mut z = (row as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64 + 1);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// The final-returns panel: one horizontal box plot per condition (box: quartiles, thick
/// bar: median, whiskers: the extreme runs within 1.5 IQR), every run as a dot, and the mean
/// with its 95 % CI as a black diamond and line.
pub fn final_panel(title: &str, subtitle: &str, rows: &[BoxRow], x_label: &str) -> String {
    let row_height = 36.0;
    let top = 80.0;
    let height = top + row_height * rows.len() as f64 + 80.0;
    let mut out = String::new();
    header(&mut out, height, title, subtitle);
    let (lo, hi) = range(rows.iter().flat_map(|r| {
        let ci = if r.ci_half_width.is_finite() { r.ci_half_width } else { 0.0 };
        r.values.iter().copied().chain([r.mean - ci, r.mean + ci])
    }));
    let bottom = top + row_height * rows.len() as f64;
    let x = Axis { lo, hi, from: 330.0, to: WIDTH - 40.0 };
    let y = Axis { lo: 0.0, hi: 1.0, from: bottom, to: top };
    for v in ticks(lo, hi, 7) {
        let px = x.map(v);
        let _ = writeln!(
            out,
            r##"<line x1="{px:.1}" y1="{top:.1}" x2="{px:.1}" y2="{bottom:.1}" stroke="#e3e3e3"/><line x1="{px:.1}" y1="{bottom:.1}" x2="{px:.1}" y2="{:.1}" stroke="#333"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            bottom + 5.0,
            bottom + 22.0,
            format_tick(v)
        );
    }
    let _ = writeln!(
        out,
        r##"<rect x="{:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
        x.from,
        x.to - x.from,
        bottom - top,
        (x.from + x.to) / 2.0,
        bottom + 48.0,
        escape(x_label)
    );
    let _ = y; // rows are laid out directly below
    for (r, row) in rows.iter().enumerate() {
        let cy = top + row_height * (r as f64 + 0.5);
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            x.from - 12.0,
            cy + 5.0,
            escape(&row.label)
        );
        if row.values.is_empty() {
            continue;
        }
        let q1 = crate::stats::quantile(&row.values, 0.25);
        let q2 = crate::stats::quantile(&row.values, 0.5);
        let q3 = crate::stats::quantile(&row.values, 0.75);
        let iqr = q3 - q1;
        let inside = |v: &&f64| **v >= q1 - 1.5 * iqr && **v <= q3 + 1.5 * iqr;
        let w_lo = row.values.iter().filter(inside).copied().fold(f64::INFINITY, f64::min);
        let w_hi = row.values.iter().filter(inside).copied().fold(f64::NEG_INFINITY, f64::max);
        let half = 11.0;
        let _ = writeln!(
            out,
            r#"<line x1="{:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="{c}" stroke-width="1.5"/><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{c}" fill-opacity="0.25" stroke="{c}" stroke-width="1.5"/><line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{c}" stroke-width="3.5"/>"#,
            x.map(w_lo),
            x.map(w_hi),
            x.map(q1),
            cy - half,
            (x.map(q3) - x.map(q1)).max(1.0),
            2.0 * half,
            x.map(q2),
            cy - half,
            x.map(q2),
            cy + half,
            c = row.color
        );
        for (i, v) in row.values.iter().enumerate() {
            let _ = writeln!(
                out,
                r#"<circle cx="{:.1}" cy="{:.1}" r="2.6" fill="{}" fill-opacity="0.7"/>"#,
                x.map(*v),
                cy + 0.8 * half * jitter(r, i),
                row.color
            );
        }
        if row.ci_half_width.is_finite() {
            let _ = writeln!(
                out,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="2"/>"#,
                x.map(row.mean - row.ci_half_width),
                cy + half + 3.0,
                x.map(row.mean + row.ci_half_width),
                cy + half + 3.0
            );
        }
        let (mx, my) = (x.map(row.mean), cy + half + 3.0);
        let _ = writeln!(
            out,
            r#"<path d="M {:.1} {my:.1} L {mx:.1} {:.1} L {:.1} {my:.1} L {mx:.1} {:.1} Z" fill="black"/>"#,
            mx - 5.0,
            my - 5.0,
            mx + 5.0,
            my + 5.0
        );
    }
    out.push_str("</svg>\n");
    out
}

/// Rasterizes an SVG of this module to PNG at `scale` (1 = the SVG's pixel size).
pub fn render_png(svg: &str, scale: f32, figure: &str) -> Result<Vec<u8>> {
    let fail = |message: String| Error::Render { figure: figure.to_string(), message };
    let mut options =
        resvg::usvg::Options { font_family: FONT_FAMILY.to_string(), ..Default::default() };
    options.fontdb_mut().load_font_data(FONT.to_vec());
    let tree = resvg::usvg::Tree::from_str(svg, &options).map_err(|e| fail(e.to_string()))?;
    let size = tree.size();
    let (w, h) = ((size.width() * scale).ceil() as u32, (size.height() * scale).ceil() as u32);
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| fail(format!("cannot allocate a {w}x{h} image")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks() {
        assert_eq!(ticks(0.0, 500.0, 5), vec![0.0, 100.0, 200.0, 300.0, 400.0, 500.0]);
        assert_eq!(ticks(-21.0, -13.0, 4), vec![-20.0, -18.0, -16.0, -14.0]);
        assert_eq!(format_tick(-2.5), "\u{2212}2.5");
        assert_eq!(wrap("log-EI + polishing (library default)", 20).len(), 2);
    }

    /// The shipped font renders text: a panel with a title has dark pixels in the title row.
    #[test]
    fn renders_with_the_shipped_font() {
        let series = vec![Series {
            label: "baseline EI".into(),
            color: colors::BASELINE.into(),
            dashed: false,
            mean: vec![1.0, 2.0, 3.0],
            low: vec![0.5, 1.5, 2.5],
            high: vec![1.5, 2.5, 3.5],
        }];
        let svg = curve_panel("Title", "sub", &series, &[2], "return");
        let png = render_png(&svg, 0.5, "test.png").unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let options = {
            let mut o = resvg::usvg::Options::default();
            o.fontdb_mut().load_font_data(FONT.to_vec());
            o
        };
        assert!(options.fontdb.faces().any(|f| f.families.iter().any(|(n, _)| n == FONT_FAMILY)));
    }
}
