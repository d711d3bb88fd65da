//! Figures as PNG and SVG with an embedded font (DejaVu Sans), so no system fonts are needed.
//! One generic chart (lines, points, error bars, reference lines) drawn on either backend.
//! Log axes are drawn as log10 of the data, labelled at the decades (10⁻³) with minor ticks at
//! 2…9 times each decade; every series has its own colour and marker shape, and the legend
//! goes into the corner with the fewest points.

mod bitmap;
pub mod notation;

use crate::error::Error;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

pub const WIDTH: u32 = 800;
pub const HEIGHT: u32 = 560;
const FONT: &str = "sans-serif";

static FONTS: Once = Once::new();

fn register_fonts() {
    FONTS.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    /// (x, y) in data units.
    pub points: Vec<(f64, f64)>,
    /// Vertical error bars (y_lo, y_hi) per point, in data units.
    pub bars: Option<Vec<(f64, f64)>>,
    pub line: bool,
    pub markers: bool,
}

impl Series {
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, bars: None, line: true, markers: false }
    }
    pub fn markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, bars: None, line: true, markers: true }
    }
    pub fn with_bars(mut self, bars: Vec<(f64, f64)>) -> Self {
        self.bars = Some(bars);
        self
    }
}

#[derive(Clone, Debug, Default)]
pub struct Chart {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub xlog: bool,
    pub ylog: bool,
    pub series: Vec<Series>,
    /// Dotted vertical reference lines (x, label).
    pub vlines: Vec<(f64, String)>,
    /// Dotted horizontal reference lines (y, label).
    pub hlines: Vec<(f64, String)>,
}

impl Chart {
    /// A chart against φ on a linear axis, the form of every ensemble and susceptibility
    /// figure: `vlines` mark φ_J or the fitted peaks.
    pub fn against_phi(
        title: impl Into<String>,
        ylabel: &str,
        ylog: bool,
        series: Vec<Series>,
        vlines: Vec<(f64, String)>,
    ) -> Self {
        Chart {
            title: title.into(),
            xlabel: notation::PHI.into(),
            ylabel: ylabel.into(),
            ylog,
            series,
            vlines,
            ..Default::default()
        }
    }
}

