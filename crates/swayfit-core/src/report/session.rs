//! The session report: one page per subject, the conditions side by side
//! (each quantity's mean over the condition's trials with its 95 %
//! interval from the repeat spread), the Romberg quotients (eyes closed /
//! open) and the foam / firm ratios, each said to exceed the repeat spread
//! or not (the repeat study in the norms table, docs/norms.md).

use super::page::head;
use crate::fit::{FitReport, Z_95};
use crate::measures::PlanarMeasures;
use crate::norms::{NormsTable, Quantity, Scale, Surface, Vision};
use maud::{DOCTYPE, Markup, html};
use serde::Serialize;

/// One fitted file of the subject.
#[derive(Debug, Clone, Copy)]
pub struct SessionTrial<'a> {
    pub file: &'a str,
    /// From the subjects table (none: left out of the comparison).
    pub vision: Option<Vision>,
    pub surface: Option<Surface>,
    pub report: &'a FitReport,
    pub planar: Option<&'a PlanarMeasures>,
}

/// A quantity's mean over a condition's trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionValue {
    pub quantity: Quantity,
    pub trials: usize,
    /// Mean on the quantity's scale, back in its units (log: geometric mean).
    pub mean: f64,
    /// 95 % interval of the mean from the repeat spread (none without one).
    pub lo: Option<f64>,
    pub hi: Option<f64>,
}

/// One condition of the session.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Condition {
    pub vision: Vision,
    pub surface: Surface,
    pub files: Vec<String>,
    pub values: Vec<ConditionValue>,
}

/// A ratio of two conditions for one quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contrast {
    /// "Romberg quotient (eyes closed / open), firm surface".
    pub name: String,
    pub quantity: Quantity,
    pub ratio: f64,
    /// The ratio beyond which a difference exceeds the repeat spread
    /// (and its inverse below), 95 %: e^(1.96·s_w·√(1/k₁ + 1/k₂)) on log scale.
    pub repeat_threshold: Option<f64>,
    pub exceeds_repeat_spread: Option<bool>,
}

/// What the session page shows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Session {
    pub conditions: Vec<Condition>,
    pub contrasts: Vec<Contrast>,
    pub notes: Vec<String>,
}

fn value_of(t: &SessionTrial<'_>, q: Quantity) -> Option<f64> {
    let r = t.report;
    let p = t.planar;
    match q {
        Quantity::EllipseArea95Mm2 => p.map(|p| p.ellipse_area_95_mm2),
        Quantity::MeanVelocityMmS => p.map(|p| p.mean_velocity_mm_s),
        Quantity::MeanFrequencyHz => p.map(|p| p.mean_frequency_hz),
        Quantity::KpOverMgh => Some(r.kp_over_mgh),
        Quantity::KdOverMghS => Some(r.kd_over_mgh),
        Quantity::DelayS => Some(r.params.delay),
        Quantity::Ki => Some(r.params.ki),
        Quantity::Kn => Some(r.params.kn),
    }
}

/// The scale and within-subject SD of `q` (log, none without a study).
fn spread(table: &NormsTable, q: Quantity) -> (Scale, Option<f64>) {
    table
        .repeat(q)
        .map_or((Scale::Log, None), |r| (r.scale, Some(r.within_sd)))
}

