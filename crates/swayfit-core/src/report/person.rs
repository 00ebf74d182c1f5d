//! A person's page (`batch --session-dir`): who the subject is, the
//! conditions side by side with percentiles, the quotients between
//! conditions against the repeat spread and the reference's quotients,
//! what the values mean, and one section per condition (its trials with
//! their quality and links to their reports, the figures, the norm bands)
//! that prints on one A4 page. What it says is `norms::person_session`'s.

use super::figures::{self, CopSeries, NormMark, SpectrumSeries};
use super::page::head_styled;
use super::words::{condition_caveats, parameter_meaning};
use crate::fit::{Trial, Verdict};
use crate::measures::PlanarMeasures;
use crate::model::ParamName;
use crate::norms::{
    ConditionKey, ConditionMean, ConditionQuotient, FitResult, NormsTable, POOR_TRIAL_RULE,
    PersonCondition, PersonQuotient, PersonSession, Quantity, ReferenceQuery, SubjectRow, Surface,
    TrialEstimates, condition_words, person_session,
};
use maud::{DOCTYPE, Markup, PreEscaped, html};

/// One fitted file of the person.
#[derive(Debug, Clone, Copy)]
pub struct PersonTrial<'a> {
    pub name: &'a str,
    /// Its report, relative to the page (none: not written).
    pub report_href: Option<&'a str>,
    /// Its row of the subjects table (condition, and who).
    pub row: &'a SubjectRow,
    pub result: &'a FitResult,
    /// The recorded COP of each of the fit's trials (for the figures).
    pub recorded: &'a [Trial],
    pub planar: Option<&'a PlanarMeasures>,
}

/// The page of one person.
#[derive(Debug, Clone, Copy)]
pub struct PersonPage<'a> {
    pub subject: &'a str,
    pub label: Option<&'a str>,
    pub trials: &'a [PersonTrial<'a>],
}

