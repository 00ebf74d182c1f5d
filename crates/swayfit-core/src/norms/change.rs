//! Two visits of one person (`swayfit compare`, `POST /v1/comparisons`,
//! `swayfit.compare`): per condition and quantity, the change between the
//! visits' geometric means as a ratio (second / first) with its 95 %
//! interval, and whether it exceeds the minimal detectable change of the
//! repeat study (docs/compare.md).
//!
//! Why both: the interval says how well these trials determine the change;
//! the minimal detectable change (MDC) says how far two sets of this many
//! trials of an unchanged person would fall apart 95 % of the time. Each
//! trial's variance of ln is the repeat study's within-subject variance
//! s_w², which already holds a typical trial's estimation noise, or the
//! trial's own within-trial se² where that is larger (a trial that
//! determines the quantity less well than the study's did).

use super::{NormsTable, Quantity, Scale, Surface, Vision};
use crate::fit::{FitReport, Method, UNBOUNDED_SPAN, Verdict, Z_95};
use crate::measures::PlanarMeasures;
use crate::model::Body;
use crate::recording::Axis;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Most trials one visit of a comparison may hold (each a fit).
pub const MAX_VISIT_TRIALS: usize = 1000;

/// One trial's estimates, as a comparison reads them.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialEstimates {
    /// The file or fit (and trial) it comes from.
    pub name: String,
    pub vision: Option<Vision>,
    pub surface: Option<Surface>,
    /// The fit's verdict on the model's agreement with this trial.
    pub quality: Verdict,
    /// The body the gains are scaled to.
    pub body: Body,
    pub method: Method,
    /// The axis fitted (none: reported measures).
    pub axis: Option<Axis>,
    /// Per quantity: the value in its unit and, for an estimated parameter,
    /// the within-trial SE of its ln (spec §11, the Fisher interval's).
    pub values: BTreeMap<Quantity, (f64, Option<f64>)>,
}

impl TrialEstimates {
    /// The trials of one fit: the fit itself, or each trial's own fit when
    /// several were fitted jointly (a joint estimate is one value of several
    /// trials, and the repeat spread is per trial). Only free parameters are
    /// estimates; a fixed one is not compared.
    pub fn of_fit(
        name: &str,
        condition: (Option<Vision>, Option<Surface>),
        report: &FitReport,
        planar: Option<&PlanarMeasures>,
    ) -> Vec<TrialEstimates> {
        let base = |name: String, quality: Verdict| TrialEstimates {
            name,
            vision: condition.0,
            surface: condition.1,
            quality,
            body: report.body,
            method: report.method,
            axis: report.axis,
            values: BTreeMap::new(),
        };
        // K_P/mgh per K_P: the body's scale, the same for every trial of the fit.
        let per_kp = report.kp_over_mgh / report.params.kp;
        let per_kd = report.kd_over_mgh / report.params.kd;
        let scaled = |q: Quantity, v: f64| match q {
            Quantity::KpOverMgh => v * per_kp,
            Quantity::KdOverMghS => v * per_kd,
            _ => v,
        };
        let free_values = |params: &crate::model::ControlParams,
                           confidence: Option<&crate::fit::Confidence>| {
            Quantity::ALL
                .iter()
                .filter_map(|&q| {
                    let p = q.parameter()?;
                    report.free.contains(&p).then(|| {
                        let se = confidence
                            .and_then(|c| c.params.get(&p))
                            .map(|i| i.se_log)
                            .filter(|s| s.is_finite());
                        (q, (scaled(q, params.get(p)), se))
                    })
                })
                .collect::<BTreeMap<_, _>>()
        };
        if report.trials.len() > 1 {
            return report
                .trials
                .iter()
                .map(|t| TrialEstimates {
                    values: free_values(&t.params, t.confidence.as_ref()),
                    ..base(format!("{name} ({})", t.trial), t.goodness_of_fit.verdict)
                })
                .collect();
        }
        let mut values = free_values(&report.params, report.confidence.as_ref());
        if let Some(p) = planar {
            values.insert(Quantity::EllipseArea95Mm2, (p.ellipse_area_95_mm2, None));
            values.insert(Quantity::MeanVelocityMmS, (p.mean_velocity_mm_s, None));
            values.insert(Quantity::MeanFrequencyHz, (p.mean_frequency_hz, None));
        }
        vec![TrialEstimates {
            values,
            ..base(name.to_string(), report.quality)
        }]
    }
}

