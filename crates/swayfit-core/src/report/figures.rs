//! The report's figures as SVG strings (plotters' SVG backend: text stays
//! text, no fonts or system libraries are needed, and the page embeds them).

use plotters::coord::Shift;
use plotters::prelude::*;

/// Why a figure could not be drawn (a drawing error of the backend).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("figure '{figure}': {reason}")]
pub struct FigureError {
    pub figure: &'static str,
    pub reason: String,
}

/// Size of every figure, px (the page scales them to its width).
const SIZE: (u32, u32) = (720, 320);
const DATA: RGBColor = RGBColor(40, 90, 160);
const MODEL: RGBColor = RGBColor(200, 70, 40);
/// The band the model misses most, shaded on the spectrum.
const WORST_BAND: RGBColor = RGBColor(230, 160, 20);
const FONT: (&str, u32) = ("sans-serif", 15);

/// Draws into an SVG string with `draw`, naming errors after `figure`.
fn svg(
    figure: &'static str,
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<String, FigureError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        let result = root
            .fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| draw(&root).map_err(|e| e.to_string()))
            .and_then(|_| root.present().map_err(|e| e.to_string()));
        result.map_err(|reason| FigureError { figure, reason })?;
    }
    Ok(out)
}

/// Every figure's frame: margins, and room for the axis labels
/// (`y_label_px` wide for the vertical axis).
fn frame<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    y_label_px: u32,
) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(root);
    b.margin(12)
        .x_label_area_size(42)
        .y_label_area_size(y_label_px);
    b
}

/// A chart on log–log axes, drawn into an SVG string.
type LogLogChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A log–log power-spectrum chart (frequency, Hz, against PSD, mm²/Hz)
/// over `x` and `y`, its mesh drawn: the spectrum figures' one frame.
fn psd_chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<LogLogChart<'a, 'b>, Box<dyn std::error::Error>> {
    let mut chart =
        frame(root, 70).build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz)")
        .y_desc("PSD (mm²/Hz)")
        .x_label_formatter(&|v| log_label(*v))
        .y_label_formatter(&|v| log_label(*v))
        .label_style(FONT)
        .draw()?;
    Ok(chart)
}

/// The legend box, at `position`.
fn legend<'a, 'b: 'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> Result<(), Box<dyn std::error::Error>>
where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(FONT)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// A finite range padded by 5 % (a flat series gets ±1).
fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    (lo - pad, hi + pad)
}

/// A log axis' tick at three significant digits (its key points come out
/// of exp as 99.99999…): plain from 0.001 to 10⁴, else as a power of ten.
fn log_label(v: f64) -> String {
    let rounded: f64 = format!("{v:.2e}").parse().unwrap_or(v);
    if (1e-3..1e4).contains(&rounded.abs()) {
        format!("{rounded}")
    } else {
        format!("{rounded:e}")
    }
}

/// A positive range for log axes, padded by ×/÷ 1.3.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.1, 10.0);
    }
    (lo / 1.3, hi * 1.3)
}

/// (a) The COP trace over time (at most ~4,000 points drawn).
pub fn cop_trace(
    name: &str,
    axis: crate::recording::Axis,
    cop_mm: &[f64],
    rate_hz: f64,
) -> Result<String, FigureError> {
    cop_traces(
        axis,
        &[CopSeries {
            name,
            cop_mm,
            rate_hz,
        }],
    )
}

