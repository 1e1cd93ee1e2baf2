//! Labelled charts and shaded pictures: the one drawing module of the farm's report and the
//! learning runs.
//!
//! A [`Chart`] is data plus its words (title, axis labels with units, series names); it draws
//! itself with `plotters` as PNG ([`Chart::png`]) or SVG ([`Chart::svg`], whose `<text>`
//! elements the tests read). Every chart has a title, labelled axes with tick values, a legend
//! when it has more than one series, and category names on a categorical axis; values are
//! printed as the axis' [`Format`] says (counts as integers, fractions with two digits). Text
//! is drawn with DejaVu Sans, bundled (no system fonts). [`picture`] renders meshes and points
//! as shaded pictures (the report's gallery of grasps); [`page`] writes headings, tables,
//! charts and pictures as a self-contained HTML page and as Markdown.
//!
//! (Over 600 lines: a chart, its layout and both backends (PNG, SVG) are one drawing; the pictures
//! and pages are submodules.)

pub mod page;
pub mod picture;

use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// How values print on an axis, in bar labels and in tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Format {
    /// Integers (`75959`).
    Count,
    /// Two digits (`0.83`).
    Fraction,
    /// A fixed number of decimals.
    Decimals(usize),
}

impl Format {
    /// A tick label: as [`Format::show`], but no label at a fractional tick of a count axis.
    pub fn tick(self, v: f64) -> String {
        if self == Format::Count && (v - v.round()).abs() > 1e-9 {
            String::new()
        } else {
            self.show(v)
        }
    }

    /// The value as text.
    pub fn show(self, v: f64) -> String {
        match self {
            Format::Count => format!("{}", v.round() as i64),
            Format::Fraction => format!("{v:.2}"),
            Format::Decimals(d) => format!("{v:.d$}"),
        }
    }
}

/// An axis: its label (with the unit, e.g. `"penetration (mm)"`), how its values print, and
/// whether it is logarithmic (counts spanning orders of magnitude).
#[derive(Clone, Debug)]
pub struct Axis {
    /// Label, with the unit in parentheses.
    pub label: String,
    /// Tick format.
    pub format: Format,
    /// Logarithmic scale (values ≤ 0 are not drawn).
    pub log: bool,
}

impl Axis {
    /// A linear axis.
    pub fn new(label: impl Into<String>, format: Format) -> Self {
        Self {
            label: label.into(),
            format,
            log: false,
        }
    }
    /// The same axis, logarithmic.
    pub fn log(mut self) -> Self {
        self.log = true;
        self
    }
}

/// One series of bars: a value per category, optionally with an interval (e.g. a 95 % Wilson
/// interval) drawn as an error bar.
#[derive(Clone, Debug)]
pub struct BarSeries {
    /// Legend name.
    pub name: String,
    /// Value per category.
    pub values: Vec<f64>,
    /// Interval per category, `[low, high]`.
    pub intervals: Option<Vec<[f64; 2]>>,
}

/// One line: points (x, y) in order.
#[derive(Clone, Debug)]
pub struct LineSeries {
    /// Legend name.
    pub name: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

/// What a chart shows.
#[derive(Clone, Debug)]
pub enum Data {
    /// Horizontal bars, one row per category (names on the vertical axis), one bar per series.
    Bars {
        /// Category names, top to bottom.
        categories: Vec<String>,
        /// The series.
        series: Vec<BarSeries>,
    },
    /// A histogram on a numeric horizontal axis: bin edges (`counts.len() + 1` of them) and
    /// the count in each bin.
    Histogram {
        /// Bin edges, increasing.
        edges: Vec<f64>,
        /// Counts per bin.
        counts: Vec<f64>,
    },
    /// Lines on numeric axes.
    Lines(Vec<LineSeries>),
}

/// A chart: title, axes and data. For [`Data::Bars`] `x` is the value axis and `y` names the
/// categories; otherwise `x` and `y` are the horizontal and vertical axes.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Data.
    pub data: Data,
}

/// The series colours (Tableau 10), also the report's and the gallery's.
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the bundled font is valid: a failure would show as missing text, which the tests read
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

fn colour(i: usize) -> RGBColor {
    let c = PALETTE[i % PALETTE.len()];
    RGBColor(c[0], c[1], c[2])
}

impl Chart {
    /// The chart as PNG bytes, `size` = (width, height) px.
    pub fn png(&self, size: (u32, u32)) -> Result<Vec<u8>> {
        let mut rgb = vec![255u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            self.draw(&root)?;
            root.present()
                .map_err(|e| anyhow!("drawing chart '{}': {e}", self.title))?;
        }
        encode_png(&rgb, size)
    }