/// The page's own layout: two figures a row, and a condition a printed page.
const PERSON_STYLE: &str = r#"
.figs { display: grid; grid-template-columns: 1fr 1fr; gap: 0.6em; }
.figs figure { margin: 0.3em 0; }
td.apart, tr.apart td { color: #777; }
.outside { color: #b03a1a; font-weight: 600; }
@media print { section.condition { break-before: page; } h2 { margin-top: 0.4em; } table { font-size: 9pt; } }
"#;

/// The trial estimates the session is built from, each named as its row.
fn estimates(trials: &[PersonTrial<'_>]) -> Vec<TrialEstimates> {
    trials
        .iter()
        .flat_map(|t| {
            TrialEstimates::of_fit(
                t.name,
                (t.row.vision, t.row.surface),
                &t.result.report,
                t.planar,
            )
        })
        .collect()
}

/// The first value of a field over the person's rows of the subjects table.
fn first_of<T: Copy>(
    trials: &[PersonTrial<'_>],
    of: impl Fn(&SubjectRow) -> Option<T>,
) -> Option<T> {
    trials.iter().find_map(|t| of(t.row))
}

fn number(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else if v.abs() >= 1.0 {
        format!("{v:.3}")
    } else {
        format!("{v:.4}")
    }
}

fn quality_cell(v: Verdict) -> Markup {
    let (class, word) = match v {
        Verdict::Good => ("verdict-good", "good"),
        Verdict::Fair => ("verdict-fair", "fair"),
        Verdict::Poor => ("verdict-poor", "poor"),
    };
    html! { span class=(class) { (word) } }
}

/// The person: id, age, sex, height, mass and the body the gains are scaled to.
fn person_header(page: &PersonPage<'_>) -> Markup {
    let t = page.trials;
    let body = t.first().map(|t| t.result.report.body);
    html! {
        dl.meta {
            dt { "Subject" } dd { (page.subject) }
            @if let Some(a) = first_of(t, |r| r.age) { dt { "Age" } dd { (format!("{} y", (a * 10.0).round() / 10.0)) } }
            @if let Some(s) = first_of(t, |r| r.sex) { dt { "Sex" } dd { (s.as_str()) } }
            @if let (Some(h), Some(m)) = (first_of(t, |r| r.height_m), first_of(t, |r| r.mass_kg)) {
                dt { "Height, mass" } dd { (format!("{h:.2} m, {m:.1} kg")) }
            }
            @if let Some(b) = body {
                dt { "Body" } dd { (format!("{:.1} kg above the ankles, centre of mass {:.2} m above them (K_P and K_D are divided by m g h)", b.mass_kg, b.com_height_m)) }
            }
            dt { "Trials" } dd { (t.len()) " fitted file(s)" }
            @if let Some(l) = page.label { dt { "Label" } dd { (l) } }
        }
    }
}

fn mean_of(c: &PersonCondition, q: Quantity) -> Option<&ConditionMean> {
    c.means.iter().find(|m| m.quantity == q)
}

/// A percentile, marked when outside the group's P5–P95.
fn percentile_text(p: f64) -> Markup {
    html! {
        @if !(5.0..=95.0).contains(&p) { span.outside { (format!("P{p:.0}")) } }
        @else { (format!("P{p:.0}")) }
    }
}

/// A condition's mean of `q` with its interval (and, `with_percentile`,
/// its percentile).
fn mean_cell(c: &PersonCondition, q: Quantity, with_percentile: bool) -> Markup {
    html! {
        @if let Some(m) = mean_of(c, q) {
            (number(m.mean))
            @if let (Some(lo), Some(hi)) = (m.lo, m.hi) { br; small { (number(lo)) " – " (number(hi)) } }
            @if with_percentile { @if let Some(e) = c.standing.as_ref().and_then(|s| s.get(q)) { br; small { (percentile_text(e.percentile)) } } }
        } @else { "–" }
    }
}

/// The conditions side by side: each mean, its interval and its percentile.
fn overview(s: &PersonSession) -> Markup {
    html! {
        table #conditions {
            thead { tr { th { "quantity" } @for c in &s.conditions { th { (condition_words(Some(c.vision), Some(c.surface))) } } } }
            tbody {
                @for q in crate::norms::PERSON_QUANTITIES {
                    @if s.conditions.iter().any(|c| mean_of(c, q).is_some()) {
                        tr { td { (q.label()) } @for c in &s.conditions { td { (mean_cell(c, q, true)) } } }
                    }
                }
            }
        }
        p.hint { "Geometric means of the trials used, with 95 % intervals from the repeat spread and each trial's own interval (whichever is wider), and the percentile among people of the subject's age (and sex where the reference has it) in that condition. Red: outside the group's P5–P95." }
    }
}

/// A quotient's cell: its value and interval, against the repeat spread,
/// and among the reference's quotients.
fn quotient_cell(q: Option<&PersonQuotient>) -> Markup {
    html! {
        @if let Some(q) = q {
            (format!("{:.3}", q.ratio))
            @if let (Some(lo), Some(hi)) = (q.lo, q.hi) { br; small { (format!("{lo:.3} – {hi:.3}")) } }
            br; small { @match (q.repeat_threshold, q.exceeds_repeat_spread) {
                (Some(t), Some(true)) => { span.flag { "beyond" } (format!(" ×/÷ {t:.3}")) }
                (Some(t), _) => { (format!("within ×/÷ {t:.3}")) }
                _ => "no repeat study",
            } }
            @if let Some(r) = &q.reference {
                br; small { (percentile_text(r.percentile)) (format!(" of {:.3} – {:.3}", r.p5, r.p95)) }
            }
        } @else { "–" }
    }
}

/// The quotients between conditions, against both yardsticks: a row per
/// quantity, a column per quotient.
fn quotients(s: &PersonSession, table: &NormsTable) -> Markup {
    let present: Vec<ConditionQuotient> = ConditionQuotient::ALL
        .into_iter()
        .filter(|c| s.quotients.iter().any(|q| q.quotient == *c))
        .collect();
    let find = |c: ConditionQuotient, quantity: Quantity| {
        s.quotients
            .iter()
            .find(|q| q.quotient == c && q.quantity == quantity)
    };
    html! {
        @if present.is_empty() {
            p.muted { "No two conditions of a quotient (eyes closed / open, foam / firm) were recorded." }
        } @else {
            table #quotients {
                thead { tr { th { "quantity" } @for c in &present { th { (c.words()) } } } }
                tbody {
                    @for quantity in crate::norms::PERSON_QUANTITIES {
                        @if present.iter().any(|c| find(*c, quantity).is_some()) {
                            tr { td { (quantity.label()) } @for c in &present { td { (quotient_cell(find(*c, quantity))) } } }
                        }
                    }
                }
            }
            p.hint { "Each cell: the quotient with its 95 % interval; whether it goes beyond the repeat spread (the quotient two conditions of one person reach in only 5 % of cases when they do not differ, for these numbers of trials: " (table.id()) ", repeat study); and its percentile among the reference's people of the subject's age group, each their own quotient (the database authors' area, velocity and frequency; swayfit's fits of the young for the parameters; none for K_N), with their P5–P95 for a quotient of as many trials." }
        }
    }
}

/// What the parameters mean, and the caveats of the conditions recorded.
fn meanings(s: &PersonSession) -> Markup {
    let caveats = in_first_order(s.conditions.iter().flat_map(|c| {
        condition_caveats(Some(&ReferenceQuery {
            vision: Some(c.vision),
            surface: Some(c.surface),
            ..ReferenceQuery::default()
        }))
    }));
    html! {
        dl.words {
            @for p in [ParamName::Kp, ParamName::Kd, ParamName::Delay, ParamName::Kn] {
                dt { (p.as_str()) } dd { (parameter_meaning(p)) }
            }
        }
        @for c in caveats { p.caveat { (c) } }
    }
}

/// The figures of one condition: COP traces, spectra with the models, the
/// means inside the norm bands.
fn condition_figures<'a>(
    c: &PersonCondition,
    trials: &'a [PersonTrial<'a>],
) -> Result<Vec<(String, String)>, figures::FigureError> {
    let of_condition: Vec<&'a PersonTrial<'a>> = trials
        .iter()
        .filter(|t| t.row.vision == Some(c.vision) && t.row.surface == Some(c.surface))
        .collect();
    let mut out = Vec::new();
    // A fit of one trial goes by its row's name; a joint fit's trials by theirs.
    let name_of = |t: &'a PersonTrial<'a>, i: usize, own: &'a str| -> &'a str {
        if t.recorded.len() <= 1 && i == 0 {
            t.name
        } else {
            own
        }
    };
    let traces: Vec<CopSeries<'_>> = of_condition
        .iter()
        .flat_map(|t| {
            t.recorded.iter().enumerate().map(|(i, r)| CopSeries {
                name: name_of(t, i, &r.name),
                cop_mm: &r.cop_mm,
                rate_hz: r.rate_hz,
            })
        })
        .collect();
    if let Some(axis) = of_condition
        .iter()
        .find_map(|t| t.recorded.first().map(|r| r.axis))
    {
        out.push((
            figures::cop_traces(axis, &traces)?,
            "The trials' COP, each with its mean removed.".into(),
        ));
    }
    let spectra: Vec<(&str, SpectrumSeries<'_>)> = of_condition
        .iter()
        .flat_map(|t| {
            t.result.report.spectra.iter().enumerate().map(|(i, s)| {
                (
                    name_of(t, i, &s.trial),
                    SpectrumSeries {
                        freqs_hz: &s.freqs_hz,
                        periodogram: &s.periodogram_mm2_per_hz,
                        model: &s.model_mm2_per_hz,
                    },
                )
            })
        })
        .collect();
    if !spectra.is_empty() {
        out.push((
            figures::spectra(&spectra)?,
            "Each trial's periodogram on its fitted band (quarter-octave means) and its fitted model's spectrum (dashed), in the trial's colour.".into(),
        ));
    }
    if let Some(s) = c.standing.as_ref().filter(|s| !s.entries.is_empty()) {
        let marks = NormMark::of_standing(s);
        out.push((
            figures::norms(&marks)?,
            format!("The condition's means inside the reference's P5–P95 for a mean of as many trials ({}).", s.group),
        ));
    }
    Ok(out)
}

/// A trial's line in its condition's table.
fn trial_row(
    t: &crate::norms::ConditionTrial,
    all: &[TrialEstimates],
    pages: &[PersonTrial<'_>],
) -> Markup {
    let est = all.iter().find(|e| e.name == t.name);
    let value = |q: Quantity| est.and_then(|e| e.values.get(&q)).map(|v| number(v.0));
    let href = pages
        .iter()
        .find(|p| p.name == t.name)
        .and_then(|p| p.report_href);
    html! {
        tr class=[(!t.in_means).then_some("apart")] {
            td { @match href { Some(h) => a href=(h) { (t.name) }, None => (t.name) } }
            td { (quality_cell(t.quality)) }
            @for q in [Quantity::KpOverMgh, Quantity::KdOverMghS, Quantity::DelayS, Quantity::Kn, Quantity::EllipseArea95Mm2, Quantity::MeanVelocityMmS] {
                td { (value(q).unwrap_or_else(|| "–".into())) }
            }
            td { @if t.in_means { "yes" } @else { "no: rated poor" } }
        }
    }
}

fn condition_section(
    c: &PersonCondition,
    all: &[TrialEstimates],
    pages: &[PersonTrial<'_>],
) -> Result<Markup, figures::FigureError> {
    let figs = condition_figures(c, pages)?;
    let name = condition_words(Some(c.vision), Some(c.surface));
    Ok(html! {
        section.condition id=(condition_id((c.vision, c.surface))) {
            h2 { (name) }
            @if c.only_poor { p.flag { "Every trial of this condition is rated poor: the model describes none of them well, so its means are kept but read them with care." } }
            table.trials {
                thead { tr { th { "trial" } th { "quality" } th { "K_P/mgh" } th { "K_D/mgh (s)" } th { "τ_d (s)" } th { "K_N" } th { "area (mm²)" } th { "velocity (mm/s)" } th { "in the means" } } }
                tbody { @for t in &c.trials { (trial_row(t, all, pages)) } }
            }
            @if let Some(s) = &c.standing {
                @if !s.entries.is_empty() {
                    table.standing {
                        thead { tr { th { "quantity" } th { "mean (95 %)" } th { "percentile" } th { "group P5 – P50 – P95" } th { "subjects" } } }
                        tbody { @for e in &s.entries {
                            tr {
                                td { (e.quantity.label()) }
                                td { (mean_cell(c, e.quantity, false)) }
                                td { (percentile_text(e.percentile)) }
                                td { (number(e.p5)) " – " (number(e.p50)) " – " (number(e.p95)) }
                                td { (e.n_subjects) }
                            }
                        } }
                    }
                    p.hint { "Placed among " (s.group) ", for a mean of as many trials." }
                }
                @if !s.notes.is_empty() { ul { @for n in &s.notes { li { small { (n) } } } } }
            }
            div.figs { @for (svg, caption) in &figs { figure { (PreEscaped(svg)) figcaption { (caption) } } } }
        }
    })
}

fn condition_id((v, s): ConditionKey) -> String {
    format!(
        "condition-{}-{}",
        v.as_str(),
        match s {
            Surface::Firm => "firm",
            Surface::Foam => "foam",
        }
    )
}

/// The distinct values of a field over the person's rows.
fn distinct<T: PartialEq + Copy>(
    trials: &[PersonTrial<'_>],
    of: impl Fn(&SubjectRow) -> Option<T>,
) -> Vec<T> {
    in_first_order(trials.iter().filter_map(|t| of(t.row)))
}

/// Each value once, in the order first met.
fn in_first_order<T: PartialEq>(values: impl IntoIterator<Item = T>) -> Vec<T> {
    values.into_iter().fold(Vec::new(), |mut v, x| {
        if !v.contains(&x) {
            v.push(x);
        }
        v
    })
}

/// What the page says, from its trials: the session of their estimates,
/// placed by the first age and sex given (a note when they differ).
pub fn person_session_of(page: &PersonPage<'_>, table: &NormsTable) -> PersonSession {
    let all = estimates(page.trials);
    let mut s = person_session(
        &all,
        first_of(page.trials, |r| r.age),
        first_of(page.trials, |r| r.sex),
        table,
    );
    let sexes = distinct(page.trials, |r| r.sex);
    if sexes.len() > 1 {
        s.notes.push(format!(
            "the trials give different sexes ({}): the first is used; a person's page is of one person's trials",
            sexes.iter().map(|x| x.as_str()).collect::<Vec<_>>().join(", ")
        ));
    }
    let ages = distinct(page.trials, |r| r.age.map(f64::to_bits));
    if ages.len() > 1 {
        s.notes.push(format!(
            "the trials give {} different ages: the first ({} y) is used",
            ages.len(),
            first_of(page.trials, |r| r.age).unwrap_or_default()
        ));
    }
    s
}

/// The person's page.
pub fn render_person(
    page: &PersonPage<'_>,
    table: &NormsTable,
) -> Result<String, figures::FigureError> {
    let all = estimates(page.trials);
    let s = person_session_of(page, table);
    let sections = s
        .conditions
        .iter()
        .map(|c| condition_section(c, &all, page.trials))
        .collect::<Result<Vec<_>, _>>()?;
    let html = html! {
        (DOCTYPE)
        html lang="en" {
            (head_styled(&format!("swayfit session: {}", page.subject), PERSON_STYLE))
            body {
                h1 { "Session of subject " (page.subject) }
                (person_header(page))
                h2 { "Conditions side by side" }
                (overview(&s))
                h2 { "Differences between conditions" }
                (quotients(&s, table))
                h2 { "What the values mean" }
                (meanings(&s))
                h2 { "Which trials count" }
                p { (POOR_TRIAL_RULE) }
                @if !s.notes.is_empty() { ul { @for n in &s.notes { li { (n) } } } }
                @for sec in sections { (sec) }
                p { small { "swayfit " (env!("CARGO_PKG_VERSION")) "; norms " (table.id()) "." } }
            }
        }
    };
    Ok(html.into_string())
}
