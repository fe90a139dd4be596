//! PNG plots for `lfvr reproduce`: line charts (one or two y axes), grouped bar charts and
//! PDF + CDF histograms, drawn with plotters into memory and written atomically.
//!
//! Text uses the Ubuntu Light font that egui bundles (`epaint_default_fonts`), so plots render
//! the same on any machine, fonts installed or not.

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::Path;

/// Plot size, pixels.
const SIZE: (u32, u32) = (1000, 620);
const FONT: &str = "sans-serif";

/// Series colours (a colour-blind-safe palette, Wong 2011).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(90, 90, 90),
];

/// The colour of series `i`.
fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Draws a chart's legend at `pos`.
macro_rules! legend {
    ($chart:expr, $pos:expr) => {
        $chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 16))
            .position($pos)
            .draw()
            .map_err(err)
    };
}

/// Draws each series as a line in its palette colour (with round marks when `marks`) and
/// labels it for the legend.
macro_rules! draw_lines {
    ($chart:expr, $series:expr, $marks:expr) => {
        for (i, s) in $series.iter().enumerate() {
            let c = colour(i);
            $chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(err)?
                .label(&s.name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3)));
            if $marks {
                $chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, c.filled())))
                    .map_err(err)?;
            }
        }
    };
}

/// A named series of `(x, y)` points.
pub struct Series {
    /// Legend label.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a name and points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
        }
    }
}

fn register_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| anyhow!("the bundled plot font does not load"))
}

/// Draws into an RGB buffer with `draw`, then writes it to `path` as a PNG (atomically).
fn render(
    path: &Path,
    draw: impl FnOnce(DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    register_font()?;
    let mut buf = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        draw(root.clone())?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    lightfield::image::save_rgb8_png(path, SIZE.0 as usize, SIZE.1 as usize, &buf)
        .with_context(|| format!("writing the plot {}", path.display()))
}

/// `range` widened by 5 % each side (and to a unit span when empty).
fn pad(range: Range<f64>) -> Range<f64> {
    let span = range.end - range.start;
    if !(span.is_finite() && span > 0.0) {
        return range.start - 0.5..range.start + 0.5;
    }
    range.start - 0.05 * span..range.end + 0.05 * span
}

/// The extent of values (ignoring non-finite ones).
pub(crate) fn extent(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi { 0.0..1.0 } else { lo..hi }
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

/// A line chart: one line (with point marks when `marks`) per series; `y` is fitted to the data
/// unless given.
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y: Option<Range<f64>>,
    marks: bool,
) -> Result<()> {
    let all = || series.iter().flat_map(|s| s.points.iter());
    let xr = pad(extent(all().map(|p| p.0)));
    let yr = y.unwrap_or_else(|| pad(extent(all().map(|p| p.1))));
    render(path, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 26))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xr, yr)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(err)?;
        draw_lines!(chart, series, marks);
        legend!(chart, SeriesLabelPosition::LowerRight)
    })
}

/// Two y axes over one x axis: `left` series against the left axis (log scale when
/// `left_log`), `right` series (dashed) against the right one.
pub fn two_axes(
    path: &Path,
    title: &str,
    x_label: &str,
    (left_label, left, left_log): (&str, &[Series], bool),
    (right_label, right, right_range): (&str, &[Series], Option<Range<f64>>),
) -> Result<()> {
    let xs = left
        .iter()
        .chain(right)
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let xr = pad(extent(xs));
    let ly = extent(left.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let ry = right_range.unwrap_or_else(|| {
        pad(extent(
            right.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
        ))
    });
    render(path, |root| {
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(title, (FONT, 26))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .right_y_label_area_size(80);
        let lo = (ly.start * 0.7).max(1e-6);
        let hi = (ly.end * 1.4).max(lo * 10.0);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart.set_secondary_coord(xr.clone(), ry.clone());
                chart
                    .configure_mesh()
                    .x_desc(x_label)
                    .y_desc(left_label)
                    .label_style((FONT, 16))
                    .axis_desc_style((FONT, 18))
                    .draw()
                    .map_err(err)?;
                chart
                    .configure_secondary_axes()
                    .y_desc(right_label)
                    .label_style((FONT, 16))
                    .axis_desc_style((FONT, 18))
                    .draw()
                    .map_err(err)?;
                draw_lines!(chart, left, true);
                for (j, s) in right.iter().enumerate() {
                    let c = colour(left.len() + j);
                    chart
                        .draw_secondary_series(DashedLineSeries::new(
                            s.points.iter().copied(),
                            8,
                            5,
                            c.stroke_width(2),
                        ))
                        .map_err(err)?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3))
                        });
                    chart
                        .draw_secondary_series(
                            s.points
                                .iter()
                                .map(|&p| TriangleMarker::new(p, 5, c.filled())),
                        )
                        .map_err(err)?;
                }
                legend!(chart, SeriesLabelPosition::UpperRight)
            }};
        }
        if left_log {
            draw!(
                builder
                    .build_cartesian_2d(xr.clone(), (lo..hi).log_scale())
                    .map_err(err)?
            )
        } else {
            draw!(
                builder
                    .build_cartesian_2d(xr.clone(), pad(ly.clone()))
                    .map_err(err)?
            )
        }
    })
}

