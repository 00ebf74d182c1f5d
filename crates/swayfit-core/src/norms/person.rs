//! One person's session (`batch --session-dir`, docs/norms.md "A person's
//! page"): per condition the trials with their quality, the means of the
//! trials that enter them (the rule of [`POOR_TRIAL_RULE`], the one
//! comparisons use), where those means stand among people of the person's
//! age and sex, and the quotients between conditions (Romberg, foam / firm)
//! against both the repeat spread and the reference subjects' quotients.

use super::change::{log_mean, usable, within_sd};
use super::quotient::ConditionKey;
use super::{
    AgeGroup, ConditionQuotient, NormsTable, Offered, OfferedParameters, Quantity,
    QuotientPlacement, ReferenceQuery, Sex, Standing, Surface, TrialEstimates, Vision,
};
use crate::fit::{UNBOUNDED_SPAN, Verdict, Z_95};
use serde::Serialize;

/// Most fits one person's page over stored fits may name: a session is a
/// dozen trials, and each trial is drawn in its condition's figures.
pub const MAX_SESSION_FITS: usize = 100;

/// How a condition's trials enter its means, as the page states it.
pub const POOR_TRIAL_RULE: &str = "A trial the model describes poorly (quality: poor) is shown apart and left out of its condition's means whenever the condition has a trial that is not poor; a condition whose trials are all poor keeps them, marked, since nothing better describes it.";

/// The quantities a person's page reads: the referenced ones and K_N (whose
/// quotients cancel the body; K_I is not determined by spontaneous sway).
pub const PERSON_QUANTITIES: [Quantity; 7] = [
    Quantity::EllipseArea95Mm2,
    Quantity::MeanVelocityMmS,
    Quantity::MeanFrequencyHz,
    Quantity::KpOverMgh,
    Quantity::KdOverMghS,
    Quantity::DelayS,
    Quantity::Kn,
];

/// The four conditions in the order they are read.
pub const CONDITIONS: [ConditionKey; 4] = {
    use super::{Surface::*, Vision::*};
    [(Open, Firm), (Closed, Firm), (Open, Foam), (Closed, Foam)]
};

/// One trial of a condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"name": "S01/EO1.txt", "quality": "good", "in_means": true})))]
pub struct ConditionTrial {
    pub name: String,
    pub quality: Verdict,
    /// Whether its estimates enter the condition's means.
    pub in_means: bool,
}

/// A quantity's mean over a condition's trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"quantity": "kp_over_mgh", "trials": 3, "mean": 1.84, "lo": 1.67, "hi": 2.03})))]
pub struct ConditionMean {
    pub quantity: Quantity,
    /// Trials it is the mean of.
    pub trials: usize,
    /// Geometric mean, in the quantity's unit.
    pub mean: f64,
    /// 95 % interval of the person's mean in this condition: each trial's
    /// variance of ln is max(s_w², se²) (norms/change.rs).
    pub lo: Option<f64>,
    pub hi: Option<f64>,
}

/// One condition of the person's session.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"vision": "open", "surface": "firm",
    "trials": [{"name": "S01/EO1.txt", "quality": "good", "in_means": true}], "only_poor": false,
    "means": [{"quantity": "kp_over_mgh", "trials": 1, "mean": 1.84, "lo": 1.6, "hi": 2.1}], "standing": null})))]
pub struct PersonCondition {
    pub vision: Vision,
    pub surface: Surface,
    pub trials: Vec<ConditionTrial>,
    /// Every trial of the condition is rated poor (they are used anyway).
    pub only_poor: bool,
    pub means: Vec<ConditionMean>,
    /// The means placed among people of the person's age and sex in this
    /// condition (none without an age).
    pub standing: Option<Standing>,
}

/// A quotient of two conditions' means of one quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"quotient": "foam_firm_open", "quantity": "ellipse_area_95_mm2",
    "ratio": 2.64, "numerator_trials": 3, "denominator_trials": 3, "lo": 1.8, "hi": 3.9, "repeat_threshold": 1.59,
    "exceeds_repeat_spread": true, "reference": {"percentile": 3.1, "p5": 2.32, "p50": 5.93, "p95": 15.19,
    "n_subjects": 87, "group": "young adults (18–59 y)"}})))]
