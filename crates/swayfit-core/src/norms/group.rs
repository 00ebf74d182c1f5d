//! Group effects on the model's parameters and the 2-D measures (`swayfit
//! group`, `swayfit.group`; docs/group.md): per quantity, the linear mixed
//! model of `mixed.rs` on the trials' log estimates — the effects asked
//! for (vision, surface, sex) and covariates (age), subject as a random
//! effect, each trial weighted by its own variance plus the estimated
//! within-subject repeat variance — its effects as ratios with 95 %
//! intervals, the between- and within-subject SDs and the counts used.

use super::change::TrialEstimates;
use super::mixed::{MixedRow, fit_mixed};
use super::{Quantity, Sex, Surface, Vision};
use crate::fit::Verdict;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A factor whose effect is estimated (its first level is the reference).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = "vision"))]
#[serde(rename_all = "lowercase")]
pub enum Effect {
    /// Eyes closed against open.
    Vision,
    /// Foam against firm.
    Surface,
    /// Men against women.
    Sex,
}

impl Effect {
    pub const ALL: [Effect; 3] = [Effect::Vision, Effect::Surface, Effect::Sex];

    pub fn as_str(self) -> &'static str {
        match self {
            Effect::Vision => "vision",
            Effect::Surface => "surface",
            Effect::Sex => "sex",
        }
    }

    /// "vision: closed / open".
    pub fn contrast(self) -> &'static str {
        match self {
            Effect::Vision => "vision: closed / open",
            Effect::Surface => "surface: foam / firm",
            Effect::Sex => "sex: male / female",
        }
    }

    /// The trial's level as 0 (reference) or 1; none when not said.
    fn level(self, t: &GroupTrial) -> Option<f64> {
        let one = match self {
            Effect::Vision => t.trial.vision? == Vision::Closed,
            Effect::Surface => t.trial.surface? == Surface::Foam,
            Effect::Sex => t.sex? == Sex::Male,
        };
        Some(if one { 1.0 } else { 0.0 })
    }
}

impl std::str::FromStr for Effect {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Effect::ALL
            .into_iter()
            .find(|e| e.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("effect '{s}': expected vision, surface or sex"))
    }
}

/// A covariate whose effect is estimated per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = "age"))]
#[serde(rename_all = "lowercase")]
pub enum Covariate {
    /// Age, per 10 years.
    Age,
}

impl Covariate {
    pub fn as_str(self) -> &'static str {
        "age"
    }

    /// The step one ratio is given for, in the covariate's unit.
    fn step(self) -> f64 {
        10.0
    }

    fn value(self, t: &GroupTrial) -> Option<f64> {
        t.age
    }
}

impl std::str::FromStr for Covariate {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "age" => Ok(Covariate::Age),
            _ => Err(format!("covariate '{s}': expected age")),
        }
    }
}

/// One trial of a study: whose it is and its estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupTrial {
    pub subject: String,
    pub sex: Option<Sex>,
    /// Years.
    pub age: Option<f64>,
    pub trial: TrialEstimates,
}

/// One effect on one quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"effect": "surface: foam / firm", "ratio": 2.7, "lo": 2.4, "hi": 3.0, "df": 140.0})))]
pub struct EffectEstimate {
    /// "vision: closed / open", or "age: per 10 years".
    pub effect: String,
    /// The multiplicative effect on the quantity.
    pub ratio: f64,
    /// Its 95 % interval (t with `df` degrees of freedom).
    pub lo: f64,
    pub hi: f64,
    pub df: f64,
}

/// The effects on one quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"quantity": "kn", "n_subjects": 14, "n_trials": 153,
    "reference": 950.0, "effects": [], "between_subject_sd": 0.25, "condition_sd": 0.08, "within_subject_sd": 0.12})))]
pub struct QuantityEffects {
    pub quantity: Quantity,
    pub n_subjects: usize,
    pub n_trials: usize,
    /// The geometric mean at the reference levels (eyes open, firm, women)
    /// and the covariates' means, in the quantity's unit.
    pub reference: f64,
    pub effects: Vec<EffectEstimate>,
    /// Between-subject SD of ln, estimated.
    pub between_subject_sd: f64,
    /// SD of ln between a subject's conditions beyond the effects: how much
    /// the effects differ from person to person, estimated.
    pub condition_sd: f64,
    /// Within-subject repeat SD of ln beyond each trial's own estimation
    /// noise, estimated.
    pub within_subject_sd: f64,
}

/// A study's effects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"quantities": [], "notes": []})))]
pub struct GroupEffects {
    pub quantities: Vec<QuantityEffects>,
    /// What was left out and what the numbers cannot say.
    pub notes: Vec<String>,
}

/// Why a study's effects cannot be estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GroupError {
    #[error(
        "effect {effect}: every usable trial is at one level; an effect needs trials at both (give vision, surface or sex in the subjects table)"
    )]
    OneLevel { effect: &'static str },
    #[error(
        "{subjects} subject(s) with usable trials: group effects need at least {MIN_GROUP_SUBJECTS} (each trial with a subject, and the effects' fields, in the subjects table)"
    )]
    TooFewSubjects { subjects: usize },
}