    /// The chart as an SVG document (text as `<text>` elements).
    pub fn svg(&self, size: (u32, u32)) -> Result<String> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
            self.draw(&root)?;
            root.present()
                .map_err(|e| anyhow!("drawing chart '{}': {e}", self.title))?;
        }
        Ok(out)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        register_font();
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing chart '{}': {e:?}", self.title);
        root.fill(&WHITE).map_err(e)?;
        let title = (FONT, 20).into_font().style(FontStyle::Bold);
        let mut b = ChartBuilder::on(root);
        b.caption(&self.title, title).margin(14);
        match &self.data {
            Data::Bars { categories, series } => self.draw_bars(&mut b, categories, series).map_err(e),
            Data::Histogram { edges, counts } => self.draw_histogram(&mut b, edges, counts).map_err(e),
            Data::Lines(lines) => self.draw_lines(&mut b, lines).map_err(e),
        }
    }

    fn draw_bars<DB: DrawingBackend>(
        &self,
        b: &mut ChartBuilder<DB>,
        categories: &[String],
        series: &[BarSeries],
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let n = categories.len().max(1);
        let top = series
            .iter()
            .flat_map(|s| {
                s.values
                    .iter()
                    .copied()
                    .chain(s.intervals.iter().flatten().map(|iv| iv[1]))
            })
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let hi = if top > 0.0 { top * 1.15 } else { 1.0 };
        let longest = categories.iter().map(|c| c.chars().count()).max().unwrap_or(4);
        let mut c = b
            .x_label_area_size(44)
            .y_label_area_size((longest as u32 * 8 + 16).clamp(40, 260))
            .build_cartesian_2d(0.0..hi, -0.5..n as f64 - 0.5)?;
        let xf = self.x.format;
        let names = categories.to_vec();
        c.configure_mesh()
            .disable_y_mesh()
            .x_desc(&self.x.label)
            .y_desc(&self.y.label)
            .y_labels(n)
            .y_label_formatter(&|v: &f64| {
                // rows are drawn top to bottom: row k sits at y = n − 1 − k
                let k = (n as f64 - 1.0 - v).round();
                if (n as f64 - 1.0 - v - k).abs() < 1e-6 && k >= 0.0 {
                    names.get(k as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_label_formatter(&|v: &f64| xf.tick(*v))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .draw()?;
        let m = series.len().max(1) as f64;
        for (j, s) in series.iter().enumerate() {
            let col = colour(j);
            let bars = s.values.iter().enumerate().map(move |(k, v)| {
                let y = n as f64 - 1.0 - k as f64;
                let (y0, y1) = (y + 0.4 - 0.8 * (j as f64 + 1.0) / m, y + 0.4 - 0.8 * j as f64 / m);
                Rectangle::new([(0.0, y0 + 0.02), (v.max(0.0), y1 - 0.02)], col.filled())
            });
            let drawn = c.draw_series(bars)?;
            if series.len() > 1 {
                drawn
                    .label(s.name.clone())
                    .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.filled()));
            }
            // the value at the end of each bar (after the interval, if any)
            let ivs = s.intervals.clone();
            let labels = s.values.iter().enumerate().map(|(k, v)| {
                let y = n as f64 - 1.0 - k as f64 + 0.4 - 0.8 * (j as f64 + 0.5) / m;
                let end = ivs
                    .as_ref()
                    .and_then(|iv| iv.get(k))
                    .map_or(*v, |iv| iv[1].max(*v));
                Text::new(
                    xf.show(*v),
                    (end.max(0.0) + hi * 0.01, y),
                    TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Left, VPos::Center)),
                )
            });
            c.draw_series(labels)?;
            if let Some(iv) = &s.intervals {
                let bars = iv.iter().enumerate().flat_map(|(k, iv)| {
                    let y = n as f64 - 1.0 - k as f64 + 0.4 - 0.8 * (j as f64 + 0.5) / m;
                    let h = 0.15 / m;
                    [
                        PathElement::new(vec![(iv[0], y), (iv[1], y)], RGBColor(40, 40, 40).stroke_width(1)),
                        PathElement::new(
                            vec![(iv[0], y - h), (iv[0], y + h)],
                            RGBColor(40, 40, 40).stroke_width(1),
                        ),
                        PathElement::new(
                            vec![(iv[1], y - h), (iv[1], y + h)],
                            RGBColor(40, 40, 40).stroke_width(1),
                        ),
                    ]
                });
                c.draw_series(bars)?;
            }
        }
        if series.len() > 1 {
            c.configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()?;
        }
        Ok(())
    }

    fn draw_histogram<DB: DrawingBackend>(
        &self,
        b: &mut ChartBuilder<DB>,
        edges: &[f64],
        counts: &[f64],
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let (x0, x1) = (
            edges.first().copied().unwrap_or(0.0),
            edges.last().copied().unwrap_or(1.0),
        );
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        let top = counts
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .max(1.0);
        let (xf, yf) = (self.x.format, self.y.format);
        let bins: Vec<(f64, f64, f64)> = edges
            .windows(2)
            .zip(counts)
            .map(|(w, c)| (w[0], w[1], *c))
            .collect();
        let col = colour(0);
        b.x_label_area_size(44).y_label_area_size(64);
        if self.y.log {
            let mut c = b.build_cartesian_2d(x0..x1, (0.5..top * 2.0).log_scale())?;
            c.configure_mesh()
                .x_desc(&self.x.label)
                .y_desc(&self.y.label)
                .x_label_formatter(&|v| xf.tick(*v))
                .y_label_formatter(&|v| yf.tick(*v))
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 15))
                .draw()?;
            c.draw_series(
                bins.iter()
                    .filter(|b| b.2 > 0.0)
                    .map(|&(a, z, n)| Rectangle::new([(a, 0.5), (z, n)], col.filled())),
            )?;
            c.draw_series(
                bins.iter()
                    .filter(|b| b.2 > 0.0)
                    .map(|&(a, z, n)| Rectangle::new([(a, 0.5), (z, n)], WHITE.stroke_width(1))),
            )?;
        } else {
            let mut c = b.build_cartesian_2d(x0..x1, 0.0..top * 1.1)?;
            c.configure_mesh()
                .x_desc(&self.x.label)
                .y_desc(&self.y.label)
                .x_label_formatter(&|v| xf.tick(*v))
                .y_label_formatter(&|v| yf.tick(*v))
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 15))
                .draw()?;
            c.draw_series(
                bins.iter()
                    .map(|&(a, z, n)| Rectangle::new([(a, 0.0), (z, n)], col.filled())),
            )?;
            c.draw_series(
                bins.iter()
                    .map(|&(a, z, n)| Rectangle::new([(a, 0.0), (z, n)], WHITE.stroke_width(1))),
            )?;
        }
        Ok(())
    }

    fn draw_lines<DB: DrawingBackend>(
        &self,
        b: &mut ChartBuilder<DB>,
        lines: &[LineSeries],
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let pts = || {
            lines
                .iter()
                .flat_map(|l| l.points.iter().copied())
                .filter(|p| p.0.is_finite() && p.1.is_finite())
        };
        let (mut x0, mut x1) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.0), a.1.max(p.0))
        });
        let (mut y0, mut y1) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.1), a.1.max(p.1))
        });
        if !(x0 < x1) {
            (x0, x1) = if x0.is_finite() {
                (x0 - 0.5, x0 + 0.5)
            } else {
                (0.0, 1.0)
            };
        }
        if !(y0 < y1) {
            (y0, y1) = if y0.is_finite() {
                (y0 - 0.5, y0 + 0.5)
            } else {
                (0.0, 1.0)
            };
        }
        let pad = (y1 - y0) * 0.05;
        let (y0, y1) = (if y0 >= 0.0 { (y0 - pad).max(0.0) } else { y0 - pad }, y1 + pad);
        let (xf, yf) = (self.x.format, self.y.format);
        let mut c = b
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        c.configure_mesh()
            .x_desc(&self.x.label)
            .y_desc(&self.y.label)
            .x_label_formatter(&|v| xf.tick(*v))
            .y_label_formatter(&|v| yf.tick(*v))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .draw()?;
        for (i, l) in lines.iter().enumerate() {
            let col = colour(i);
            let p: Vec<(f64, f64)> = l
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            c.draw_series(p.iter().map(|&q| Circle::new(q, 3, col.filled())))?;
            c.draw_series(plotters::series::LineSeries::new(p, col.stroke_width(2)))?
                .label(l.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3)));
        }
        if lines.len() > 1 {
            c.configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()?;
        }
        Ok(())
    }
}