pub struct PersonQuotient {
    pub quotient: ConditionQuotient,
    pub quantity: Quantity,
    pub ratio: f64,
    /// Trials in the numerator's mean.
    pub numerator_trials: usize,
    /// Trials in the denominator's mean.
    pub denominator_trials: usize,
    /// 95 % interval of the person's quotient.
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    /// The quotient beyond which (or below its inverse) two conditions of
    /// this many trials differ by more than the repeat spread, 95 %:
    /// e^(1.96·s_w·√(1/k₁ + 1/k₂)).
    pub repeat_threshold: Option<f64>,
    pub exceeds_repeat_spread: Option<bool>,
    /// Where the quotient stands among the reference subjects' own quotients.
    pub reference: Option<QuotientPlacement>,
}

/// What a person's page says.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"conditions": [], "quotients": [], "notes": []})))]
pub struct PersonSession {
    pub conditions: Vec<PersonCondition>,
    pub quotients: Vec<PersonQuotient>,
    pub notes: Vec<String>,
}

/// A trial's condition, when the subjects table gives both halves.
fn condition_of(t: &TrialEstimates) -> Option<ConditionKey> {
    t.vision.zip(t.surface)
}

/// A condition's trials, those used first.
fn condition_trials(
    trials: &[TrialEstimates],
    key: ConditionKey,
) -> (Vec<&TrialEstimates>, Vec<&TrialEstimates>) {
    let all: Vec<&TrialEstimates> = trials
        .iter()
        .filter(|t| condition_of(t) == Some(key))
        .collect();
    usable(&all)
}

/// One quantity's mean over `used`.
fn condition_mean(
    used: &[&TrialEstimates],
    q: Quantity,
    table: &NormsTable,
) -> Option<ConditionMean> {
    let (m, k, var) = log_mean(used, q, within_sd(table, q))?;
    let half = var
        .map(|v| Z_95 * v.sqrt())
        .filter(|h| *h <= UNBOUNDED_SPAN.ln());
    Some(ConditionMean {
        quantity: q,
        trials: k,
        mean: m.exp(),
        lo: half.map(|h| (m - h).exp()),
        hi: half.map(|h| (m + h).exp()),
    })
}

/// The condition's means placed among people like the person.
fn condition_standing(
    key: ConditionKey,
    used: &[&TrialEstimates],
    means: &[ConditionMean],
    who: &ReferenceQuery,
    table: &NormsTable,
) -> Option<Standing> {
    let of = |keep: fn(Quantity) -> bool| -> Vec<(Quantity, f64, usize)> {
        means
            .iter()
            .filter(|m| keep(m.quantity) && Quantity::REFERENCED.contains(&m.quantity))
            .map(|m| (m.quantity, m.mean, m.trials))
            .collect()
    };
    who.age?;
    let first = used.first()?;
    let query = ReferenceQuery {
        vision: Some(key.0),
        surface: Some(key.1),
        ..*who
    };
    table.standing_of(
        &query,
        &Offered {
            measures: of(|q| !q.is_parameter()),
            parameters: Some(OfferedParameters {
                values: of(Quantity::is_parameter),
                axis: first.axis,
                method: first.method,
            })
            .filter(|p| !p.values.is_empty()),
            duration_s: None,
        },
    )
}

fn person_condition(
    trials: &[TrialEstimates],
    key: ConditionKey,
    who: &ReferenceQuery,
    table: &NormsTable,
) -> Option<PersonCondition> {
    let (used, apart) = condition_trials(trials, key);
    if used.is_empty() {
        return None;
    }
    let means: Vec<ConditionMean> = PERSON_QUANTITIES
        .iter()
        .filter_map(|&q| condition_mean(&used, q, table))
        .collect();
    let line = |t: &&TrialEstimates, in_means: bool| ConditionTrial {
        name: t.name.clone(),
        quality: t.quality,
        in_means,
    };
    Some(PersonCondition {
        vision: key.0,
        surface: key.1,
        trials: used
            .iter()
            .map(|t| line(t, true))
            .chain(apart.iter().map(|t| line(t, false)))
            .collect(),
        only_poor: used.iter().all(|t| t.quality == Verdict::Poor),
        standing: condition_standing(key, &used, &means, who, table),
        means,
    })
}