fn tx(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

/// `10` with `k` in superscript digits: the label of a decade.
pub fn decade(k: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let digits: String =
        k.unsigned_abs().to_string().chars().map(|d| SUP[d as usize - '0' as usize]).collect();
    format!("10{}{digits}", if k < 0 { "⁻" } else { "" })
}

/// The tick label of `v` on a log axis (a decade, else nothing) or a linear one.
fn tick_label(v: f64, log: bool) -> String {
    if log {
        let k = v.round();
        if (v - k).abs() < 1e-9 {
            decade(k as i32)
        } else {
            String::new()
        }
    } else {
        format!("{:.4}", v).trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Minor tick positions (log10 of m 10^k, m = 2…9) inside [lo, hi].
fn minor_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut v = Vec::new();
    for k in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for m in 2..10 {
            let t = k as f64 + (m as f64).log10();
            if t > lo && t < hi {
                v.push(t);
            }
        }
    }
    v
}

/// The legend corner with the fewest data points near it.
fn legend_corner(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let near = |fx: f64, fy: f64| {
        pts.iter()
            .filter(|p| {
                let u = (p.0 - x.0) / (x.1 - x.0);
                let w = (p.1 - y.0) / (y.1 - y.0);
                (u - fx).abs() < 0.45 && (w - fy).abs() < 0.4
            })
            .count()
    };
    [
        (near(0.0, 1.0), SeriesLabelPosition::UpperLeft),
        (near(1.0, 1.0), SeriesLabelPosition::UpperRight),
        (near(0.0, 0.0), SeriesLabelPosition::LowerLeft),
        (near(1.0, 0.0), SeriesLabelPosition::LowerRight),
    ]
    .into_iter()
    .min_by_key(|c| c.0)
    .map(|c| c.1)
    .unwrap_or(SeriesLabelPosition::UpperLeft)
}

/// The outline of marker `k` (circle, triangle, square, cross) for the legend, in pixels
/// around the middle of its 18-pixel line.
fn legend_marker(k: usize) -> Vec<(i32, i32)> {
    let at = |v: &[(i32, i32)]| v.iter().map(|(x, y)| (x + 9, *y)).collect();
    match k % 4 {
        0 => at(&[(3, 0), (2, 2), (0, 3), (-2, 2), (-3, 0), (-2, -2), (0, -3), (2, -2)]),
        1 => at(&[(0, -4), (4, 3), (-4, 3)]),
        2 => at(&[(-3, -3), (3, -3), (3, 3), (-3, 3)]),
        _ => at(&[
            (-4, -3),
            (-3, -4),
            (0, -1),
            (3, -4),
            (4, -3),
            (1, 0),
            (4, 3),
            (3, 4),
            (0, 1),
            (-3, 4),
            (-4, 3),
            (-1, 0),
        ]),
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &Chart) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let xs = c.series.iter().flat_map(|s| s.points.iter().filter_map(|p| tx(p.0, c.xlog)));
    let xs: Vec<f64> = xs.chain(c.vlines.iter().filter_map(|v| tx(v.0, c.xlog))).collect();
    let mut ys: Vec<f64> =
        c.series.iter().flat_map(|s| s.points.iter().filter_map(|p| tx(p.1, c.ylog))).collect();
    for s in &c.series {
        if let Some(b) = &s.bars {
            ys.extend(b.iter().flat_map(|(lo, hi)| [tx(*lo, c.ylog), tx(*hi, c.ylog)]).flatten());
        }
    }
    ys.extend(c.hlines.iter().filter_map(|h| tx(h.0, c.ylog)));
    let (x0, x1) = range(xs.into_iter());
    let (y0, y1) = range(ys.into_iter());
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, (FONT, 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let (xlog, ylog) = (c.xlog, c.ylog);
    let fx = move |v: &f64| tick_label(*v, xlog);
    let fy = move |v: &f64| tick_label(*v, ylog);
    let mut mesh = chart.configure_mesh();
    // On a log axis ask for a label at least at every decade (the formatter blanks the rest).
    if c.xlog {
        mesh.x_labels((((x1 - x0) * 2.0).ceil() as usize).clamp(2, 40));
    }
    if c.ylog {
        mesh.y_labels((((y1 - y0) * 2.0).ceil() as usize).clamp(2, 40));
    }
    mesh.x_desc(&c.xlabel)
        .y_desc(&c.ylabel)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    let all_points = draw_data(&mut chart, c, (x0, x1, y0, y1))?;
    draw_references(&mut chart, c, (x0, x1, y0, y1))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 13))
        .position(legend_corner(&all_points, (x0, x1), (y0, y1)))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

type Plane<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The minor ticks of log axes, then every series (line, markers, error bars); returns the
/// plotted points, for the legend's placement.
fn draw_data<'a, DB: DrawingBackend + 'a>(
    chart: &mut Plane<'a, DB>,
    c: &Chart,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Result<Vec<(f64, f64)>, String> {
    // Minor ticks on log axes: short marks along the bottom and left edges.
    let tick = ShapeStyle::from(&BLACK.mix(0.7)).stroke_width(1);
    let (tx_len, ty_len) = (0.012 * (y1 - y0), 0.008 * (x1 - x0));
    if c.xlog {
        let marks = minor_ticks(x0, x1)
            .into_iter()
            .map(|t| PathElement::new(vec![(t, y0), (t, y0 + tx_len)], tick));
        chart.draw_series(marks).map_err(|e| e.to_string())?;
    }
    if c.ylog {
        let marks = minor_ticks(y0, y1)
            .into_iter()
            .map(|t| PathElement::new(vec![(x0, t), (x0 + ty_len, t)], tick));
        chart.draw_series(marks).map_err(|e| e.to_string())?;
    }
    let mut all_points = Vec::new();
    for (k, s) in c.series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64)> =
            s.points.iter().filter_map(|p| Some((tx(p.0, c.xlog)?, tx(p.1, c.ylog)?))).collect();
        all_points.extend(pts.iter().copied());
        let style = ShapeStyle::from(&color).stroke_width(if s.markers { 1 } else { 2 });
        if s.line {
            let a = chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(|e| e.to_string())?
                .label(s.label.clone());
            if s.markers {
                // The legend shows the series' own marker shape.
                a.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (18, 0)], style)
                        + Polygon::new(legend_marker(k), style.filled())
                });
            } else {
                a.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            }
        }
        if s.markers {
            // Circle, triangle, square, cross, in turn.
            let r = match k % 4 {
                0 => chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, style.filled()))),
                1 => chart
                    .draw_series(pts.iter().map(|p| TriangleMarker::new(*p, 5, style.filled()))),
                2 => chart.draw_series(pts.iter().map(|p| {
                    EmptyElement::at(*p) + Rectangle::new([(-4, -4), (4, 4)], style.filled())
                })),
                _ => chart.draw_series(pts.iter().map(|p| Cross::new(*p, 4, style))),
            };
            r.map_err(|e| e.to_string())?;
        }
        if let Some(b) = &s.bars {
            let cap = 0.006 * (x1 - x0);
            for (p, (lo, hi)) in s.points.iter().zip(b) {
                if let (Some(x), Some(l), Some(h)) =
                    (tx(p.0, c.xlog), tx(*lo, c.ylog), tx(*hi, c.ylog))
                {
                    let bar = [
                        PathElement::new(vec![(x, l), (x, h)], style),
                        PathElement::new(vec![(x - cap, l), (x + cap, l)], style),
                        PathElement::new(vec![(x - cap, h), (x + cap, h)], style),
                    ];
                    chart.draw_series(bar).map_err(|e| e.to_string())?;
                }
            }
        }
    }
    Ok(all_points)
}

