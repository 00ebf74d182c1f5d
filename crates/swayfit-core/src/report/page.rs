//! The report page: header, parameter table, figures, notes (maud escapes
//! every string it inserts; the SVG figures are inserted as they are).

use super::figures::{self, FigureError, NormMark, SdfLine};
use super::words::{condition_caveats, parameter_meaning};
use crate::fit::{
    Confidence, FitReport, IntervalSource, Method, SDF_MAX_LAG_S, SpectralLikelihood, Trial,
    TrialSpectrum, Verdict,
};
use crate::measures::{Detrend, LabFilterSource, LineWeights, Protocol, sdf_fast};
use crate::model::{ANALYSIS_RATE_HZ, ControlParams, ParamName};
use crate::norms::{FitResult, ReferenceQuery, Standing};
use crate::recording::Axis;
use crate::recording::RecordingSummary;
use maud::{DOCTYPE, Markup, PreEscaped, html};

/// What a report shows beside the fit itself.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// The fit's result: its report and its standing.
    pub report: &'a FitResult,
    /// The recorded trials (empty for reported measures).
    pub trials: &'a [Trial],
    /// The fit's label, if any.
    pub label: Option<&'a str>,
    /// When the fit was made (RFC 3339), if known.
    pub created_at: Option<&'a str>,
    /// The subject's height (m) and mass (kg), when they were given.
    pub subject: Option<(f64, f64)>,
    /// What was read from the recording(s): axis, column, units, 2-D panel.
    pub recording: Option<&'a RecordingSummary>,
    /// Who stood and how (age, sex, vision, surface), when it was said: the
    /// condition's caveats.
    pub person: Option<&'a ReferenceQuery>,
}