/// One quantity's quotient between the conditions of `quotient`.
fn person_quotient(
    trials: &[TrialEstimates],
    quotient: ConditionQuotient,
    q: Quantity,
    age_group: Option<AgeGroup>,
    table: &NormsTable,
) -> Option<PersonQuotient> {
    let (num, den) = quotient.conditions();
    let w = within_sd(table, q);
    let (mn, kn, vn) = log_mean(&condition_trials(trials, num).0, q, w)?;
    let (md, kd, vd) = log_mean(&condition_trials(trials, den).0, q, w)?;
    let d = mn - md;
    let half = vn
        .zip(vd)
        .map(|(a, b)| Z_95 * (a + b).sqrt())
        .filter(|h| *h <= UNBOUNDED_SPAN.ln());
    let limit = w.map(|w| Z_95 * w * (1.0 / kn as f64 + 1.0 / kd as f64).sqrt());
    Some(PersonQuotient {
        quotient,
        quantity: q,
        ratio: d.exp(),
        numerator_trials: kn,
        denominator_trials: kd,
        lo: half.map(|h| (d - h).exp()),
        hi: half.map(|h| (d + h).exp()),
        repeat_threshold: limit.map(f64::exp),
        exceeds_repeat_spread: limit.map(|l| d.abs() > l),
        reference: age_group
            .and_then(|g| table.quotient(quotient, q, g))
            .and_then(|n| n.place(d.exp(), kn, kd)),
    })
}