/// Most trials one study request may name (each a stored fit).
pub const MAX_GROUP_TRIALS: usize = 5000;

/// Fewest subjects a group effect is estimated from.
pub const MIN_GROUP_SUBJECTS: usize = 3;

/// The quantities the effects are estimated on (K_I left out: spontaneous
/// sway does not determine it, docs/methods.md).
const QUANTITIES: [Quantity; 7] = [
    Quantity::KpOverMgh,
    Quantity::KdOverMghS,
    Quantity::DelayS,
    Quantity::Kn,
    Quantity::EllipseArea95Mm2,
    Quantity::MeanVelocityMmS,
    Quantity::MeanFrequencyHz,
];

/// A trial's design row (intercept first), or none when a field is unsaid.
fn design(t: &GroupTrial, effects: &[Effect], covariates: &[(Covariate, f64)]) -> Option<Vec<f64>> {
    let mut x = vec![1.0];
    for e in effects {
        x.push(e.level(t)?);
    }
    for (c, mean) in covariates {
        x.push((c.value(t)? - mean) / c.step());
    }
    Some(x)
}

/// The effects of `effects` and `covariates` on each quantity over `trials`.
pub fn group_effects(
    trials: &[GroupTrial],
    effects: &[Effect],
    covariates: &[Covariate],
) -> Result<GroupEffects, GroupError> {
    let mut notes = Vec::new();
    let poor = trials
        .iter()
        .filter(|t| t.trial.quality == Verdict::Poor)
        .count();
    let fine: Vec<&GroupTrial> = trials
        .iter()
        .filter(|t| t.trial.quality != Verdict::Poor)
        .collect();
    if poor > 0 {
        notes.push(format!(
            "{poor} trial(s) rated poor left out: the model does not describe them"
        ));
    }
    let covariate_means: Vec<(Covariate, f64)> = covariates
        .iter()
        .map(|&c| {
            let v: Vec<f64> = fine.iter().filter_map(|t| c.value(t)).collect();
            (c, v.iter().sum::<f64>() / v.len().max(1) as f64)
        })
        .collect();
    let designed: Vec<(&GroupTrial, Vec<f64>)> = fine
        .iter()
        .filter_map(|t| Some((*t, design(t, effects, &covariate_means)?)))
        .collect();
    let unsaid = fine.len() - designed.len();
    if unsaid > 0 {
        notes.push(format!(
            "{unsaid} trial(s) left out: the subjects table does not give them every effect and covariate asked for"
        ));
    }
    for (k, e) in effects.iter().enumerate() {
        let ones = designed.iter().filter(|(_, x)| x[k + 1] == 1.0).count();
        if ones == 0 || ones == designed.len() {
            return Err(GroupError::OneLevel { effect: e.as_str() });
        }
    }
    let mut index: BTreeMap<&str, usize> = BTreeMap::new();
    for (t, _) in &designed {
        let n = index.len();
        index.entry(t.subject.as_str()).or_insert(n);
    }
    if index.len() < MIN_GROUP_SUBJECTS {
        return Err(GroupError::TooFewSubjects {
            subjects: index.len(),
        });
    }
    let names: Vec<String> = effects
        .iter()
        .map(|e| e.contrast().to_string())
        .chain(
            covariates
                .iter()
                .map(|c| format!("{}: per {} years", c.as_str(), c.step())),
        )
        .collect();
    let mut quantities = Vec::new();
    for q in QUANTITIES {
        let rows: Vec<MixedRow> = designed
            .iter()
            .filter_map(|(t, x)| {
                let &(v, se) = t.trial.values.get(&q)?;
                (v.is_finite() && v > 0.0).then(|| MixedRow {
                    subject: index[t.subject.as_str()],
                    x: x.clone(),
                    y: v.ln(),
                    known_var: se.map_or(0.0, |s| s * s),
                })
            })
            .collect();
        if rows.is_empty() {
            continue;
        }
        let Some(fit) = fit_mixed(&rows) else {
            notes.push(format!(
                "{q}: the trials do not determine every effect (a level or covariate without spread); left out"
            ));
            continue;
        };
        quantities.push(QuantityEffects {
            quantity: q,
            n_subjects: fit.n_subjects,
            n_trials: fit.n_trials,
            reference: fit.beta[0].exp(),
            effects: names
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let (lo, hi) = fit.interval_95(k + 1);
                    EffectEstimate {
                        effect: name.clone(),
                        ratio: fit.beta[k + 1].exp(),
                        lo: lo.exp(),
                        hi: hi.exp(),
                        df: fit.df(k + 1),
                    }
                })
                .collect(),
            between_subject_sd: fit.between_sd,
            condition_sd: fit.cell_sd,
            within_subject_sd: fit.within_sd,
        });
    }
    notes.push(format!(
        "{} subjects: the intervals are for these people's effects; a small study's between-subject SD is itself uncertain",
        index.len()
    ));
    Ok(GroupEffects { quantities, notes })
}