/// (b) Periodogram and the fitted model's spectrum, log–log, on the band,
/// and (when given) beyond it to the Nyquist frequency in log bins, drawn
/// lighter: the lines the fit did not use. `worst_hz`, when given, is
/// shaded: the band the model misses most.
pub fn spectrum(
    band: &SpectrumSeries<'_>,
    beyond: Option<&SpectrumSeries<'_>>,
    band_hz: [f64; 2],
    worst_hz: Option<[f64; 2]>,
) -> Result<String, FigureError> {
    let all = || std::iter::once(band).chain(beyond);
    let (x0, x1) = log_range(
        all()
            .flat_map(|s| s.freqs_hz.iter().copied())
            .chain(band_hz),
    );
    // The data and the fitted band set the scale: a lab filter's model falls
    // decades below the plate's noise floor near the Nyquist frequency, and
    // is drawn down to the frame, not the frame down to it.
    let (y0, y1) = log_range(
        all()
            .flat_map(|s| s.periodogram.iter())
            .chain(band.model)
            .copied(),
    );
    let (data, fitted) = (band.pairs(band.periodogram), band.pairs(band.model));
    let (data_beyond, mut model_beyond) = beyond
        .map(|b| (b.pairs(b.periodogram), b.pairs(b.model)))
        .unwrap_or_default();
    if let Some(below) = model_beyond.iter().position(|(_, s)| *s < y0) {
        model_beyond.truncate(below + 1);
        if let Some(last) = model_beyond.last_mut() {
            last.1 = y0;
        }
    }
    svg("spectrum", |root| {
        let mut chart = psd_chart(root, (x0, x1), (y0, y1))?;
        if let Some([lo, hi]) = worst_hz {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(lo.max(x0), y0), (hi.min(x1), y1)],
                    WORST_BAND.mix(0.18).filled(),
                )))?
                .label("band farthest from the model")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 4), (x + 20, y + 4)], WORST_BAND.mix(0.3).filled())
                });
        }
        for edge in band_hz {
            chart.draw_series(LineSeries::new(
                vec![(edge, y0), (edge, y1)],
                BLACK.mix(0.4).stroke_width(1),
            ))?;
        }
        chart
            .draw_series(
                data.iter()
                    .map(|p| Circle::new(*p, 2, DATA.mix(0.7).filled())),
            )?
            .label("periodogram")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, DATA.filled()));
        chart
            .draw_series(LineSeries::new(fitted, MODEL.stroke_width(2)))?
            .label("fitted model")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MODEL.stroke_width(2)));
        if !data_beyond.is_empty() {
            chart
                .draw_series(
                    data_beyond
                        .iter()
                        .map(|p| Circle::new(*p, 3, DATA.mix(0.6).stroke_width(1))),
                )?
                .label("periodogram beyond the band (bin means)")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, DATA.stroke_width(1)));
            chart
                .draw_series(DashedLineSeries::new(
                    model_beyond,
                    6,
                    4,
                    MODEL.mix(0.8).stroke_width(2),
                ))?
                .label("model beyond the band, S(f)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], MODEL.mix(0.5).stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        Ok(())
    })
}

/// One series of the spectrum figure: line (or bin) frequencies with the
/// periodogram and the model on them, mm²/Hz.
#[derive(Debug, Clone, Copy)]
pub struct SpectrumSeries<'a> {
    pub freqs_hz: &'a [f64],
    pub periodogram: &'a [f64],
    pub model: &'a [f64],
}

impl SpectrumSeries<'_> {
    /// The positive points of `values` on the frequencies (log axes).
    fn pairs(&self, values: &[f64]) -> Vec<(f64, f64)> {
        self.freqs_hz
            .iter()
            .zip(values)
            .filter(|(f, s)| **f > 0.0 && **s > 0.0)
            .map(|(f, s)| (*f, *s))
            .collect()
    }
}

/// A straight line through the SDF: intercept (mm²) and slope (mm²/s).
#[derive(Debug, Clone, Copy)]
pub struct SdfLine {
    pub intercept: f64,
    pub slope: f64,
    pub from_s: f64,
    pub to_s: f64,
}

/// (c) Stabilogram diffusion of the data and of the model, with the data's
/// short- and long-term lines.
pub fn diffusion(
    lag_s: &[f64],
    data: Option<&[f64]>,
    model: Option<&[f64]>,
    lines: &[SdfLine],
) -> Result<String, FigureError> {
    let x1 = lag_s.last().copied().unwrap_or(10.0);
    let (_, y1) = padded(data.into_iter().chain(model).flatten().copied());
    svg("diffusion", |root| {
        let mut chart = frame(root, 60).build_cartesian_2d(0.0..x1, 0.0..y1.max(1e-9))?;
        chart
            .configure_mesh()
            .x_desc("lag (s)")
            .y_desc("mean squared displacement (mm²)")
            .label_style(FONT)
            .draw()?;
        if let Some(d) = data {
            chart
                .draw_series(LineSeries::new(
                    lag_s.iter().copied().zip(d.iter().copied()),
                    DATA.stroke_width(2),
                ))?
                .label("recording")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], DATA.stroke_width(2)));
        }
        if let Some(m) = model {
            chart
                .draw_series(LineSeries::new(
                    lag_s.iter().copied().zip(m.iter().copied()),
                    MODEL.stroke_width(2),
                ))?
                .label("fitted model (expected)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], MODEL.stroke_width(2))
                });
        }
        for l in lines {
            chart.draw_series(LineSeries::new(
                [l.from_s, l.to_s].map(|t| (t, l.intercept + l.slope * t)),
                BLACK.mix(0.6).stroke_width(1),
            ))?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    })
}

