//! The statistics of a reference: summaries of per-subject means and the
//! predictive distribution a new subject's value is placed in.

use super::{NormEntry, Scale};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Fewest subjects an entry is made of (below it a percentile means little).
pub const MIN_SUBJECTS: usize = 5;

/// Where a value stands in its group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Predictive percentile, 0–100.
    pub percentile: f64,
    /// (value − mean) / SD on the entry's scale, for a value of that many trials.
    pub z: f64,
    /// The predictive band for a value of that many trials, in the quantity's units.
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
}

pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample SD (n − 1); 0 for fewer than two values.
pub fn sd(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Sample skewness (the moment coefficient); 0 when the values do not vary.
pub fn skewness(x: &[f64]) -> f64 {
    let m = mean(x);
    let n = x.len() as f64;
    let m2 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let m3 = x.iter().map(|v| (v - m).powi(3)).sum::<f64>() / n;
    if m2 <= 0.0 { 0.0 } else { m3 / m2.powf(1.5) }
}

/// The SD of a mean of `trials` trials of a new subject: the per-subject
/// means' SD, less the within-subject variance they average away, plus the
/// variance a mean of `trials` keeps (never below half the means' SD).
pub fn sd_for_trials(e: &NormEntry, trials: usize) -> f64 {
    let k = trials.max(1) as f64;
    let var = e.sd.powi(2) + e.within_sd.powi(2) * (1.0 / k - 1.0 / e.trials_per_subject.max(1.0));
    var.max(0.25 * e.sd.powi(2)).sqrt()
}

/// The value of `e`'s predictive distribution (Student t, n − 1 degrees of
/// freedom, scale SD·√(1 + 1/n)) at probability `p`, for `trials` trials.
fn quantile(e: &NormEntry, t: &StudentsT, pred_sd: f64, p: f64) -> f64 {
    e.scale.from_scale(e.mean + t.inverse_cdf(p) * pred_sd)
}

pub fn place(e: &NormEntry, value: f64, trials: usize) -> Option<Placement> {
    let x = e.scale.to_scale(value)?;
    let sd_k = sd_for_trials(e, trials);
    if e.n_subjects < 2 || sd_k.is_nan() || sd_k <= 0.0 {
        return None;
    }
    let pred_sd = sd_k * (1.0 + 1.0 / e.n_subjects as f64).sqrt();
    let t = StudentsT::new(0.0, 1.0, (e.n_subjects - 1) as f64).ok()?;
    Some(Placement {
        percentile: 100.0 * t.cdf((x - e.mean) / pred_sd),
        z: (x - e.mean) / sd_k,
        p5: quantile(e, &t, pred_sd, 0.05),
        p50: e.scale.from_scale(e.mean),
        p95: quantile(e, &t, pred_sd, 0.95),
    })
}

/// A number kept to five significant digits, so that a table rebuilt on
/// another machine (another libm) is the same bytes.
pub fn round5(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    format!("{v:.4e}").parse().unwrap_or(v)
}

/// Summaries of groups of values: per-subject means (each subject's values
/// on the scale) into mean, SD, pooled within-subject SD.
pub struct Summary {
    pub n_subjects: usize,
    pub n_trials: usize,
    pub trials_per_subject: f64,
    pub mean: f64,
    pub sd: f64,
    pub within_sd: f64,
}

pub fn summarise(per_subject: &[Vec<f64>]) -> Option<Summary> {
    let subjects: Vec<&Vec<f64>> = per_subject.iter().filter(|v| !v.is_empty()).collect();
    if subjects.len() < MIN_SUBJECTS {
        return None;
    }
    let means: Vec<f64> = subjects.iter().map(|v| mean(v)).collect();
    let n_trials: usize = subjects.iter().map(|v| v.len()).sum();
    Some(Summary {
        n_subjects: subjects.len(),
        n_trials,
        trials_per_subject: n_trials as f64 / subjects.len() as f64,
        mean: mean(&means),
        sd: sd(&means),
        within_sd: pooled_within_sd(&subjects).unwrap_or(0.0),
    })
}

/// √(Σ (x − x̄_cell)² / Σ (k − 1)) over cells of two or more values.
pub fn pooled_within_sd(cells: &[&Vec<f64>]) -> Option<f64> {
    let (mut ss, mut df) = (0.0, 0usize);
    for c in cells.iter().filter(|c| c.len() >= 2) {
        let m = mean(c);
        ss += c.iter().map(|v| (v - m).powi(2)).sum::<f64>();
        df += c.len() - 1;
    }
    (df > 0).then(|| (ss / df as f64).sqrt())
}

/// ICC(1), one-way random effects over cells of unequal size (k₀ of
/// Shrout & Fleiss); none with fewer than two cells.
pub fn icc1(cells: &[&Vec<f64>]) -> Option<f64> {
    let cells: Vec<&&Vec<f64>> = cells.iter().filter(|c| c.len() >= 2).collect();
    let a = cells.len();
    if a < 2 {
        return None;
    }
    let n: usize = cells.iter().map(|c| c.len()).sum();
    let grand = cells.iter().flat_map(|c| c.iter()).sum::<f64>() / n as f64;
    let ssb: f64 = cells
        .iter()
        .map(|c| c.len() as f64 * (mean(c) - grand).powi(2))
        .sum();
    let ssw: f64 = cells
        .iter()
        .map(|c| {
            let m = mean(c);
            c.iter().map(|v| (v - m).powi(2)).sum::<f64>()
        })
        .sum();
    let msb = ssb / (a - 1) as f64;
    let msw = ssw / (n - a) as f64;
    let k0 = (n as f64 - cells.iter().map(|c| (c.len() as f64).powi(2)).sum::<f64>() / n as f64)
        / (a - 1) as f64;
    let denom = msb + (k0 - 1.0) * msw;
    (denom > 0.0).then(|| (msb - msw) / denom)
}

/// The scale a measure's distribution is summarised on: log when that
/// makes it less skewed (and every value is positive).
pub fn choose_scale(values: &[f64]) -> Scale {
    if values.len() < 3 || values.iter().any(|v| *v <= 0.0) {
        return Scale::Linear;
    }
    let logs: Vec<f64> = values.iter().map(|v| v.ln()).collect();
    if skewness(&logs).abs() < skewness(values).abs() {
        Scale::Log
    } else {
        Scale::Linear
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::norms::{AgeGroup, Group, Quantity, Surface, Vision};

    fn entry(n: usize, sd: f64, within: f64, k: f64) -> NormEntry {
        NormEntry {
            quantity: Quantity::KpOverMgh,
            group: Group {
                age_group: AgeGroup::Young,
                vision: Vision::Open,
                surface: Surface::Firm,
                sex: None,
            },
            scale: Scale::Linear,
            n_subjects: n,
            n_trials: n * 3,
            trials_per_subject: k,
            mean: 10.0,
            sd,
            within_sd: within,
            p5: 0.0,
            p50: 10.0,
            p95: 0.0,
        }
    }

    #[test]
    fn the_mean_is_the_50th_percentile_and_the_band_is_symmetric() {
        let e = entry(30, 2.0, 0.0, 3.0);
        let p = place(&e, 10.0, 3).unwrap();
        assert!((p.percentile - 50.0).abs() < 1e-9);
        assert_eq!(p.z, 0.0);
        assert!((p.p95 - 10.0 - (10.0 - p.p5)).abs() < 1e-9);
        // t₂₉(0.95) = 1.6991, √(1 + 1/30) = 1.01653.
        assert!(
            (p.p95 - (10.0 + 1.6991 * 2.0 * 1.01653)).abs() < 1e-3,
            "{}",
            p.p95
        );
        let at = place(&e, p.p95, 3).unwrap();
        assert!((at.percentile - 95.0).abs() < 1e-6);
    }

    #[test]
    fn a_single_trial_has_a_wider_band_than_a_mean_of_three() {
        let e = entry(30, 2.0, 1.5, 3.0);
        let one = place(&e, 10.0, 1).unwrap();
        let three = place(&e, 10.0, 3).unwrap();
        // Var of one trial: 4 + 2.25·(1 − 1/3) = 5.5.
        assert!((sd_for_trials(&e, 1) - 5.5f64.sqrt()).abs() < 1e-12);
        assert!(one.p95 > three.p95 && one.p5 < three.p5);
    }

    #[test]
    fn pooled_sd_and_icc_match_hand_values() {
        let a = vec![1.0, 3.0];
        let b = vec![10.0, 12.0];
        let cells = [&a, &b];
        // Within: each cell SS = 2, df 1 each → √2.
        assert!((pooled_within_sd(&cells).unwrap() - 2f64.sqrt()).abs() < 1e-12);
        // MSB = 2·(2−6.5)²·2 / 1 = 81, MSW = 2, k0 = 2 → 79/83.
        assert!((icc1(&cells).unwrap() - 79.0 / 83.0).abs() < 1e-12);
    }

    #[test]
    fn lognormal_values_are_summarised_on_the_log_scale() {
        let v: Vec<f64> = (1..200).map(|i| (i as f64 / 40.0 - 2.5).exp()).collect();
        assert_eq!(choose_scale(&v), Scale::Log);
        let lin: Vec<f64> = (1..200).map(|i| i as f64).collect();
        assert_eq!(choose_scale(&lin), Scale::Linear);
    }

    #[test]
    fn round5_keeps_five_significant_digits() {
        assert_eq!(round5(1.234567), 1.2346);
        assert_eq!(round5(-0.000123456), -0.00012346);
    }
}