/// The dotted reference lines, each with its legend entry.
fn draw_references<'a, DB: DrawingBackend + 'a>(
    chart: &mut Plane<'a, DB>,
    c: &Chart,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Result<(), String> {
    // Reference lines, dotted: every other of 40 pieces of the segment from a to b.
    // Black, then grey, then blue: two reference values of one quantity (ours, the paper's)
    // stay apart.
    let shades = [BLACK.mix(0.8), BLACK.mix(0.4), BLUE.mix(0.6)];
    let refs =
        c.vlines.iter().filter_map(|(v, l)| tx(*v, c.xlog).map(|x| ((x, y0), (x, y1), l))).chain(
            c.hlines.iter().filter_map(|(v, l)| tx(*v, c.ylog).map(|y| ((x0, y), (x1, y), l))),
        );
    for (k, (a, b, label)) in refs.enumerate() {
        let dotted =
            ShapeStyle::from(&shades[k % shades.len()]).stroke_width(if k == 0 { 2 } else { 1 });
        let at = |t: f64| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        let segs: Vec<_> = (0..40)
            .step_by(2)
            .map(|k| PathElement::new(vec![at(k as f64 / 40.0), at((k + 1) as f64 / 40.0)], dotted))
            .collect();
        chart.draw_series(segs).map_err(|e| e.to_string())?.label(label.clone()).legend(
            move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (5, 0)], dotted)
                    + PathElement::new(vec![(9, 0), (14, 0)], dotted)
            },
        );
    }
    Ok(())
}

/// Render `chart` to `stem.png` and `stem.svg`.
pub fn render(chart: &Chart, stem: &Path) -> Result<(), Error> {
    register_fonts();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let fail = |p: &Path, e: String| Error::Format {
        path: p.display().to_string(),
        what: format!("plotting failed: {e}"),
    };
    draw(bitmap::Bitmap(BitMapBackend::new(&png, (WIDTH, HEIGHT))).into_drawing_area(), chart)
        .map_err(|e| fail(&png, e))?;
    draw(SVGBackend::new(&svg, (WIDTH, HEIGHT)).into_drawing_area(), chart)
        .map_err(|e| fail(&svg, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_are_labelled_at_decades_only() {
        assert_eq!(decade(-3), "10⁻³");
        assert_eq!(decade(12), "10¹²");
        assert_eq!(tick_label(-6.0, true), "10⁻⁶");
        assert_eq!(tick_label(-5.5, true), "");
        assert_eq!(tick_label(0.635, false), "0.635");
        let m = minor_ticks(-2.0, 0.0);
        assert_eq!(m.len(), 16);
        assert!((m[0] - (-2.0 + 2f64.log10())).abs() < 1e-12);
    }

    #[test]
    fn legend_avoids_the_data() {
        // Points crowd the upper left: the legend goes elsewhere.
        let pts: Vec<(f64, f64)> =
            (0..20).map(|k| (0.01 * k as f64, 1.0 - 0.01 * k as f64)).collect();
        let pos = legend_corner(&pts, (0.0, 1.0), (0.0, 1.0));
        assert!(!matches!(pos, SeriesLabelPosition::UpperLeft));
    }

    #[test]
    fn renders_png_and_svg_of_the_expected_size() {
        let tmp = std::env::temp_dir().join(format!("softshear-plot-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).unwrap();
        let c = Chart {
            title: "test".into(),
            xlabel: "x".into(),
            ylabel: "y".into(),
            xlog: true,
            ylog: true,
            series: vec![
                Series::markers("a", vec![(1e-4, 1e-3), (1e-3, 2e-3), (1e-2, 5e-3)])
                    .with_bars(vec![(0.9e-3, 1.1e-3), (1.8e-3, 2.2e-3), (4e-3, 6e-3)]),
                Series::line("b", vec![(1e-4, 2e-3), (1e-2, 3e-3)]),
            ],
            vlines: vec![(1e-3, "ref".into())],
            hlines: vec![(1.5e-3, "h".into())],
        };
        let stem = tmp.join("t");
        render(&c, &stem).unwrap();
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        // PNG signature and IHDR width/height.
        assert_eq!(&png[1..4], b"PNG");
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert_eq!((w, h), (WIDTH, HEIGHT));
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("test"));
        std::fs::remove_dir_all(&tmp).unwrap();
    }
}