/// One visit's mean of a quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"mean": 1.62, "trials": 3})))]
pub struct VisitMean {
    /// Geometric mean over the visit's trials, in the quantity's unit.
    pub mean: f64,
    pub trials: usize,
}

/// The change of one quantity in one condition between the two visits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({
    "vision": "open", "surface": "firm", "quantity": "kp_over_mgh",
    "first": {"mean": 1.62, "trials": 3}, "second": {"mean": 1.85, "trials": 3},
    "ratio": 1.142, "lo": 1.03, "hi": 1.266, "mdc_ratio": 1.113, "exceeds_mdc": true})))]
pub struct Change {
    /// The condition (absent: not said for these trials).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vision: Option<Vision>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<Surface>,
    pub quantity: Quantity,
    pub first: VisitMean,
    pub second: VisitMean,
    /// Second visit's mean / first's.
    pub ratio: f64,
    /// 95 % interval of the ratio (none when neither a repeat study nor the
    /// trials give the quantity a variance, or when it is wider than ×/÷
    /// 1000: the trials do not determine the change).
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    /// The minimal detectable change for these numbers of trials, 95 %, as a
    /// ratio: exp(1.96·s_w·√(1/n₁ + 1/n₂)); a change beyond it either way
    /// (above it or below its inverse) exceeds what repeats of an unchanged
    /// person give (none without a repeat study of the quantity).
    pub mdc_ratio: Option<f64>,
    pub exceeds_mdc: Option<bool>,
}

/// A visit as the comparison saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"label": "first", "trials": ["S01/EO1.txt"], "left_out": []})))]
pub struct VisitTrials {
    /// The name the visit goes by (its folder, or "first" and "second").
    pub label: String,
    /// The trials whose estimates were compared.
    pub trials: Vec<String>,
    /// Trials rated poor and left out of the means (their condition had a
    /// trial that was not).
    pub left_out: Vec<String>,
}

/// Two visits of one person compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({
    "first": {"label": "first", "trials": ["a"], "left_out": []},
    "second": {"label": "second", "trials": ["b"], "left_out": []},
    "changes": [], "notes": [], "repeat_study": "norms table bds-v1"})))]
pub struct VisitComparison {
    pub first: VisitTrials,
    pub second: VisitTrials,
    /// Per condition present in both visits, per quantity both estimate.
    pub changes: Vec<Change>,
    /// What the comparison cannot say, and what it left out.
    pub notes: Vec<String>,
    /// Where the repeat spread and the MDC come from.
    pub repeat_study: String,
}

/// A condition: vision and surface, either unsaid.
type ConditionKey = (Option<Vision>, Option<Surface>);

fn condition_key(t: &TrialEstimates) -> ConditionKey {
    (t.vision, t.surface)
}

/// A condition in words.
pub fn condition_words(vision: Option<Vision>, surface: Option<Surface>) -> String {
    match (vision, surface) {
        (None, None) => "condition not stated".to_string(),
        (v, s) => format!(
            "eyes {}, {}",
            v.map_or("not stated", |v| v.as_str()),
            s.map_or("surface not stated", |s| s.as_str())
        ),
    }
}

/// A visit's trials in one condition.
fn in_condition(trials: &[TrialEstimates], key: ConditionKey) -> Vec<&TrialEstimates> {
    trials.iter().filter(|t| condition_key(t) == key).collect()
}

/// The trials of a visit in one condition that enter its means: a trial
/// rated poor is left out when the condition has one that is not (the
/// model does not describe it, so its estimates are not the person's).
pub(super) fn usable<'a>(
    trials: &[&'a TrialEstimates],
) -> (Vec<&'a TrialEstimates>, Vec<&'a TrialEstimates>) {
    let (poor, fine): (Vec<_>, Vec<_>) = trials.iter().partition(|t| t.quality == Verdict::Poor);
    if fine.is_empty() {
        (poor, Vec::new())
    } else {
        (fine, poor)
    }
}