/// Grouped bars: one group per `groups` entry, one bar per series in each group, the value
/// printed above each bar by `value_label` (a value that is not finite leaves its bar out). `y` is fitted from 0 unless given; `log` draws the
/// y axis logarithmic (values must be positive).
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[(String, Vec<f64>)],
    y: Option<Range<f64>>,
    log: bool,
    value_label: fn(f64) -> String,
) -> Result<()> {
    let n = series.len().max(1) as f64;
    let width = 0.8 / n;
    let values = || series.iter().flat_map(|s| s.1.iter().copied());
    let top = extent(values()).end;
    let xr = -0.5..groups.len() as f64 - 0.5;
    render(path, |root| {
        let mut b = ChartBuilder::on(&root);
        b.caption(title, (FONT, 26))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(80);
        let label = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < groups.len() {
                groups[i as usize].clone()
            } else {
                String::new()
            }
        };
        // Bars, value labels and a legend, on a linear or log axis.
        macro_rules! draw {
            ($chart:expr, $base:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(groups.len() * 2 + 1)
                    .x_label_formatter(&label)
                    .y_desc(y_label)
                    .label_style((FONT, 16))
                    .axis_desc_style((FONT, 18))
                    .draw()
                    .map_err(err)?;
                for (j, (name, vals)) in series.iter().enumerate() {
                    let c = colour(j);
                    let x0 = |g: usize| g as f64 - 0.4 + width * j as f64;
                    chart
                        .draw_series(vals.iter().enumerate().filter(|(_, v)| v.is_finite()).map(
                            |(g, &v)| {
                                Rectangle::new(
                                    [(x0(g), $base), (x0(g) + width * 0.92, v)],
                                    c.filled(),
                                )
                            },
                        ))
                        .map_err(err)?
                        .label(name)
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled())
                        });
                    chart
                        .draw_series(vals.iter().enumerate().filter(|(_, v)| v.is_finite()).map(
                            |(g, &v)| {
                                Text::new(
                                    value_label(v),
                                    (x0(g) + width * 0.46, v),
                                    (FONT, 14)
                                        .into_font()
                                        .color(&BLACK)
                                        .pos(Pos::new(HPos::Center, VPos::Bottom)),
                                )
                            },
                        ))
                        .map_err(err)?;
                }
                if series.len() > 1 {
                    legend!(chart, SeriesLabelPosition::UpperRight)?;
                }
            }};
        }
        if log {
            let lo = extent(values().filter(|v| *v > 0.0)).start.max(1e-6) * 0.5;
            let hi = top.max(lo * 10.0) * 3.0;
            draw!(
                b.build_cartesian_2d(xr.clone(), (lo..hi).log_scale())
                    .map_err(err)?,
                lo
            );
        } else {
            // All values zero (or tiny): a unit axis, as plotters cannot place ticks on a
            // vanishing range.
            let span = if top > 1e-6 { top } else { 1.0 };
            let yr = y.clone().unwrap_or(0.0..span * 1.12);
            let base = yr.start;
            draw!(b.build_cartesian_2d(xr.clone(), yr).map_err(err)?, base);
        }
        Ok(())
    })
}

/// A coverage label: three decimals and a percent sign (values near 100 % differ in the
/// decimals).
pub fn percent(v: f64) -> String {
    format!("{v:.3} %")
}

