//! Norms of a person's quotients between conditions: the Romberg quotient
//! (eyes closed / open) and the foam / firm ratio, per quantity, from the
//! reference subjects' own quotients (docs/norms.md, "Quotients").
//!
//! Why a norm of its own: a quotient is not the ratio of two groups'
//! medians. People who sway much with eyes open also do with eyes closed,
//! so the spread of quotients between people is far narrower than the
//! two conditions' spreads would suggest; and a quotient of few trials
//! carries both conditions' trial-to-trial noise.

use super::stats::{self, MIN_SUBJECTS, round5};
use super::{AgeGroup, Observation, Quantity, Surface, Vision};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;

/// A condition: vision and surface.
pub type ConditionKey = (Vision, Surface);

/// A quotient of one condition over another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = "romberg_firm"))]
#[serde(rename_all = "snake_case")]
pub enum ConditionQuotient {
    /// Eyes closed / open on the firm surface.
    RombergFirm,
    /// Eyes closed / open on foam.
    RombergFoam,
    /// Foam / firm with eyes open.
    FoamFirmOpen,
    /// Foam / firm with eyes closed.
    FoamFirmClosed,
}

impl ConditionQuotient {
    pub const ALL: [ConditionQuotient; 4] = [
        ConditionQuotient::RombergFirm,
        ConditionQuotient::RombergFoam,
        ConditionQuotient::FoamFirmOpen,
        ConditionQuotient::FoamFirmClosed,
    ];

    /// (numerator, denominator).
    pub fn conditions(self) -> (ConditionKey, ConditionKey) {
        use {Surface::*, Vision::*};
        match self {
            ConditionQuotient::RombergFirm => ((Closed, Firm), (Open, Firm)),
            ConditionQuotient::RombergFoam => ((Closed, Foam), (Open, Foam)),
            ConditionQuotient::FoamFirmOpen => ((Open, Foam), (Open, Firm)),
            ConditionQuotient::FoamFirmClosed => ((Closed, Foam), (Closed, Firm)),
        }
    }

    /// What it is, in words.
    pub fn words(self) -> &'static str {
        match self {
            ConditionQuotient::RombergFirm => "Romberg quotient (eyes closed / open), firm surface",
            ConditionQuotient::RombergFoam => "Romberg quotient (eyes closed / open), foam",
            ConditionQuotient::FoamFirmOpen => "Foam / firm, eyes open",
            ConditionQuotient::FoamFirmClosed => "Foam / firm, eyes closed",
        }
    }
}

/// The distribution of one quotient of one quantity among the reference
/// subjects of one age group (both sexes), on the log scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuotientNorm {
    pub quotient: ConditionQuotient,
    pub quantity: Quantity,
    pub age_group: AgeGroup,
    /// Subjects with trials in both conditions.
    pub n_subjects: usize,
    /// Trials per condition of a subject, on average (what `sd_ln` is for).
    pub trials_per_condition: f64,
    /// Mean and SD over subjects of ln(quotient), each subject's quotient
    /// the ratio of its two conditions' geometric means.
    pub mean_ln: f64,
    pub sd_ln: f64,
    /// Pooled within-subject SD of single trials' ln in the two conditions.
    pub within_sd_ln: f64,
    /// Predictive 5th, 50th and 95th percentiles of a new subject's
    /// quotient of `trials_per_condition` trials in each condition.
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
}

/// Where a person's quotient stands among the reference's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"percentile": 3.1, "p5": 2.32, "p50": 5.93, "p95": 15.19,
    "n_subjects": 87, "group": "young adults (18–59 y)"})))]
pub struct QuotientPlacement {
    /// Predictive percentile, 0–100.
    pub percentile: f64,
    /// The predictive band for a quotient of as many trials.
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub n_subjects: usize,
    /// "young adults (18–59 y)".
    pub group: String,
}

impl QuotientNorm {
    /// The SD of ln(quotient) of a new subject with `k_num` and `k_den`
    /// trials: the between-subject variance of true quotients (the
    /// reference's, less the trial noise its own means carry) plus the
    /// trial noise of these means.
    fn sd_for_trials(&self, k_num: usize, k_den: usize) -> f64 {
        let w2 = self.within_sd_ln.powi(2);
        let t = self.trials_per_condition.max(1.0);
        let between = (self.sd_ln.powi(2) - w2 * 2.0 / t).max(0.0);
        (between + w2 * (1.0 / k_num.max(1) as f64 + 1.0 / k_den.max(1) as f64)).sqrt()
    }