/// Mean of ln and the variance of that mean, from each trial's variance
/// max(s_w², se²) (none when a trial has neither).
pub(super) fn log_mean(
    trials: &[&TrialEstimates],
    q: Quantity,
    within_sd: Option<f64>,
) -> Option<(f64, usize, Option<f64>)> {
    let mut sum = 0.0;
    let mut var_sum = Some(0.0);
    let mut n = 0usize;
    for t in trials {
        let Some(&(v, se)) = t.values.get(&q) else {
            continue;
        };
        if !(v.is_finite() && v > 0.0) {
            continue;
        }
        sum += v.ln();
        n += 1;
        let var = match (within_sd, se) {
            (Some(w), Some(s)) => Some((w * w).max(s * s)),
            (Some(w), None) => Some(w * w),
            (None, Some(s)) => Some(s * s),
            (None, None) => None,
        };
        var_sum = var_sum.zip(var).map(|(a, b)| a + b);
    }
    (n > 0).then(|| {
        let k = n as f64;
        (sum / k, n, var_sum.map(|v| v / (k * k)))
    })
}

/// The repeat study's within-subject SD of ln `q` (none without one, or
/// when the study is not on the log scale).
pub(super) fn within_sd(table: &NormsTable, q: Quantity) -> Option<f64> {
    table
        .repeat(q)
        .filter(|r| r.scale == Scale::Log)
        .map(|r| r.within_sd)
}

/// One quantity's change in one condition.
fn change_of(
    key: ConditionKey,
    q: Quantity,
    (first, second): (&[&TrialEstimates], &[&TrialEstimates]),
    table: &NormsTable,
) -> Option<Change> {
    let w = within_sd(table, q);
    let (m1, n1, v1) = log_mean(first, q, w)?;
    let (m2, n2, v2) = log_mean(second, q, w)?;
    let d = m2 - m1;
    // An interval wider than ×/÷ UNBOUNDED_SPAN has no ends worth a number
    // (K_I on a trial that does not determine it).
    let half = v1
        .zip(v2)
        .map(|(a, b)| Z_95 * (a + b).sqrt())
        .filter(|h| *h <= UNBOUNDED_SPAN.ln());
    let mdc = w.map(|w| Z_95 * w * (1.0 / n1 as f64 + 1.0 / n2 as f64).sqrt());
    Some(Change {
        vision: key.0,
        surface: key.1,
        quantity: q,
        first: VisitMean {
            mean: m1.exp(),
            trials: n1,
        },
        second: VisitMean {
            mean: m2.exp(),
            trials: n2,
        },
        ratio: d.exp(),
        lo: half.map(|h| (d - h).exp()),
        hi: half.map(|h| (d + h).exp()),
        mdc_ratio: mdc.map(f64::exp),
        exceeds_mdc: mdc.map(|m| d.abs() > m),
    })
}

/// The conditions in the order they are read (EO firm, EC firm, EO foam,
/// EC foam, then those not fully stated).
fn conditions(first: &[TrialEstimates], second: &[TrialEstimates]) -> Vec<ConditionKey> {
    let mut keys: Vec<ConditionKey> = first
        .iter()
        .chain(second)
        .map(condition_key)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    keys.sort_by_key(|&(v, s)| (s.is_none(), v.is_none(), s, v));
    keys
}