/// A value with about three significant digits.
pub fn fmt_value(v: f64) -> String {
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// A histogram of `values` over `range` in `bins` bins, as a probability (bars, left axis) and
/// the cumulative distribution (curve, right axis), like thesis Fig. 4.8(b).
pub fn pdf_cdf(
    path: &Path,
    title: &str,
    x_label: &str,
    series: &[(String, Vec<f64>)],
    range: Range<f64>,
    bins: usize,
) -> Result<()> {
    let bins = bins.max(1);
    let step = (range.end - range.start) / bins as f64;
    let hist = |values: &[f64]| {
        let mut h = vec![0usize; bins];
        for &v in values {
            let b = ((v - range.start) / step).floor();
            h[(b.max(0.0) as usize).min(bins - 1)] += 1;
        }
        let n = values.len().max(1) as f64;
        h.into_iter().map(|c| c as f64 / n).collect::<Vec<f64>>()
    };
    let hists: Vec<Vec<f64>> = series.iter().map(|s| hist(&s.1)).collect();
    let top = hists.iter().flatten().fold(0.0f64, |m, &v| m.max(v));
    render(path, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 26))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .right_y_label_area_size(80)
            .build_cartesian_2d(range.clone(), 0.0..if top > 0.0 { top * 1.1 } else { 1.0 })
            .map_err(err)?
            .set_secondary_coord(range.clone(), 0.0..1.02);
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("probability (bars)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(err)?;
        chart
            .configure_secondary_axes()
            .y_desc("cumulative (curve)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(err)?;
        let n = series.len().max(1) as f64;
        for (j, ((name, values), h)) in series.iter().zip(&hists).enumerate() {
            let c = colour(j);
            let w = step / n;
            chart
                .draw_series(h.iter().enumerate().map(|(b, &p)| {
                    let x0 = range.start + b as f64 * step + w * j as f64;
                    Rectangle::new([(x0, 0.0), (x0 + w * 0.9, p)], c.mix(0.75).filled())
                }))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
            let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            sorted.sort_by(f64::total_cmp);
            let m = sorted.len().max(1) as f64;
            let cdf = sorted
                .iter()
                .enumerate()
                .map(|(i, &v)| (v.clamp(range.start, range.end), (i + 1) as f64 / m));
            chart
                .draw_secondary_series(LineSeries::new(
                    std::iter::once((range.start, 0.0)).chain(cdf),
                    c.stroke_width(2),
                ))
                .map_err(err)?;
        }
        legend!(chart, SeriesLabelPosition::UpperLeft)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        (info.width, info.height, buf)
    }

    #[test]
    fn plots_are_whole_pngs_with_ink_in_the_series_colours() {
        let dir = std::env::temp_dir().join(format!("lfvr-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = vec![Series::new(
            "a",
            (0..20).map(|i| (i as f64, (i * i) as f64)).collect(),
        )];
        let files = [
            dir.join("lines.png"),
            dir.join("bars.png"),
            dir.join("pdf.png"),
            dir.join("two.png"),
        ];
        lines(&files[0], "t", "x", "y", &s, None, true).unwrap();
        let groups = vec!["g1".to_string(), "g2".to_string()];
        let series = vec![("s".to_string(), vec![1.0, 2.5])];
        bars(&files[1], "t", "y", &groups, &series, None, false, percent).unwrap();
        let values: Vec<f64> = (0..100).map(|i| 90.0 + i as f64 * 0.1).collect();
        pdf_cdf(
            &files[2],
            "t",
            "x",
            &[("v".into(), values)],
            90.0..100.0,
            20,
        )
        .unwrap();
        two_axes(&files[3], "t", "x", ("ms", &s, true), ("%", &s, None)).unwrap();
        for f in &files {
            let (w, h, buf) = decode(f);
            assert_eq!((w, h), SIZE, "{}", f.display());
            // The first series colour is drawn somewhere.
            let c = colour(0);
            assert!(
                buf.chunks(3).any(|p| p == [c.0, c.1, c.2]),
                "{}: no series ink",
                f.display()
            );
        }
        // Degenerate data still plots: all-zero bars (a trace whose online and offline sets
        // agree everywhere), and a distribution with no values.
        let zeros = vec![("s".to_string(), vec![0.0, 0.0])];
        bars(
            &dir.join("zeros.png"),
            "t",
            "y",
            &groups,
            &zeros,
            None,
            false,
            percent,
        )
        .unwrap();
        pdf_cdf(
            &dir.join("empty.png"),
            "t",
            "x",
            &[("v".into(), vec![])],
            0.0..1.0,
            20,
        )
        .unwrap();
        for f in ["zeros.png", "empty.png"] {
            assert_eq!(decode(&dir.join(f)).0, SIZE.0);
        }
        if std::env::var_os("LFVR_KEEP_PLOTS").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