/// (mean on scale, trials) of `q` over a condition's trials.
fn scaled_mean(trials: &[&SessionTrial<'_>], q: Quantity, scale: Scale) -> Option<(f64, usize)> {
    let x: Vec<f64> = trials
        .iter()
        .filter_map(|t| value_of(t, q).and_then(|v| scale.to_scale(v)))
        .collect();
    (!x.is_empty()).then(|| (x.iter().sum::<f64>() / x.len() as f64, x.len()))
}

/// A condition: vision and surface.
type ConditionKey = (Vision, Surface);

/// The four conditions in the order they are read: EO firm, EC firm, EO foam, EC foam.
const CONDITIONS: [ConditionKey; 4] = [
    (Vision::Open, Surface::Firm),
    (Vision::Closed, Surface::Firm),
    (Vision::Open, Surface::Foam),
    (Vision::Closed, Surface::Foam),
];

/// The contrasts: (name, numerator, denominator).
fn contrast_pairs() -> [(&'static str, ConditionKey, ConditionKey); 4] {
    [
        (
            "Romberg quotient (eyes closed / open), firm surface",
            (Vision::Closed, Surface::Firm),
            (Vision::Open, Surface::Firm),
        ),
        (
            "Romberg quotient (eyes closed / open), foam",
            (Vision::Closed, Surface::Foam),
            (Vision::Open, Surface::Foam),
        ),
        (
            "Foam / firm, eyes open",
            (Vision::Open, Surface::Foam),
            (Vision::Open, Surface::Firm),
        ),
        (
            "Foam / firm, eyes closed",
            (Vision::Closed, Surface::Foam),
            (Vision::Closed, Surface::Firm),
        ),
    ]
}

/// The session of one subject's trials.
pub fn session(trials: &[SessionTrial<'_>], table: &NormsTable) -> Session {
    let mut notes = Vec::new();
    let unplaced = trials
        .iter()
        .filter(|t| t.vision.is_none() || t.surface.is_none())
        .count();
    if unplaced > 0 {
        notes.push(format!(
            "{unplaced} file(s) without vision and surface in the subjects table are not compared"
        ));
    }
    let in_condition = |c: ConditionKey| -> Vec<&SessionTrial<'_>> {
        trials
            .iter()
            .filter(|t| t.vision == Some(c.0) && t.surface == Some(c.1))
            .collect()
    };
    let conditions: Vec<Condition> = CONDITIONS
        .iter()
        .filter_map(|&c| {
            let ts = in_condition(c);
            (!ts.is_empty()).then(|| Condition {
                vision: c.0,
                surface: c.1,
                files: ts.iter().map(|t| t.file.to_string()).collect(),
                values: Quantity::REFERENCED
                    .iter()
                    .filter_map(|&q| {
                        let (scale, w) = spread(table, q);
                        let (m, k) = scaled_mean(&ts, q, scale)?;
                        let half = w.map(|w| Z_95 * w / (k as f64).sqrt());
                        Some(ConditionValue {
                            quantity: q,
                            trials: k,
                            mean: scale.from_scale(m),
                            lo: half.map(|h| scale.from_scale(m - h)),
                            hi: half.map(|h| scale.from_scale(m + h)),
                        })
                    })
                    .collect(),
            })
        })
        .collect();
    let mut contrasts = Vec::new();
    for (name, a, b) in contrast_pairs() {
        let (ta, tb) = (in_condition(a), in_condition(b));
        for q in Quantity::REFERENCED {
            let (scale, w) = spread(table, q);
            let (Some((ma, ka)), Some((mb, kb))) =
                (scaled_mean(&ta, q, scale), scaled_mean(&tb, q, scale))
            else {
                continue;
            };
            let (va, vb) = (scale.from_scale(ma), scale.from_scale(mb));
            let limit = w.map(|w| Z_95 * w * (1.0 / ka as f64 + 1.0 / kb as f64).sqrt());
            contrasts.push(Contrast {
                name: name.to_string(),
                quantity: q,
                ratio: va / vb,
                repeat_threshold: limit.and_then(|l| match scale {
                    Scale::Log => Some(l.exp()),
                    Scale::Linear => None,
                }),
                exceeds_repeat_spread: limit.map(|l| (ma - mb).abs() > l),
            });
        }
    }
    Session {
        conditions,
        contrasts,
        notes,
    }
}

fn condition_name(v: Vision, s: Surface) -> String {
    format!(
        "eyes {}, {}",
        v.as_str(),
        match s {
            Surface::Firm => "firm",
            Surface::Foam => "foam",
        }
    )
}

fn value_cell(v: Option<&ConditionValue>) -> Markup {
    html! {
        @match v {
            Some(v) => {
                (format!("{:.4}", v.mean))
                @if let (Some(lo), Some(hi)) = (v.lo, v.hi) { br; small { (format!("{lo:.4} – {hi:.4}")) } }
                br; small { (format!("{} trial(s)", v.trials)) }
            }
            None => "–",
        }
    }
}

/// The subject's page.
pub fn render_session(
    subject: &str,
    label: Option<&str>,
    s: &Session,
    table: &NormsTable,
) -> String {
    let title = format!("Session of subject {subject}");
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            (head(&format!("swayfit session: {subject}")))
            body {
                h1 { (title) }
                @if let Some(l) = label { p { (l) } }
                h2 { "Conditions side by side" }
                table #conditions {
                    thead { tr { th { "quantity" } @for c in &s.conditions { th { (condition_name(c.vision, c.surface)) } } } }
                    tbody {
                        @for q in Quantity::REFERENCED {
                            @if s.conditions.iter().any(|c| c.values.iter().any(|v| v.quantity == q)) {
                                tr {
                                    td { (q.label()) }
                                    @for c in &s.conditions { td { (value_cell(c.values.iter().find(|v| v.quantity == q))) } }
                                }
                            }
                        }
                    }
                }
                p.hint { "Means over the condition's trials (geometric for quantities on the log scale), with 95 % intervals from the within-subject spread of repeated trials (" (table.id()) ", repeat study)." }
                h2 { "Differences between conditions" }
                table #contrasts {
                    thead { tr { th { "comparison" } th { "quantity" } th { "ratio" } th { "repeat spread (95 %)" } th { "" } } }
                    tbody {
                        @for c in &s.contrasts {
                            tr {
                                td { (c.name) }
                                td { (c.quantity.label()) }
                                td { (format!("{:.3}", c.ratio)) }
                                td { @if let Some(t) = c.repeat_threshold { (format!("{:.3} – {:.3}", 1.0 / t, t)) } }
                                td { @match c.exceeds_repeat_spread {
                                    Some(true) => span.flag { "exceeds the repeat spread" },
                                    Some(false) => "within the repeat spread",
                                    None => "no repeat study",
                                } }
                            }
                        }
                    }
                }
                p.hint { "A ratio exceeds the repeat spread when the two conditions differ by more than 95 % of differences between repeated trials of one person in one condition would (for these numbers of trials)." }
                @if !s.notes.is_empty() { ul { @for n in &s.notes { li { (n) } } } }
                h2 { "Files" }
                ul { @for c in &s.conditions { li { (condition_name(c.vision, c.surface)) ": " (c.files.join(", ")) } } }
                p { small { "swayfit " (env!("CARGO_PKG_VERSION")) "." } }
            }
        }
    };
    page.into_string()
}