/// A4 page, figures kept whole, tables readable in print.
const STYLE: &str = r#"
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 60em; color: #222; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; }
h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
dl.meta { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
dl.meta dt { font-weight: 600; }
figure { margin: 1em 0; break-inside: avoid; }
figure svg { width: 100%; height: auto; }
figcaption { font-size: 0.9em; color: #444; }
.flag { color: #b03a1a; font-weight: 600; }
.muted { color: #666; font-style: italic; }
dl.words { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; font-size: 0.92em; }
dl.words dt { font-weight: 600; }
p.caveat { border-left: 3px solid #a06a00; padding-left: 0.6em; }
.verdict-good { color: #1a7a2e; } .verdict-fair { color: #a06a00; } .verdict-poor { color: #b03a1a; }
@page { size: A4; margin: 15mm; }
@media print { body { margin: 0; max-width: none; font-size: 10pt; } a { color: inherit; } }
"#;

/// What a medio-lateral fit is: the sagittal model's equations on the
/// frontal plane's sway, with the same body.
const ML_NOTE: &str = "This fit is of the medio-lateral sway. The model is the sagittal inverted pendulum of Maurer & Peterka (2005) applied to the frontal plane with the same body values (mass, centre-of-mass height, inertia about the ankles): there it is descriptive — frontal balance also moves load between the legs at the hips — so compare its parameters between conditions or people, not with anterior–posterior references.";

/// The whole page.
pub fn render(input: ReportInput<'_>) -> Result<String, FigureError> {
    let r = &input.report.report;
    let figures = figure_list(input)?;
    let each_trial = trial_figures(input)?;
    let title = input.label.unwrap_or("Postural control fit");
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            (head(&format!("swayfit report: {title}")))
            body {
                h1 { (title) }
                (header(input))
                h2 { "Parameters" }
                (parameter_table(r))
                (plain_words(r, input.person))
                (quality(r))
                @if let Some(p) = input.recording.and_then(|rec| rec.planar) {
                    h2 { "Clinical 2-D measures" }
                    (planar_table(&p))
                }
                @if !r.residuals.is_empty() && r.has_estimate() {
                    h2 { "The model against the record" }
                    (residual_table(r))
                }
                h2 { "Against people like this subject" }
                (norms_section(input.report.norms.as_ref()))
                h2 { "Figures" }
                @for (id, caption, svg) in &figures {
                    figure id=(id) {
                        (PreEscaped(svg))
                        figcaption { (caption) }
                    }
                }
                @if !r.trials.is_empty() {
                    h2 { "Each trial" }
                    (trial_table(r))
                    @for (id, caption, svg) in &each_trial {
                        figure id=(id) {
                            (PreEscaped(svg))
                            figcaption { (caption) }
                        }
                    }
                }
                @if !r.notes.is_empty() || r.axis == Some(Axis::Ml) {
                    h2 { "What this fit does and does not determine" }
                    ul {
                        @if r.axis == Some(Axis::Ml) {
                            li { (ML_NOTE) }
                        }
                        @for n in &r.notes { li { (n) } }
                    }
                }
                p { small { "swayfit " (env!("CARGO_PKG_VERSION")) " — model of Maurer & Peterka (2005)." } }
            }
        }
    };
    Ok(page.into_string())
}

/// A page's head: its title and the print-ready style every swayfit page shares.
pub(super) fn head(title: &str) -> Markup {
    head_styled(title, "")
}

/// A page's head with `extra` style after the shared one (a page's own layout).
pub(super) fn head_styled(title: &str, extra: &str) -> Markup {
    html! {
        head {
            meta charset="utf-8";
            meta name="viewport" content="width=device-width, initial-scale=1";
            title { (title) }
            style { (PreEscaped(STYLE)) (PreEscaped(extra)) }
        }
    }
}

fn header(input: ReportInput<'_>) -> Markup {
    let r = &input.report.report;
    let method = match (r.method, r.engine, r.band_hz) {
        (Method::Spectral, _, Some([lo, hi])) => match (r.likelihood, r.lines) {
            (Some(SpectralLikelihood::Debiased), Some(l)) => format!(
                "spectral (debiased Whittle likelihood, {} lines {:.4}–{:.2} Hz, the lowest {} at their exact expectation)",
                l.count, l.first_hz, l.last_hz, l.exact
            ),
            _ => format!("spectral (Whittle likelihood, band {lo}–{hi} Hz)"),
        },
        (Method::Measures, Some(e), _) => format!(
            "measures ({} engine, {} objective)",
            e.as_str(),
            r.objective_kind.map_or("–", |o| o.as_str())
        ),
        (m, _, _) => m.as_str().to_string(),
    };
    let sources: Vec<&str> = input.trials.iter().map(|t| t.name.as_str()).collect();
    html! {
        dl.meta {
            dt { "Method" } dd { (method) }
            dt { "Protocol" } dd { (r.protocol.name.as_str())
                @if r.protocol.removal() == Detrend::Line { ", each segment's least-squares line removed (the record as the spectral fit sees it)" } }
            @if !r.removed_lines.is_empty() {
                dt { "Removed line" } dd { (removed_lines_line(&r.removed_lines)) }
            }
            @if !sources.is_empty() {
                dt { "Recording" } dd { (sources.join(", ")) }
            }
            @if let Some(rec) = input.recording {
                dt { "Axis" } dd { (axis_line(rec)) }
            }
            @if let Some(t) = input.trials.first() {
                dt { "Duration" } dd { (format!("{:.1} s at {} Hz", t.cop_mm.len() as f64 / t.rate_hz, t.rate_hz)) }
            }
            @if let Some((height_m, mass_kg)) = input.subject {
                dt { "Subject" } dd { (format!("{height_m:.2} m, {mass_kg:.1} kg")) }
            }
            dt { "Body" } dd { (format!("{:.1} kg, centre of mass {:.2} m above the ankle", r.body.mass_kg, r.body.com_height_m)) }
            @if let Some(f) = r.lab_filter {
                dt { "Lab low-pass" } dd { (format!("{} ({})", f.describe(), match f.source {
                    LabFilterSource::Declared => "declared",
                    LabFilterSource::Detected => "detected from the periodogram above the band",
                    LabFilterSource::Session => "detected on most files of this session, applied here",
                })) }
            }
            @if let Some(c) = input.created_at {
                dt { "Fitted" } dd { (c) }
            }
        }
    }
}

/// The axis, its column and units, and why that column.
fn axis_line(rec: &RecordingSummary) -> String {
    let source = match rec.units_source {
        crate::recording::UnitsSource::Header => "from the header",
        crate::recording::UnitsSource::Given => "as given",
        crate::recording::UnitsSource::Assumed => "assumed",
    };
    let mut line = format!(
        "{} — column {} ({}, {source})",
        rec.axis.words(),
        rec.column,
        rec.units
    );
    if !rec.column_reason.is_empty() {
        line.push_str(&format!("; {}", rec.column_reason));
    }
    if let Some(other) = &rec.other_column {
        line.push_str(&format!("; {} column {other}", rec.axis.other().words()));
    }
    if !rec.axes_reason.is_empty() {
        line.push_str(&format!("; plate axes {} ({})", rec.axes, rec.axes_reason));
    }
    line
}

/// Each trial's removed line: slope and share of the raw RMS.
fn removed_lines_line(lines: &[crate::fit::RemovedLine]) -> String {
    lines
        .iter()
        .map(|l| {
            let name = if lines.len() > 1 {
                format!("{}: ", l.trial)
            } else {
                String::new()
            };
            format!(
                "{name}{:+.3} mm/s, {:.0} % of the raw RMS",
                l.slope_mm_per_s,
                100.0 * l.rms_share
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Each measure: the record as compared, the raw record, the model, and
/// how far apart on the measure's own scatter.
fn residual_table(r: &FitReport) -> Markup {
    let raw = r.residuals.iter().any(|x| x.raw.is_some());
    let what = if r.protocol.removal() == Detrend::Line {
        "line removed"
    } else {
        "mean removed"
    };
    let recorded = if r.method == Method::Measures && r.removed_lines.is_empty() {
        "target".to_string()
    } else {
        format!("recording ({what})")
    };
    let number = |v: f64| format!("{v:.4}");
    html! {
        table #residuals {
            thead { tr {
                th { "measure" } th { (recorded) }
                @if raw { th { "raw (mean removed)" } }
                th { "model" } th { "model / record" } th { "z" } th { "unit" }
            } }
            tbody {
                @for x in &r.residuals {
                    tr {
                        td { (x.measure.as_str()) }
                        td { (number(x.target)) }
                        @if raw { td { @if let Some(v) = x.raw { (number(v)) } } }
                        td { @if let Some(v) = x.expected { (number(v)) } @else { "–" } }
                        @if x.left_out {
                            td colspan="2" { span.muted { "left out: the recording gives it ≤ 0, no ratio" } }
                        } @else if x.length_biased {
                            td colspan="2" { span.muted { "not interpretable at this length" } }
                        } @else {
                            td { @if let Some(v) = x.ratio { (format!("{v:.3}")) } }
                            td { @if let Some(z) = x.z {
                                (format!("{z:+.1}"))
                                @if z.abs() > 3.0 { " " span.flag { "beyond 3" } }
                            } }
                        }
                        td { (x.measure.unit()) }
                    }
                }
            }
        }
        p.hint {
            "Both sides are the record as the fit saw it: the same length, protocol"
            @if r.protocol.removal() == Detrend::Line { ", least-squares line" }
            @if r.lab_filter.is_some() { " and lab low-pass" }
            ". z is the difference over the SD given with the target or, for a recording, over how much one such trial's measure scatters under the fitted model (simulated trials of the same length); |z| ≤ 2 is what chance gives."
            @if raw { " The raw column keeps the drift the fit leaves out, for comparison with other tools." }
            @let biased = length_biased_names(r);
            @if !biased.is_empty() {
                " " (biased) ": not interpretable at this length — even a true model's trial of this length lies far from its expectation on these (or comes out ≤ 0 often), so their difference says nothing of the fit (docs/methods.md, the length Monte Carlo)."
            }
            @if r.residuals.iter().any(|x| x.left_out) {
                " A measure the recording gives as ≤ 0 is left out: shown, not compared."
            }
        }
    }
}

/// The measures whose residuals a true model's trials of this length bias,
/// joined for a sentence ("DL, TC"); empty when none.
fn length_biased_names(r: &FitReport) -> String {
    r.residuals
        .iter()
        .filter(|x| x.length_biased && !x.left_out)
        .map(|x| x.measure.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The 2-D panel of the recording(s), as balance labs tabulate it.
fn planar_table(p: &crate::measures::PlanarMeasures) -> Markup {
    let rows = [
        ("95 % prediction-ellipse area", p.ellipse_area_95_mm2, "mm²"),
        ("Resultant mean velocity", p.mean_velocity_mm_s, "mm/s"),
        ("Path length", p.path_length_mm, "mm"),
        ("RMS, anterior–posterior", p.rms_ap_mm, "mm"),
        ("RMS, medio-lateral", p.rms_ml_mm, "mm"),
        ("Range, anterior–posterior", p.range_ap_mm, "mm"),
        ("Range, medio-lateral", p.range_ml_mm, "mm"),
        ("Mean frequency", p.mean_frequency_hz, "Hz"),
    ];
    html! {
        table #planar-measures {
            thead { tr { th { "Measure" } th { "Value" } th { "Units" } } }
            tbody {
                @for (name, value, units) in rows {
                    tr { td { (name) } td { (format!("{value:.4}")) } td { (units) } }
                }
            }
        }
        p.hint { "The whole record at the file's rate, mean removed, as the Human Balance Evaluation Database's authors compute them (Santos & Duarte 2016); descriptive, not fitted." }
    }
}

/// A parameter's 95 % interval as the table shows it.
fn interval(r: &FitReport, p: ParamName) -> Option<String> {
    if let Some(c) = &r.confidence {
        return c.params.get(&p).map(|i| {
            let (lo, hi, source) = i.to_read();
            let end = |v: Option<f64>, none: &str| v.map_or(none.into(), |v| format!("{v:.4}"));
            match source {
                // The profile likelihood's, where the Fisher interval is not to be read.
                IntervalSource::Profile => format!(
                    "{} – {} (profile){}",
                    end(lo, "no lower end"),
                    end(hi, "no upper end"),
                    if lo.is_some() && hi.is_some() {
                        ""
                    } else {
                        ": not determined"
                    }
                ),
                IntervalSource::Fisher => format!("{:.4} – {}", i.lo, end(hi, "unbounded")),
            }
        });
    }
    let s = r.uncertainty.as_ref()?.params.get(&p)?;
    Some(format!(
        "{:.4} – {:.4}",
        s.mean - 1.96 * s.sd,
        s.mean + 1.96 * s.sd
    ))
}

fn parameter_table(r: &FitReport) -> Markup {
    let poorly = |p: ParamName| {
        r.confidence
            .as_ref()
            .and_then(|c| c.params.get(&p))
            .is_some_and(|i| i.poorly_determined)
    };
    html! {
        table #parameters {
            thead { tr {
                th { "parameter" } th { "estimate" } th { "95 % interval (within-trial)" }
                @if r.repeat_spread.is_some() { th { "repeat band (95 %)" } }
                th { "unit" } th { "" }
            } }
            tbody {
                // τ₂ only where the fit has one: the paper's model has none.
                @for p in ParamName::ALL.into_iter().filter(|p| *p != ParamName::Tau2 || r.free.contains(p) || r.params.tau2 > 0.0) {
                    @let free = r.free.contains(&p);
                    tr {
                        td { (p.as_str()) }
                        td { (format!("{:.4}", r.params.get(p))) }
                        td { @if let Some(text) = interval(r, p) { (text) } @else if free { "–" } @else { "fixed" } }
                        @if let Some(spread) = &r.repeat_spread {
                            td { @if let (Some(f), Some([lo, hi])) = (spread.band_factor_95(p), spread.band_95(p, r.params.get(p))) {
                                (format!("×/÷ {f:.2} ({lo:.4} – {hi:.4})"))
                            } }
                        }
                        td { (p.unit()) }
                        td { @if poorly(p) { span.flag { "poorly determined" } } }
                    }
                }
            }
        }
        p { (format!("K_P/(m g h) = {:.3}, K_D/(m g h) = {:.3} s (gains normalised to the body).", r.kp_over_mgh, r.kd_over_mgh)) }
        @if let Some(spread) = &r.repeat_spread {
            p.hint { "The 95 % interval says what this recording determines; a repeated trial of this person in this condition falls within the repeat band in 95 % of cases (×/÷ exp(1.96·s_w), s_w the within-subject SD of the log estimates: " (spread.source) "). Compare another trial with the band, not with the interval." }
        }
        @if let Some(c) = r.ki_comparison {
            p { (format!("K_I free against K_I held at {:.2}: 2ΔL = {:.1}, χ²₁ p = {:.2e} ({}).", c.fixed_ki, c.two_delta_log_likelihood, c.p_value,
                if c.p_value < 0.05 { crate::fit::KI_REJECTED } else { crate::fit::KI_NOT_DISTINGUISHED })) }
        }
        @if let Some(t) = r.tau2_test {
            p { (format!("A second noise pole (τ₂ free) against none (τ₂ = 0): 2ΔL = {:.1}, p = {:.2e} (half χ²₁, approximate); {}.", t.two_delta_log_likelihood, t.p_value,
                if t.kept { "the parameters above include it" } else { "τ₂ ran to a bound and is left out: the parameters above are the single-pole fit's" })) }
        }
    }
}

/// The parameters the trial table shows: the physiology a trial determines.
const TRIAL_TABLE_PARAMS: [ParamName; 4] = [
    ParamName::Kp,
    ParamName::Kd,
    ParamName::Delay,
    ParamName::Kn,
];

/// The joint estimate beside each trial's own fit (spec §11: several trials
/// of one condition share the parameters): estimates with their 95 %
/// intervals and each fit's verdict.
fn trial_table(r: &FitReport) -> Markup {
    let cell = |p: ControlParams, c: Option<&Confidence>, name: ParamName| {
        let interval = c.and_then(|c| c.params.get(&name)).map(|i| i.text());
        html! {
            td { (format!("{:.3}", p.get(name))) @if let Some(i) = interval { br; small { (i) } } }
        }
    };
    html! {
        table #trials {
            thead { tr {
                th { "fit" }
                @for p in TRIAL_TABLE_PARAMS { th { (p.as_str()) " (" (p.unit()) ")" } }
                th { "quality" }
            } }
            tbody {
                tr {
                    td { strong { (format!("joint ({} trials)", r.trials.len())) } }
                    @for p in TRIAL_TABLE_PARAMS { (cell(r.params, r.confidence.as_ref(), p)) }
                    td { span class=(verdict_class(r.quality)) { (verdict_word(r.quality)) } }
                }
                @for t in &r.trials {
                    tr {
                        td { (t.trial) @if !t.converged { " " span.flag { "not converged" } } }
                        @for p in TRIAL_TABLE_PARAMS { (cell(t.params, t.confidence.as_ref(), p)) }
                        td { span class=(verdict_class(t.goodness_of_fit.verdict)) { (verdict_word(t.goodness_of_fit.verdict)) } }
                    }
                }
            }
        }
        p.hint { "The joint estimate is one set of parameters for all the trials; each trial's own fit, with its within-trial interval, says how far one trial alone would place them. Trials that differ by more than the repeat band above are more than one person's trial-to-trial variation." }
    }
}

/// Each trial after the first: its COP trace and its periodogram against
/// the joint model (the first trial's are under Figures).
fn trial_figures(input: ReportInput<'_>) -> Result<Vec<(String, String, String)>, FigureError> {
    let r = &input.report.report;
    let mut out = Vec::new();
    if r.trials.is_empty() {
        return Ok(out);
    }
    for (i, t) in input.trials.iter().enumerate().skip(1) {
        out.push((
            format!("figure-cop-{}", i + 1),
            format!("COP trace of {} ({}).", t.name, t.axis.words()),
            figures::cop_trace(&t.name, t.axis, &t.cop_mm, t.rate_hz)?,
        ));
        if let (Some(s), Some(band)) = (r.spectra.get(i), r.band_hz) {
            out.push((
                format!("figure-spectrum-{}", i + 1),
                format!(
                    "Tapered periodogram of {} and the joint model on it; the fit used {}–{} Hz (above it, to the Nyquist frequency, the lines in quarter-octave bins and the model's S(f) dashed).",
                    s.trial, band[0], band[1]
                ),
                figures::spectrum(&in_band(s), beyond_band(s).as_ref(), band, None)?,
            ));
        }
    }
    Ok(out)
}

/// A trial's spectrum on the fitted band, for the figure.
fn in_band(s: &TrialSpectrum) -> figures::SpectrumSeries<'_> {
    figures::SpectrumSeries {
        freqs_hz: &s.freqs_hz,
        periodogram: &s.periodogram_mm2_per_hz,
        model: &s.model_mm2_per_hz,
    }
}

/// A trial's bins above the fitted band, for the figure.
fn beyond_band(s: &TrialSpectrum) -> Option<figures::SpectrumSeries<'_>> {
    s.beyond_band.as_ref().map(|b| figures::SpectrumSeries {
        freqs_hz: &b.freqs_hz,
        periodogram: &b.periodogram_mm2_per_hz,
        model: &b.model_mm2_per_hz,
    })
}

/// What each estimated parameter's value means, and the condition's
/// caveats, in plain words.
fn plain_words(r: &FitReport, person: Option<&ReferenceQuery>) -> Markup {
    html! {
        dl.words {
            @for p in ParamName::ALL.iter().filter(|p| r.free.contains(p)) {
                dt { (p.as_str()) } dd { (parameter_meaning(*p)) }
            }
        }
        @for caveat in condition_caveats(person) {
            p.caveat { (caveat) }
        }
    }
}

/// The percentile and z-score of each placed quantity, with its group,
/// or what to give for them.
fn norms_section(n: Option<&Standing>) -> Markup {
    html! {
        @match n {
            None => p.hint { "Give the subject's age, and the trial's vision and surface (options age, vision, surface; sex optional), to see where this person stands against the reference of the public Human Balance Evaluation Database (docs/norms.md)." },
            Some(n) => {
                p { "Group: " (n.group) " — reference " (n.table) ", " (n.source) "." }
                @if !n.entries.is_empty() {
                    table #norms {
                        thead { tr {
                            th { "quantity" } th { "this subject" } th { "P5" } th { "P50" } th { "P95" }
                            th { "percentile" } th { "z" } th { "n subjects" } th { "reference group" }
                        } }
                        tbody {
                            @for e in &n.entries {
                                tr {
                                    td { (e.quantity.label()) }
                                    td { (format!("{:.4}", e.value)) }
                                    td { (format!("{:.4}", e.p5)) }
                                    td { (format!("{:.4}", e.p50)) }
                                    td { (format!("{:.4}", e.p95)) }
                                    td { (format!("{:.0}", e.percentile))
                                        @if !(5.0..=95.0).contains(&e.percentile) { " " span.flag { "outside P5–P95" } } }
                                    td { (format!("{:+.2}", e.z)) }
                                    td { (e.n_subjects) }
                                    td { @if e.group == n.group { "as above" } @else { (e.group) } }
                                }
                            }
                        }
                    }
                    p.hint { "Percentiles are predictive: of a new subject's value from as many trials as this one, in the group (log scale for skewed quantities). Measures: " (n.entries.iter().find(|e| !e.quantity.is_parameter()).map_or("", |e| e.basis.as_str())) " Parameters: " (n.entries.iter().find(|e| e.quantity.is_parameter()).map_or("", |e| e.basis.as_str())) }
                }
                @if !n.notes.is_empty() {
                    ul { @for note in &n.notes { li { (note) } } }
                }
            }
        }
    }
}

fn verdict_class(v: Verdict) -> &'static str {
    match v {
        Verdict::Good => "verdict-good",
        Verdict::Fair => "verdict-fair",
        Verdict::Poor => "verdict-poor",
    }
}

fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Good => "good",
        Verdict::Fair => "fair",
        Verdict::Poor => "poor",
    }
}