/// The label of segment `v` (its centre), or nothing between segments.
fn segment_label(labels: &[String], v: &SegmentValue<i32>) -> String {
    match v {
        SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
        _ => String::new(),
    }
}

/// (d) ln(model / target) per measure as bars.
pub fn residual_bars(rows: &[(String, f64)]) -> Result<String, FigureError> {
    let n = rows.len().max(1) as i32;
    let limit = rows.iter().map(|r| r.1.abs()).fold(0.1f64, f64::max) * 1.15;
    let labels: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    svg("residuals", |root| {
        let mut chart =
            frame(root, 60).build_cartesian_2d((0..n).into_segmented(), -limit..limit)?;
        chart
            .configure_mesh()
            .x_labels(n as usize + 1)
            .x_label_formatter(&|v| segment_label(&labels, v))
            .x_desc("measure")
            .y_desc("ln(model / target)")
            .label_style(("sans-serif", 12))
            .disable_x_mesh()
            .draw()?;
        chart.draw_series(rows.iter().enumerate().map(|(i, (_, v))| {
            let color = if v.abs() > 0.25 { MODEL } else { DATA };
            let mut bar = Rectangle::new(
                [
                    (SegmentValue::Exact(i as i32), 0.0),
                    (SegmentValue::Exact(i as i32 + 1), *v),
                ],
                color.filled(),
            );
            bar.set_margin(0, 0, 6, 6);
            bar
        }))?;
        chart.draw_series(LineSeries::new(
            vec![(SegmentValue::Exact(0), 0.0), (SegmentValue::Exact(n), 0.0)],
            BLACK.stroke_width(1),
        ))?;
        Ok(())
    })
}

/// One quantity placed in its reference group: the person's value and the
/// group's predictive P5, P50 and P95 for a value of as many trials.
#[derive(Debug, Clone)]
pub struct NormMark {
    pub name: String,
    pub value: f64,
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
}

impl NormMark {
    /// A standing's placed quantities, as the norms figure draws them.
    pub fn of_standing(s: &crate::norms::Standing) -> Vec<NormMark> {
        s.entries
            .iter()
            .map(|e| NormMark {
                name: e.quantity.short_label().to_string(),
                value: e.value,
                p5: e.p5,
                p50: e.p50,
                p95: e.p95,
            })
            .collect()
    }
}

/// (e) The person inside the group's P5–P95 band, every quantity divided
/// by its group's median (so each shares one log axis; 1 is the median).
pub fn norms(marks: &[NormMark]) -> Result<String, FigureError> {
    let ratio = |v: f64, m: &NormMark| v / m.p50;
    let (y0, y1) = log_range(
        marks
            .iter()
            .flat_map(|m| [m.value, m.p5, m.p95].map(|v| ratio(v, m))),
    );
    let n = marks.len().max(1) as i32;
    let labels: Vec<String> = marks.iter().map(|m| m.name.clone()).collect();
    let at = |i: usize| SegmentValue::CenterOf(i as i32);
    svg("norms", |root| {
        let mut chart = frame(root, 70).build_cartesian_2d(
            (0..n).into_segmented(),
            (y0.min(0.5)..y1.max(2.0)).log_scale(),
        )?;
        chart
            .configure_mesh()
            .x_labels(n as usize + 1)
            .x_label_formatter(&|v| segment_label(&labels, v))
            .x_desc("quantity")
            .y_desc("relative to the group's median")
            .label_style(FONT)
            .disable_x_mesh()
            .draw()?;
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(marks.iter().enumerate().map(|(i, m)| {
                ErrorBar::new_vertical(
                    at(i),
                    ratio(m.p5, m),
                    1.0,
                    ratio(m.p95, m),
                    grey.stroke_width(6),
                    16,
                )
            }))?
            .label("group P5–P95 (tick: median)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(6))
            });
        chart.draw_series(
            (0..marks.len()).map(|i| Cross::new((at(i), 1.0), 5, BLACK.stroke_width(1))),
        )?;
        chart
            .draw_series(
                marks
                    .iter()
                    .enumerate()
                    .map(|(i, m)| Circle::new((at(i), ratio(m.value, m)), 6, MODEL.filled())),
            )?
            .label("this subject")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, MODEL.filled()));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// (f) Each measure's target against the fitted model's value, log–log,