/// The 95 % Wilson score interval `(low, high)` of `k` successes in `n` trials; `(0, 1)` for
/// no trials.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    wilson_rate(if n == 0 { 0.0 } else { k as f64 / n as f64 }, n)
}

/// The 95 % Wilson score interval of a rate `p` observed on `n` trials ([`wilson`] for a rate
/// that is not a count over `n`, e.g. a mean of per-trial fractions; (0, 1) when `n` is 0).
pub fn wilson_rate(p: f64, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, nf) = (1.959_963_985, n as f64);
    let den = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / den;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / den;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// RGB pixels (row-major, 3 bytes each) as PNG bytes.
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header()?;
    wr.write_image_data(rgb)?;
    wr.finish()?;
    Ok(out)
}

/// Draw lines of text onto RGB pixels (a caption on a picture): from the top-left corner
/// `(x, y)` px, `size` px high, black on the picture.
pub fn caption(
    rgb: &mut [u8],
    (w, h): (u32, u32),
    (x, y): (i32, i32),
    size: u32,
    lines: &[String],
) -> Result<()> {
    register_font();
    let root = BitMapBackend::with_buffer(rgb, (w, h)).into_drawing_area();
    for (i, l) in lines.iter().enumerate() {
        root.draw_text(
            l,
            &(FONT, size).into_font().color(&BLACK),
            (x, y + i as i32 * (size as i32 + 3)),
        )
        .map_err(|e| anyhow!("drawing a caption: {e:?}"))?;
    }
    root.present().map_err(|e| anyhow!("drawing a caption: {e:?}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(svg: &str) -> Vec<String> {
        // the content of every <text …>…</text> element
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().to_string()))
            .collect()
    }

    #[test]
    fn every_chart_kind_draws_its_title_axis_labels_ticks_legend_and_category_names() {
        let bars = Chart {
            title: "Yield per category".into(),
            x: Axis::new("valid fraction", Format::Fraction),
            y: Axis::new("category", Format::Count),
            data: Data::Bars {
                categories: vec!["mug".into(), "bottle".into(), "pan".into()],
                series: vec![
                    BarSeries {
                        name: "dlr_hit2".into(),
                        values: vec![0.5, 0.25, 0.75],
                        intervals: Some(vec![[0.4, 0.6], [0.1, 0.4], [0.6, 0.85]]),
                    },
                    BarSeries {
                        name: "leap".into(),
                        values: vec![0.3, 0.2, 0.1],
                        intervals: None,
                    },
                ],
            },
        };
        let t = texts(&bars.svg((640, 360)).expect("svg"));
        for want in [
            "Yield per category",
            "valid fraction",
            "category",
            "mug",
            "bottle",
            "pan",
            "dlr_hit2",
            "leap",
            "0.50",
            "0.75",
            "0.10",
        ] {
            assert!(
                t.iter().any(|s| s == want),
                "bar chart lacks text {want:?}: {t:?}"
            );
        }
        let hist = Chart {
            title: "Q2 penetration".into(),
            x: Axis::new("penetration (mm)", Format::Decimals(1)),
            y: Axis::new("scene grasps", Format::Count).log(),
            data: Data::Histogram {
                edges: (0..=10).map(|i| i as f64 * 2.0).collect(),
                counts: vec![5000.0, 300.0, 20.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0, 7.0],
            },
        };
        let t = texts(&hist.svg((640, 360)).expect("svg"));
        for want in [
            "Q2 penetration",
            "penetration (mm)",
            "scene grasps",
            "1000",
            "10",
            "4.0",
        ] {
            assert!(
                t.iter().any(|s| s == want),
                "histogram lacks text {want:?}: {t:?}"
            );
        }
        let lines = Chart {
            title: "Loss".into(),
            x: Axis::new("epoch", Format::Count),
            y: Axis::new("loss (nats)", Format::Decimals(2)),
            data: Data::Lines(vec![
                LineSeries {
                    name: "train".into(),
                    points: (0..5).map(|i| (i as f64, 1.0 / (1.0 + i as f64))).collect(),
                },
                LineSeries {
                    name: "validation".into(),
                    points: (0..5).map(|i| (i as f64, 1.2 / (1.0 + i as f64))).collect(),
                },
            ]),
        };
        let t = texts(&lines.svg((640, 360)).expect("svg"));
        for want in ["Loss", "epoch", "loss (nats)", "train", "validation", "0", "4"] {
            assert!(
                t.iter().any(|s| s == want),
                "line chart lacks text {want:?}: {t:?}"
            );
        }
        // the PNG of the same chart has dark text pixels in its title band
        let png = lines.png((640, 360)).expect("png");
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let mut r = dec.read_info().expect("png header");
        let mut buf = vec![0u8; r.output_buffer_size().expect("size")];
        r.next_frame(&mut buf).expect("png data");
        let dark = buf[..640 * 3 * 40]
            .chunks(3)
            .filter(|p| p[0] < 100 && p[1] < 100 && p[2] < 100)
            .count();
        assert!(
            dark > 50,
            "no title drawn into the PNG ({dark} dark pixels in the top 40 rows)"
        );
    }
}