fn quality(r: &FitReport) -> Markup {
    html! {
        p {
            "Fit quality: " span class=(verdict_class(r.quality)) { (verdict_word(r.quality)) }
            @if let Some(g) = &r.goodness_of_fit {
                (format!(" — whitened periodogram variance {:.2} (1 ideal), {:.1} % of {} lines above 3 (5 % ideal), KS distance {:.3}.",
                    g.whitened_variance, 100.0 * g.share_above_3, g.lines, g.ks_distance))
            }
            @if r.quality == Verdict::Poor { " " span.flag { "The model explains this recording poorly: read the parameters with care." } }
        }
        @if !r.band_adequacy.is_empty() {
            p {
                "Band by band (data over model, 1 ideal, with the range a fitting model gives): "
                @for (i, b) in r.band_adequacy.iter().enumerate() {
                    @if i > 0 { "; " }
                    @if b.inside { (b.describe()) } @else { span.flag { (b.describe()) } }
                }
                "."
            }
        }
    }
}

/// (id, caption, SVG) of every figure the fit has data for.
fn figure_list(input: ReportInput<'_>) -> Result<Vec<(&'static str, String, String)>, FigureError> {
    let r = &input.report.report;
    let mut out = Vec::new();
    if let Some(t) = input.trials.first() {
        out.push((
            "figure-cop",
            format!("COP trace of {} ({}).", t.name, t.axis.words()),
            figures::cop_trace(&t.name, t.axis, &t.cop_mm, t.rate_hz)?,
        ));
    }
    if let (Some(s), Some(band)) = (r.spectra.first(), r.band_hz) {
        let model = match r.likelihood {
            Some(SpectralLikelihood::Debiased) => {
                "the fitted model's expected periodogram of the same tapered, line-removed record"
            }
            _ => "the fitted model's spectrum",
        };
        let worst = crate::fit::worst_band(&r.band_adequacy);
        let worst_text = worst.map_or(String::new(), |b| {
            format!(
                " The shaded band is the one farthest from the model: {}.",
                b.describe()
            )
        });
        let beyond_text = match (&s.beyond_band, input.trials.first()) {
            (Some(_), Some(t)) => format!(
                " Above the band, to the Nyquist frequency ({} Hz), the lines the fit did not use, averaged in quarter-octave bins, and the model's spectrum S(f) (dashed){}: where the model continues, not what it was fitted to.",
                t.rate_hz / 2.0,
                if r.lab_filter.is_some() {
                    " through the lab's low-pass"
                } else {
                    ""
                }
            ),
            _ => String::new(),
        };
        out.push(("figure-spectrum", format!("Tapered periodogram of {}{} and {model}; the fit used the band between the vertical lines ({}–{} Hz).{beyond_text}{worst_text}", s.trial,
            if r.lab_filter.is_some() { " (through the lab's low-pass on both sides)" } else { "" }, band[0], band[1]),
            figures::spectrum(
                &in_band(s),
                beyond_band(s).as_ref(),
                band,
                worst.map(|b| [b.from_hz, b.to_hz]),
            )?));
    }
    if let Some(caption) = diffusion_caption(r, input.trials.first()) {
        out.push((
            "figure-diffusion",
            caption,
            diffusion_figure(r, input.trials.first())?,
        ));
    }
    let residuals: Vec<(String, f64)> = r
        .residuals
        .iter()
        .filter(|x| !x.length_biased)
        .filter_map(|x| Some((x.measure.as_str().to_string(), x.ln_ratio?)))
        .collect();
    let biased = length_biased_names(r);
    if !residuals.is_empty() {
        let model = if r.method == Method::Spectral {
            "the fitted model's expected measures (no simulation) for this recording as the fit saw it: its length, protocol, removed line and lab low-pass, on both sides"
        } else {
            "the model's"
        };
        let without = if biased.is_empty() {
            String::new()
        } else {
            format!(" {biased} are not drawn: not interpretable at this length.")
        };
        out.push(("figure-residuals", format!("Each measure's ln(model / target), {model}: 0 is a perfect match; red bars are more than 25 % off (see z in the table for what chance gives).{without}"),
            figures::residual_bars(&residuals)?));
    }
    if let Some(n) = input
        .report
        .norms
        .as_ref()
        .filter(|n| !n.entries.is_empty())
    {
        let marks = NormMark::of_standing(n);
        out.push(("figure-norms", format!("This subject inside the P5–P95 band of {} ({}), each quantity divided by the group's median; the gains normalised by the body (K_P/mgh, K_D/mgh).", n.group, n.table),
            figures::norms(&marks)?));
    }
    if r.method == Method::Measures {
        let rows: Vec<(String, f64, f64)> = r
            .residuals
            .iter()
            .filter(|x| !x.left_out)
            .filter_map(|x| Some((x.measure.as_str().to_string(), x.target, x.expected?)))
            .collect();
        out.push(("figure-targets", "Target measures against the fitted model's, each in its own unit; points on the diagonal are matched.".into(),
            figures::targets_vs_fitted(&rows)?));
    }
    Ok(out)
}

