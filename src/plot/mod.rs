//! Figures as PNG and SVG with an embedded font (DejaVu Sans), so no system fonts are needed.
//! One generic chart (lines, points, error bars, reference lines) drawn on either backend;
//! log axes are drawn as log10 of the data with ticks labelled 1eK.

use crate::error::Error;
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
    let fmt = |log: bool| {
        move |v: &f64| {
            if log {
                format!("1e{:.1}", v).replace(".0", "")
            } else {
                format!("{:.4}", v).trim_end_matches('0').trim_end_matches('.').to_string()
            }
        }
    };
    let (fx, fy) = (fmt(c.xlog), fmt(c.ylog));
    chart
        .configure_mesh()
        .x_desc(&c.xlabel)
        .y_desc(&c.ylabel)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, s) in c.series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64)> =
            s.points.iter().filter_map(|p| Some((tx(p.0, c.xlog)?, tx(p.1, c.ylog)?))).collect();
        let style = ShapeStyle::from(&color).stroke_width(2);
        if s.line {
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(|e| e.to_string())?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
        }
        if s.markers {
            let a = chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, style.filled())))
                .map_err(|e| e.to_string())?;
            if !s.line {
                a.label(s.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 9, y), 3, style.filled()));
            }
        }
        if let Some(b) = &s.bars {
            for (p, (lo, hi)) in s.points.iter().zip(b) {
                if let (Some(x), Some(l), Some(h)) =
                    (tx(p.0, c.xlog), tx(*lo, c.ylog), tx(*hi, c.ylog))
                {
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![(x, l), (x, h)], style)))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
    }
    // Reference lines, dotted: every other of 40 pieces of the segment from a to b.
    let dotted = ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1);
    let refs =
        c.vlines.iter().filter_map(|(v, l)| tx(*v, c.xlog).map(|x| ((x, y0), (x, y1), l))).chain(
            c.hlines.iter().filter_map(|(v, l)| tx(*v, c.ylog).map(|y| ((x0, y), (x1, y), l))),
        );
    for (a, b, label) in refs {
        let at = |t: f64| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        let segs: Vec<_> = (0..40)
            .step_by(2)
            .map(|k| PathElement::new(vec![at(k as f64 / 40.0), at((k + 1) as f64 / 40.0)], dotted))
            .collect();
        chart
            .draw_series(segs)
            .map_err(|e| e.to_string())?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], dotted));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 13))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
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
    draw(BitMapBackend::new(&png, (WIDTH, HEIGHT)).into_drawing_area(), chart)
        .map_err(|e| fail(&png, e))?;
    draw(SVGBackend::new(&svg, (WIDTH, HEIGHT)).into_drawing_area(), chart)
        .map_err(|e| fail(&svg, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