/// with the line of equality.
pub fn targets_vs_fitted(rows: &[(String, f64, f64)]) -> Result<String, FigureError> {
    let (lo, hi) = log_range(rows.iter().flat_map(|r| [r.1, r.2]));
    svg("targets", |root| {
        let mut chart =
            frame(root, 70).build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("target (its unit)")
            .y_desc("fitted model")
            .label_style(FONT)
            .draw()?;
        chart.draw_series(LineSeries::new(vec![(lo, lo), (hi, hi)], BLACK.mix(0.5)))?;
        chart.draw_series(
            rows.iter()
                .filter(|r| r.1 > 0.0 && r.2 > 0.0)
                .map(|r| Circle::new((r.1, r.2), 4, DATA.filled())),
        )?;
        chart.draw_series(
            rows.iter()
                .filter(|r| r.1 > 0.0 && r.2 > 0.0)
                .map(|r| Text::new(r.0.clone(), (r.1, r.2), ("sans-serif", 12))),
        )?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_read_as_round_numbers() {
        assert_eq!(log_label(99.999_999_999), "100");
        assert_eq!(log_label(0.099_999_999_8), "0.1");
        assert_eq!(log_label(1.000_000_2e-6), "1e-6");
        assert_eq!(log_label(2.5e5), "2.5e5");
    }

    #[test]
    fn a_trace_has_axes_labels_and_a_path() {
        let x: Vec<f64> = (0..6000).map(|i| (i as f64 * 0.01).sin()).collect();
        let s = cop_trace("t.csv", crate::recording::Axis::Ap, &x, 100.0).unwrap();
        assert!(s.starts_with("<svg"), "{}", &s[..40]);
        assert!(s.contains("time (s)") && s.contains("AP COP"));
        assert!(s.contains("<polyline") || s.contains("<path"));
        assert!(s.contains("t.csv"));
    }
}

/// One quantity's change between two visits.
#[derive(Debug, Clone)]
pub struct ChangeMark {
    pub name: String,
    pub ratio: f64,
    /// The ratio's 95 % interval.
    pub interval: Option<(f64, f64)>,
    /// The minimal detectable change, as a ratio (its band is 1/mdc – mdc).
    pub mdc_ratio: Option<f64>,
}

/// (g) Each quantity's change between visits (second / first, log axis)
/// with its 95 % interval, inside the band of the minimal detectable change.
pub fn changes(marks: &[ChangeMark]) -> Result<String, FigureError> {
    let (y0, y1) = log_range(marks.iter().flat_map(|m| {
        let (lo, hi) = m.interval.unwrap_or((m.ratio, m.ratio));
        let mdc = m.mdc_ratio.unwrap_or(1.0);
        [m.ratio, lo, hi, mdc, 1.0 / mdc]
    }));
    let n = marks.len().max(1) as i32;
    let labels: Vec<String> = marks.iter().map(|m| m.name.clone()).collect();
    let at = |i: usize| SegmentValue::CenterOf(i as i32);
    svg("changes", |root| {
        let mut chart = frame(root, 70).build_cartesian_2d(
            (0..n).into_segmented(),
            // Room above the highest mark for the legend.
            (y0.min(0.8)..y1.max(1.25) * 3.0).log_scale(),
        )?;
        chart
            .configure_mesh()
            .x_labels(n as usize + 1)
            .x_label_formatter(&|v| segment_label(&labels, v))
            .y_label_formatter(&|v| log_label(*v))
            .x_desc("quantity")
            .y_desc("second visit / first")
            .label_style(FONT)
            .disable_x_mesh()
            .draw()?;
        let grey = RGBColor(190, 190, 190);
        chart
            .draw_series(marks.iter().enumerate().filter_map(|(i, m)| {
                m.mdc_ratio.map(|f| {
                    PathElement::new(vec![(at(i), 1.0 / f), (at(i), f)], grey.stroke_width(18))
                })
            }))?
            .label("minimal detectable change (95 %)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(10))
            });
        chart
            .draw_series(marks.iter().enumerate().filter_map(|(i, m)| {
                m.interval.map(|(lo, hi)| {
                    ErrorBar::new_vertical(at(i), lo, m.ratio, hi, DATA.stroke_width(2), 10)
                })
            }))?
            .label("change with its 95 % interval")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], DATA.stroke_width(2)));
        chart.draw_series(
            marks
                .iter()
                .enumerate()
                .map(|(i, m)| Circle::new((at(i), m.ratio), 5, DATA.filled())),
        )?;
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// The colours of a person's trials, in turn (the first is the report's).
const TRIAL_COLOURS: [RGBColor; 4] = [
    DATA,
    RGBColor(30, 140, 80),
    RGBColor(140, 60, 170),
    RGBColor(110, 110, 110),
];

fn trial_colour(i: usize) -> RGBColor {
    TRIAL_COLOURS[i % TRIAL_COLOURS.len()]
}

/// One trial's COP on a person's page.
#[derive(Debug, Clone, Copy)]
pub struct CopSeries<'a> {
    pub name: &'a str,
    pub cop_mm: &'a [f64],
    pub rate_hz: f64,
}