/// The distinct values of `of` over a visit's trials, in order.
fn distinct<T: PartialEq>(trials: &[TrialEstimates], of: impl Fn(&TrialEstimates) -> T) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for v in trials.iter().map(of) {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

/// What differs between the visits' fits in a way that moves estimates.
fn fit_notes(first: &[TrialEstimates], second: &[TrialEstimates], notes: &mut Vec<String>) {
    let both: Vec<TrialEstimates> = first.iter().chain(second).cloned().collect();
    if distinct(first, |t| t.body) != distinct(second, |t| t.body) {
        notes.push(
            "the visits' fits used different bodies (height and mass): K_P/mgh and K_D/mgh are each scaled to its own visit's body, K_N is not scaled".to_string(),
        );
    }
    if distinct(&both, |t| t.method).len() > 1 {
        notes.push(
            "the trials were not all fitted by one method: estimates of different methods differ by more than a person's change can; fit both visits alike".to_string(),
        );
    }
    if distinct(&both, |t| t.axis).len() > 1 {
        notes.push(
            "the trials are not all of one axis (anterior–posterior, medio-lateral): a change across axes is not a change of the person".to_string(),
        );
    }
}

/// Two visits of one person compared, per condition and quantity.
pub fn compare_visits(
    (first_label, first): (&str, &[TrialEstimates]),
    (second_label, second): (&str, &[TrialEstimates]),
    table: &NormsTable,
) -> VisitComparison {
    let mut notes = Vec::new();
    let mut changes = Vec::new();
    let mut visits = [
        VisitTrials {
            label: first_label.to_string(),
            trials: Vec::new(),
            left_out: Vec::new(),
        },
        VisitTrials {
            label: second_label.to_string(),
            trials: Vec::new(),
            left_out: Vec::new(),
        },
    ];
    for key in conditions(first, second) {
        let (a, b) = (in_condition(first, key), in_condition(second, key));
        if a.is_empty() || b.is_empty() {
            let (only, label) = if a.is_empty() {
                (&b, second_label)
            } else {
                (&a, first_label)
            };
            notes.push(format!(
                "{}: only in {label} ({} trial(s)), not compared",
                condition_words(key.0, key.1),
                only.len()
            ));
            continue;
        }
        let ((a, a_out), (b, b_out)) = (usable(&a), usable(&b));
        for (visit, (used, out)) in visits.iter_mut().zip([(&a, &a_out), (&b, &b_out)]) {
            visit.trials.extend(used.iter().map(|t| t.name.clone()));
            visit.left_out.extend(out.iter().map(|t| t.name.clone()));
        }
        if [&a, &b]
            .iter()
            .any(|ts| ts.iter().all(|t| t.quality == Verdict::Poor))
        {
            notes.push(format!(
                "{}: every trial of a visit is rated poor: the model does not describe them, and the change is of estimates it does not stand behind",
                condition_words(key.0, key.1)
            ));
        }
        changes.extend(
            Quantity::ALL
                .iter()
                .filter_map(|&q| change_of(key, q, (&a, &b), table)),
        );
    }
    let undetermined: Vec<String> = changes
        .iter()
        .filter(|c: &&Change| c.lo.is_none() && c.exceeds_mdc.is_some())
        .map(|c| {
            format!(
                "{} ({})",
                c.quantity.short_label(),
                condition_words(c.vision, c.surface)
            )
        })
        .collect();
    if !undetermined.is_empty() {
        notes.push(format!(
            "not determined by these trials, no interval: {} (the trials' own intervals span more than ×/÷ {UNBOUNDED_SPAN})",
            undetermined.join("; ")
        ));
    }
    let left_out: usize = visits.iter().map(|v| v.left_out.len()).sum();
    if left_out > 0 {
        notes.push(format!(
            "{left_out} trial(s) rated poor were left out of their condition's means (a condition keeps its poor trials only when it has no other)"
        ));
    }
    if first
        .iter()
        .chain(second)
        .any(|t| t.vision.is_none() || t.surface.is_none())
    {
        notes.push(
            "some trials do not say their vision and surface: only trials of one stated condition should be compared (give a subjects table, or vision and surface with each fit)".to_string(),
        );
    }
    fit_notes(first, second, &mut notes);
    notes.push(
        "the MDC comes from repeats within one session; visits days apart also differ by what changes from day to day, so a change beyond the MDC is needed, not sufficient, to call it real".to_string(),
    );
    let [first_visit, second_visit] = visits;
    VisitComparison {
        first: first_visit,
        second: second_visit,
        changes,
        notes,
        repeat_study: repeat_source(table),
    }
}

/// Where the repeat spread comes from.
fn repeat_source(table: &NormsTable) -> String {
    table.repeat(Quantity::KpOverMgh).map_or_else(
        || format!("norms table {} (no repeat study of the parameters)", table.id()),
        |r| {
            format!(
                "within-subject SD of repeated trials in one session ({} subjects, {} trials of the public BDS database for the parameters; norms table {}, docs/norms.md)",
                r.n_subjects,
                r.n_trials,
                table.id()
            )
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(name: &str, kp: f64, se: Option<f64>, quality: Verdict) -> TrialEstimates {
        TrialEstimates {
            name: name.to_string(),
            vision: Some(Vision::Open),
            surface: Some(Surface::Firm),
            quality,
            body: Body::default(),
            method: Method::Spectral,
            axis: None,
            values: BTreeMap::from([(Quantity::KpOverMgh, (kp, se))]),
        }
    }

    #[test]
    fn the_mdc_of_three_against_three_trials_is_the_repeat_spread_over_the_root_of_two_thirds() {
        let table = NormsTable::bundled();
        let w = table.repeat(Quantity::KpOverMgh).unwrap().within_sd;
        let first: Vec<_> = [1.5, 1.6, 1.7]
            .iter()
            .map(|&v| trial("a", v, Some(0.01), Verdict::Good))
            .collect();
        let second: Vec<_> = [1.8, 1.9, 2.0]
            .iter()
            .map(|&v| trial("b", v, Some(0.01), Verdict::Good))
            .collect();
        let c = compare_visits(("first", &first), ("second", &second), table);
        let kp = &c.changes[0];
        let gm = |x: [f64; 3]| (x.iter().map(|v: &f64| v.ln()).sum::<f64>() / 3.0).exp();
        assert!((kp.ratio - gm([1.8, 1.9, 2.0]) / gm([1.5, 1.6, 1.7])).abs() < 1e-12);
        let mdc = (Z_95 * w * (2.0f64 / 3.0).sqrt()).exp();
        assert!((kp.mdc_ratio.unwrap() - mdc).abs() < 1e-12);
        // Every se below s_w: the interval is the MDC's width around the ratio.
        assert!((kp.hi.unwrap() / kp.ratio - mdc).abs() < 1e-12);
        assert_eq!(kp.exceeds_mdc, Some(kp.ratio > mdc));
        assert!(c.notes.iter().all(|n| !n.contains("poor")));
    }

    #[test]
    fn a_trial_less_determined_than_the_repeat_study_widens_the_interval_not_the_mdc() {
        let table = NormsTable::bundled();
        let one = |se| {
            let a = [trial("a", 1.5, Some(0.01), Verdict::Good)];
            let b = [trial("b", 1.5, Some(se), Verdict::Good)];
            compare_visits(("first", &a), ("second", &b), table).changes[0].clone()
        };
        let (typical, vague) = (one(0.01), one(0.5));
        assert_eq!(typical.mdc_ratio, vague.mdc_ratio);
        let w = table.repeat(Quantity::KpOverMgh).unwrap().within_sd;
        let half = Z_95 * (w * w + 0.25f64).sqrt();
        assert!((vague.hi.unwrap().ln() - half).abs() < 1e-12);
        assert!(vague.hi > typical.hi);
        assert_eq!(vague.ratio, 1.0);
        assert_eq!(vague.exceeds_mdc, Some(false));
        let unbounded = one(10.0);
        assert_eq!((unbounded.lo, unbounded.hi), (None, None));
        assert!(unbounded.mdc_ratio.is_some());
    }

    #[test]
    fn poor_trials_leave_the_means_and_a_condition_in_one_visit_is_named() {
        let table = NormsTable::bundled();
        let mut closed = trial("ec", 3.0, None, Verdict::Good);
        closed.vision = Some(Vision::Closed);
        let first = vec![
            trial("a1", 1.5, None, Verdict::Good),
            trial("a2", 9.0, None, Verdict::Poor),
            closed,
        ];
        let second = vec![trial("b1", 1.5, None, Verdict::Fair)];
        let c = compare_visits(("first", &first), ("second", &second), table);
        assert_eq!(c.changes.len(), 1);
        assert_eq!(c.changes[0].ratio, 1.0);
        assert_eq!(c.first.left_out, vec!["a2".to_string()]);
        assert!(
            c.notes
                .iter()
                .any(|n| n.contains("eyes closed, firm: only in first"))
        );
        assert!(c.notes.iter().any(|n| n.contains("1 trial(s) rated poor")));
    }
}