    /// `ratio`, of `k_num` / `k_den` trials, among the reference's
    /// quotients (Student t predictive, as the entries', stats.rs).
    pub fn place(&self, ratio: f64, k_num: usize, k_den: usize) -> Option<QuotientPlacement> {
        if !(ratio.is_finite() && ratio > 0.0) || self.n_subjects < 2 {
            return None;
        }
        let sd = self.sd_for_trials(k_num, k_den);
        if !(sd.is_finite() && sd > 0.0) {
            return None;
        }
        let pred_sd = sd * (1.0 + 1.0 / self.n_subjects as f64).sqrt();
        let t = StudentsT::new(0.0, 1.0, (self.n_subjects - 1) as f64).ok()?;
        let at = |p: f64| (self.mean_ln + t.inverse_cdf(p) * pred_sd).exp();
        Some(QuotientPlacement {
            percentile: 100.0 * t.cdf((ratio.ln() - self.mean_ln) / pred_sd),
            p5: at(0.05),
            p50: self.mean_ln.exp(),
            p95: at(0.95),
            n_subjects: self.n_subjects,
            group: self.age_group.describe().to_string(),
        })
    }
}

/// Each subject's ln values of `q` per condition, in `age_group`.
fn per_subject(
    obs: &[Observation],
    q: Quantity,
    age_group: AgeGroup,
) -> BTreeMap<&str, BTreeMap<ConditionKey, Vec<f64>>> {
    let mut out: BTreeMap<&str, BTreeMap<ConditionKey, Vec<f64>>> = BTreeMap::new();
    for o in obs.iter().filter(|o| o.age_group == Some(age_group)) {
        if let Some(v) = o.values.get(&q).filter(|v| v.is_finite() && **v > 0.0) {
            out.entry(o.subject.as_str())
                .or_default()
                .entry((o.vision, o.surface))
                .or_default()
                .push(v.ln());
        }
    }
    out
}

/// One quotient's norm, or none with fewer than [`MIN_SUBJECTS`] subjects
/// that have both conditions.
fn quotient_norm(
    obs: &[Observation],
    quotient: ConditionQuotient,
    q: Quantity,
    age_group: AgeGroup,
) -> Option<QuotientNorm> {
    let (num, den) = quotient.conditions();
    let subjects = per_subject(obs, q, age_group);
    let mut quotients = Vec::new();
    let mut cells: Vec<&Vec<f64>> = Vec::new();
    let mut trials = 0usize;
    for conditions in subjects.values() {
        let (Some(a), Some(b)) = (conditions.get(&num), conditions.get(&den)) else {
            continue;
        };
        quotients.push(stats::mean(a) - stats::mean(b));
        cells.extend([a, b]);
        trials += a.len() + b.len();
    }
    if quotients.len() < MIN_SUBJECTS {
        return None;
    }
    let mut norm = QuotientNorm {
        quotient,
        quantity: q,
        age_group,
        n_subjects: quotients.len(),
        trials_per_condition: round5(trials as f64 / (2 * quotients.len()) as f64),
        mean_ln: round5(stats::mean(&quotients)),
        sd_ln: round5(stats::sd(&quotients)),
        within_sd_ln: round5(stats::pooled_within_sd(&cells).unwrap_or(0.0)),
        p5: 0.0,
        p50: 0.0,
        p95: 0.0,
    };
    let k = norm.trials_per_condition.round().max(1.0) as usize;
    let band = norm.place(norm.mean_ln.exp(), k, k)?;
    norm.p5 = round5(band.p5);
    norm.p50 = round5(band.p50);
    norm.p95 = round5(band.p95);
    Some(norm)
}

/// Every quotient's norm of `quantities` in each age group `obs` has.
pub fn quotient_norms(obs: &[Observation], quantities: &[Quantity]) -> Vec<QuotientNorm> {
    let mut out = Vec::new();
    for &q in quantities {
        for age_group in [AgeGroup::Young, AgeGroup::Old] {
            for quotient in ConditionQuotient::ALL {
                out.extend(quotient_norm(obs, quotient, q, age_group));
            }
        }
    }
    out
}

/// How often held-out subjects' quotients fall inside the P5–P95 of the
/// norms built without them.
#[derive(Debug, Clone, PartialEq)]
pub struct QuotientCoverage {
    pub quotient: ConditionQuotient,
    pub quantity: Quantity,
    pub subjects: usize,
    pub inside: usize,
}