/// (g) Trials' COP traces over time on one axis, each in its colour (at
/// most ~4,000 points drawn in all).
pub fn cop_traces(
    axis: crate::recording::Axis,
    traces: &[CopSeries<'_>],
) -> Result<String, FigureError> {
    let series: Vec<Vec<(f64, f64)>> = traces
        .iter()
        .map(|t| {
            let step = (t.cop_mm.len() * traces.len() / 4000).max(1);
            let mean = t.cop_mm.iter().sum::<f64>() / t.cop_mm.len().max(1) as f64;
            t.cop_mm
                .iter()
                .enumerate()
                .step_by(step)
                .map(|(i, x)| (i as f64 / t.rate_hz, x - mean))
                .collect()
        })
        .collect();
    let t_max = traces
        .iter()
        .map(|t| t.cop_mm.len() as f64 / t.rate_hz)
        .fold(1.0, f64::max);
    let (y0, y1) = padded(series.iter().flatten().map(|p| p.1));
    svg("cop-trace", |root| {
        let mut chart = frame(root, 60).build_cartesian_2d(0.0..t_max, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(format!(
                "{} COP, mean removed (mm)",
                axis.as_str().to_uppercase()
            ))
            .label_style(FONT)
            .draw()?;
        for (i, (t, points)) in traces.iter().zip(series).enumerate() {
            let colour = trial_colour(i);
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(1)))?
                .label(t.name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// Means of the positive values in quarter-octave bins of frequency.
fn quarter_octave_means(freqs_hz: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let mut bins: std::collections::BTreeMap<i64, (f64, f64, usize)> = Default::default();
    for (&f, &v) in freqs_hz.iter().zip(values) {
        if f > 0.0 && v > 0.0 && v.is_finite() {
            let b = bins.entry((4.0 * f.log2()).floor() as i64).or_default();
            *b = (b.0 + f.ln(), b.1 + v, b.2 + 1);
        }
    }
    bins.values()
        .map(|(lf, v, n)| ((lf / *n as f64).exp(), v / *n as f64))
        .collect()
}

/// (h) Several trials' periodograms (quarter-octave means, points joined)
/// and each trial's fitted model (dashed), one colour per trial, log–log.
pub fn spectra(series: &[(&str, SpectrumSeries<'_>)]) -> Result<String, FigureError> {
    let data: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, s)| quarter_octave_means(s.freqs_hz, s.periodogram))
        .collect();
    let models: Vec<Vec<(f64, f64)>> = series.iter().map(|(_, s)| s.pairs(s.model)).collect();
    let (x0, x1) = log_range(series.iter().flat_map(|(_, s)| s.freqs_hz.iter().copied()));
    let (y0, y1) = log_range(data.iter().chain(&models).flatten().map(|p| p.1));
    svg("spectra", |root| {
        let mut chart = psd_chart(root, (x0, x1), (y0, y1))?;
        for (i, ((name, _), (points, model))) in
            series.iter().zip(data.iter().zip(models)).enumerate()
        {
            let colour = trial_colour(i);
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(1)))?
                .label(name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart.draw_series(points.iter().map(|p| Circle::new(*p, 3, colour.filled())))?;
            chart.draw_series(DashedLineSeries::new(model, 6, 4, colour.stroke_width(2)))?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        Ok(())
    })
}