/// The diffusion figure's caption, naming only the curves it has; none when
/// it has neither (a fit to reported measures stored without a model SDF).
fn diffusion_caption(r: &FitReport, trial: Option<&Trial>) -> Option<String> {
    let model = r.model_sdf.as_ref().is_some_and(|m| !m.sdf_mm2.is_empty());
    let what = match (trial.is_some(), model) {
        (true, true) if r.protocol.removal() == Detrend::Line => {
            "the recording's with its least-squares line removed (with its short- and long-term lines) and the fitted model's expectation for such a record"
        }
        (true, true) => {
            "the recording's (with its short- and long-term lines) and the fitted model's expectation"
        }
        (true, false) => {
            "the recording's, with its short- and long-term lines (the fitted model's expectation is not part of this result)"
        }
        (false, true) => {
            "the fitted model's expectation (the fit was to reported measures: there is no recording to draw)"
        }
        (false, false) => return None,
    };
    Some(format!("Stabilogram diffusion function: {what}."))
}

/// The SDF of the recording (if any) and the model's expected SDF, which
/// the fit computed for the same trial (a result stored without it draws
/// the recording's alone).
fn diffusion_figure(r: &FitReport, trial: Option<&Trial>) -> Result<String, FigureError> {
    let rate_hz = ANALYSIS_RATE_HZ;
    let n = trial.map_or(usize::MAX, |t| t.cop_mm.len());
    let max_lag = ((SDF_MAX_LAG_S * rate_hz) as usize).min(n / 2);
    let model = r
        .model_sdf
        .as_ref()
        .map(|m| m.sdf_mm2.as_slice())
        .filter(|m| !m.is_empty());
    let max_lag = model.map_or(max_lag, |m| max_lag.min(m.len() - 1));
    let model = model.map(|m| &m[..=max_lag]);
    let lag_s: Vec<f64> = (0..=max_lag).map(|m| m as f64 / rate_hz).collect();
    let data = trial.map(|t| {
        let mut x = t.cop_mm.clone();
        r.protocol.removal().apply(&mut x);
        sdf_fast(&x, max_lag)
    });
    let lines = data.as_ref().map_or_else(Vec::new, |d| {
        let protocol = Protocol::full_record();
        let long_end = (max_lag as f64 / rate_hz).min(protocol.sdf_long_s[1]);
        [
            (protocol.sdf_short_s[0], protocol.sdf_short_s[1]),
            (protocol.sdf_long_s[0], long_end),
        ]
        .into_iter()
        .filter(|(a, b)| b > a)
        .map(|(a, b)| {
            let (intercept, slope) = LineWeights::new(d.len(), rate_hz, a, b).apply(d);
            SdfLine {
                intercept,
                slope,
                from_s: a,
                to_s: b,
            }
        })
        .collect()
    });
    figures::diffusion(&lag_s, data.as_deref(), model, &lines)
}