/// Each subject left out in turn: its quotient (of all its trials in each
/// condition) placed in the norms of the others.
pub fn quotient_coverage(obs: &[Observation], quantities: &[Quantity]) -> Vec<QuotientCoverage> {
    let subjects: std::collections::BTreeSet<&str> =
        obs.iter().map(|o| o.subject.as_str()).collect();
    let mut out: BTreeMap<(ConditionQuotient, Quantity), QuotientCoverage> = BTreeMap::new();
    for s in subjects {
        let (held, rest): (Vec<Observation>, Vec<Observation>) =
            obs.iter().cloned().partition(|o| o.subject == s);
        let Some(age_group) = held.first().and_then(|o| o.age_group) else {
            continue;
        };
        for &q in quantities {
            let cells = per_subject(&held, q, age_group);
            let Some(conditions) = cells.get(s) else {
                continue;
            };
            for quotient in ConditionQuotient::ALL {
                let (num, den) = quotient.conditions();
                let (Some(a), Some(b)) = (conditions.get(&num), conditions.get(&den)) else {
                    continue;
                };
                let Some(place) = quotient_norm(&rest, quotient, q, age_group).and_then(|n| {
                    n.place((stats::mean(a) - stats::mean(b)).exp(), a.len(), b.len())
                }) else {
                    continue;
                };
                let c = out.entry((quotient, q)).or_insert(QuotientCoverage {
                    quotient,
                    quantity: q,
                    subjects: 0,
                    inside: 0,
                });
                c.subjects += 1;
                c.inside += usize::from((5.0..=95.0).contains(&place.percentile));
            }
        }
    }
    out.into_values().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Subjects whose eyes-closed value is their eyes-open value × `r_s`,
    /// each condition with repeats `noise` apart.
    fn study(ratios: &[f64], noise: f64) -> Vec<Observation> {
        let mut obs = Vec::new();
        for (s, r) in ratios.iter().enumerate() {
            let base = 100.0 * (1.0 + s as f64 / 10.0);
            for (vision, level) in [(Vision::Open, base), (Vision::Closed, base * r)] {
                for e in [-noise, 0.0, noise] {
                    obs.push(Observation {
                        subject: format!("S{s}"),
                        age_group: Some(AgeGroup::Young),
                        sex: None,
                        vision,
                        surface: Surface::Firm,
                        values: BTreeMap::from([(Quantity::EllipseArea95Mm2, level * e.exp())]),
                    });
                }
            }
        }
        obs
    }

    #[test]
    fn a_quotient_norm_is_of_the_subjects_own_quotients() {
        let ratios = [1.1, 1.2, 1.3, 1.4, 1.5, 1.6];
        let norms = quotient_norms(&study(&ratios, 0.1), &[Quantity::EllipseArea95Mm2]);
        // Only the firm Romberg quotient has both conditions; no old group.
        assert_eq!(norms.len(), 1);
        let n = &norms[0];
        assert_eq!(n.quotient, ConditionQuotient::RombergFirm);
        assert_eq!(n.n_subjects, 6);
        assert_eq!(n.trials_per_condition, 3.0);
        let ln: Vec<f64> = ratios.iter().map(|r: &f64| r.ln()).collect();
        assert!((n.mean_ln - stats::mean(&ln)).abs() < 1e-4);
        assert!((n.sd_ln - stats::sd(&ln)).abs() < 1e-4);
        // Repeats e^−0.1, 1, e^0.1: SD of ln exactly 0.1.
        assert!((n.within_sd_ln - 0.1).abs() < 1e-4);
        // Its own median sits at the 50th percentile.
        let p = n.place(n.p50, 3, 3).unwrap();
        assert!((p.percentile - 50.0).abs() < 1e-2, "{}", p.percentile);
    }

    #[test]
    fn fewer_trials_widen_the_band_of_a_quotient() {
        let norms = quotient_norms(
            &study(&[1.1, 1.2, 1.3, 1.4, 1.5, 1.6], 0.1),
            &[Quantity::EllipseArea95Mm2],
        );
        let n = &norms[0];
        let three = n.place(1.3, 3, 3).unwrap();
        let one = n.place(1.3, 1, 1).unwrap();
        assert!(one.p95 / one.p5 > three.p95 / three.p5);
        // The stored band is the one of the reference's own trial count.
        assert!((three.p5 - n.p5).abs() < 1e-3 * n.p5);
        assert!(n.place(0.0, 1, 1).is_none());
    }

    #[test]
    fn too_few_subjects_give_no_quotient_norm() {
        let norms = quotient_norms(&study(&[1.1, 1.2, 1.3, 1.4], 0.1), &Quantity::ALL);
        assert!(norms.is_empty());
    }
}