/// The person's session from their trials' estimates; `age` and `sex` say
/// whom they are placed among.
pub fn person_session(
    trials: &[TrialEstimates],
    age: Option<f64>,
    sex: Option<Sex>,
    table: &NormsTable,
) -> PersonSession {
    let who = ReferenceQuery {
        age,
        sex,
        ..ReferenceQuery::default()
    };
    let mut notes = Vec::new();
    let unplaced = trials.iter().filter(|t| condition_of(t).is_none()).count();
    if unplaced > 0 {
        notes.push(format!(
            "{unplaced} trial(s) without both vision and surface in the subjects table are in no condition"
        ));
    }
    if age.is_none() {
        notes.push("no age in the subjects table: the means and quotients are not placed among other people".into());
    }
    let conditions: Vec<PersonCondition> = CONDITIONS
        .iter()
        .filter_map(|&key| person_condition(trials, key, &who, table))
        .collect();
    let age_group = age.and_then(AgeGroup::of_age);
    let quotients = ConditionQuotient::ALL
        .iter()
        .flat_map(|&c| {
            PERSON_QUANTITIES
                .iter()
                .filter_map(move |&q| person_quotient(trials, c, q, age_group, table))
        })
        .collect();
    PersonSession {
        conditions,
        quotients,
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::Method;
    use crate::model::Body;
    use std::collections::BTreeMap;

    fn trial(name: &str, c: ConditionKey, quality: Verdict, area: f64, kp: f64) -> TrialEstimates {
        TrialEstimates {
            name: name.into(),
            vision: Some(c.0),
            surface: Some(c.1),
            quality,
            body: Body::default(),
            method: Method::Spectral,
            axis: None,
            values: BTreeMap::from([
                (Quantity::EllipseArea95Mm2, (area, None)),
                (Quantity::KpOverMgh, (kp, Some(0.05))),
            ]),
        }
    }

    const EO: ConditionKey = (Vision::Open, Surface::Firm);
    const EC: ConditionKey = (Vision::Closed, Surface::Firm);
    const FOAM: ConditionKey = (Vision::Open, Surface::Foam);

    #[test]
    fn a_poor_trial_is_shown_apart_and_left_out_of_the_means() {
        let table = NormsTable::bundled();
        let trials = [
            trial("a", EO, Verdict::Good, 100.0, 1.5),
            trial("b", EO, Verdict::Fair, 400.0, 1.5),
            trial("c", EO, Verdict::Poor, 10_000.0, 9.0),
            trial("d", EC, Verdict::Poor, 300.0, 1.6),
        ];
        let s = person_session(&trials, Some(30.0), Some(Sex::Female), table);
        let eo = &s.conditions[0];
        assert_eq!((eo.vision, eo.surface), EO);
        assert_eq!(
            eo.trials
                .iter()
                .map(|t| (t.name.as_str(), t.in_means))
                .collect::<Vec<_>>(),
            [("a", true), ("b", true), ("c", false)]
        );
        assert!(!eo.only_poor);
        let area = eo
            .means
            .iter()
            .find(|m| m.quantity == Quantity::EllipseArea95Mm2)
            .unwrap();
        // Geometric mean of 100 and 400.
        assert!((area.mean - 200.0).abs() < 1e-9);
        assert_eq!(area.trials, 2);
        // The repeat study's s_w sets the interval: 200 ×/÷ e^(1.96 s_w/√2).
        let w = table.repeat(Quantity::EllipseArea95Mm2).unwrap().within_sd;
        let half = Z_95 * w / 2f64.sqrt();
        assert!((area.hi.unwrap() - 200.0 * half.exp()).abs() < 1e-6);
        // A condition of poor trials only keeps them, marked.
        assert!(s.conditions[1].only_poor);
        assert!(s.conditions[1].trials[0].in_means);
        // Placed among young women of the condition.
        let standing = eo.standing.as_ref().unwrap();
        let placed = standing.get(Quantity::EllipseArea95Mm2).unwrap();
        assert_eq!(placed.trials, 2);
        assert!((placed.value - 200.0).abs() < 1e-9);
    }

    #[test]
    fn a_quotient_is_of_the_used_trials_against_the_repeat_spread_and_the_reference() {
        let table = NormsTable::bundled();
        let trials = [
            trial("a", EO, Verdict::Good, 100.0, 1.5),
            trial("b", FOAM, Verdict::Good, 800.0, 1.5),
            trial("c", FOAM, Verdict::Poor, 1.0, 1.5),
        ];
        let s = person_session(&trials, Some(30.0), None, table);
        let q = s
            .quotients
            .iter()
            .find(|q| {
                q.quotient == ConditionQuotient::FoamFirmOpen
                    && q.quantity == Quantity::EllipseArea95Mm2
            })
            .unwrap();
        assert!((q.ratio - 8.0).abs() < 1e-9);
        assert_eq!((q.numerator_trials, q.denominator_trials), (1, 1));
        let w = table.repeat(Quantity::EllipseArea95Mm2).unwrap().within_sd;
        let threshold = (Z_95 * w * 2f64.sqrt()).exp();
        assert!((q.repeat_threshold.unwrap() - threshold).abs() < 1e-9);
        assert_eq!(q.exceeds_repeat_spread, Some(8.0 > threshold));
        // The reference's young adults' foam/firm area quotients: ×8 is
        // inside their band, one trial each widening it beyond three's.
        let norm = table
            .quotient(
                ConditionQuotient::FoamFirmOpen,
                Quantity::EllipseArea95Mm2,
                AgeGroup::Young,
            )
            .unwrap();
        let r = q.reference.as_ref().unwrap();
        assert!(r.p5 < 8.0 && 8.0 < r.p95);
        assert!(r.p95 / r.p5 > norm.p95 / norm.p5);
        // No Romberg quotient without an eyes-closed condition.
        assert!(
            s.quotients
                .iter()
                .all(|q| q.quotient == ConditionQuotient::FoamFirmOpen)
        );
    }

    #[test]
    fn without_an_age_nothing_is_placed() {
        let s = person_session(
            &[trial("a", EO, Verdict::Good, 100.0, 1.5)],
            None,
            None,
            NormsTable::bundled(),
        );
        assert!(s.conditions[0].standing.is_none());
        assert!(s.notes.iter().any(|n| n.contains("no age")));
    }
}
