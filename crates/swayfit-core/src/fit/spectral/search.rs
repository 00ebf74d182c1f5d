//! The search of the Whittle estimate (spec §11, §13): Nelder–Mead on log
//! parameters from the start, restarts, then Fisher scoring and the
//! estimate's intervals at the optimum.

use super::fisher::{fisher_scoring, fisher_uncertainty};
use super::likelihood::{WhittleLikelihood, goodness_of_fit, params_at};
use super::periodogram::Periodogram;
use crate::fit::nelder_mead::{NelderMead, NmSettings, StopReason};
use crate::fit::options::{CancelToken, FitOptions, Progress, SpectralLikelihood};
use crate::fit::report::{Confidence, Correlation, GoodnessOfFit, TrialSpectrum};
use crate::model::{ControlParams, ParamName};
use crate::spectral::SpectrumError;

/// The result of one Whittle search.
#[derive(Debug, Clone)]
pub(crate) struct WhittleEstimate {
    pub params: ControlParams,
    pub neg_log_likelihood: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub reason: StopReason,
    pub confidence: Option<Confidence>,
    pub correlation: Option<Correlation>,
    pub spectra: Vec<TrialSpectrum>,
    pub goodness_of_fit: GoodnessOfFit,
}

/// Fits the trials (name, periodogram) jointly: shared parameters, summed L.
pub(crate) fn whittle_fit(
    trials: &[(&str, &Periodogram)],
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<WhittleEstimate, SpectrumError> {
    let periodograms: Vec<&Periodogram> = trials.iter().map(|(_, p)| *p).collect();
    let w = WhittleLikelihood::new(&periodograms, opts)?;
    Ok(whittle_fit_on(&w, trials, opts, progress, cancel))
}

/// Where a search ended: its log coordinates and its counts.
struct SearchEnd {
    x: Vec<f64>,
    iterations: usize,
    evaluations: usize,
    reason: StopReason,
}

/// Fits the trials with the likelihood `w` prepared for them (and `opts`'
/// likelihood, body and filter): several searches share one preparation.
pub(crate) fn whittle_fit_on(
    w: &WhittleLikelihood,
    trials: &[(&str, &Periodogram)],
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> WhittleEstimate {
    let (searched, profile) = searched_and_profiled(opts);
    let end = search(w, &searched, profile, opts, progress, cancel);
    estimate_at(w, trials, &searched, profile, opts, end)
}

/// The free parameters the search moves, and whether K_N is free (then
/// profiled in closed form, not searched).
fn searched_and_profiled(opts: &FitOptions) -> (Vec<ParamName>, bool) {
    let searched = opts
        .free
        .iter()
        .copied()
        .filter(|p| *p != ParamName::Kn)
        .collect();
    (searched, opts.free.contains(&ParamName::Kn))
}

/// Where the search of `w` under `opts` ends, K_N profiled there, and L at
/// it (infinite where it is infeasible): an estimate without its intervals,
/// spectra and goodness of fit, for a comparison that needs only its
/// likelihood (spec §13: the fit with K_I held).
pub(crate) fn whittle_optimum(
    w: &WhittleLikelihood,
    opts: &FitOptions,
    cancel: &CancelToken,
) -> (ControlParams, f64) {
    let (searched, profile) = searched_and_profiled(opts);
    let end = search(w, &searched, profile, opts, &|_| {}, cancel);
    let mut params = params_at(&opts.start, &searched, &end.x);
    let at = w.evaluate(&params, profile);
    if let (true, Some(l)) = (profile, at) {
        params.kn = l.kn;
    }
    (params, at.map_or(f64::INFINITY, |l| l.neg_log_likelihood))
}

/// The search over the log parameters: Fisher scoring for the debiased
/// likelihood (a handful of iterations), then, unless it converged,
/// Nelder–Mead from where it stopped, restarted from its result.
fn search(
    w: &WhittleLikelihood,
    searched: &[ParamName],
    profile: bool,
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> SearchEnd {
    let n = searched.len();
    let mut end = SearchEnd {
        x: vec![0.0; n],
        iterations: 0,
        evaluations: 0,
        reason: StopReason::Tolerance,
    };
    if n == 0 {
        end.evaluations = 1;
        return end;
    }
    let scored = (opts.likelihood == SpectralLikelihood::Debiased && profile)
        .then(|| fisher_scoring(w, &opts.start, searched, opts, progress, cancel));
    if let Some(sc) = &scored {
        end.x.clone_from(&sc.x);
        end.iterations = sc.iterations;
        end.evaluations = sc.evaluations;
        if cancel.is_cancelled() {
            end.reason = StopReason::Cancelled;
        }
    }
    if scored.as_ref().is_some_and(|sc| sc.converged) || cancel.is_cancelled() {
        return end;
    }
    let settings = NmSettings {
        tol_fun: opts.tol_fun,
        tol_x: opts.tol_x,
        max_iterations: opts.max_iterations.unwrap_or(200 * n),
        max_evaluations: opts.max_evaluations.unwrap_or(200 * n),
    };
    let objective = |x: &[f64]| -> Option<f64> {
        if cancel.is_cancelled() {
            return None;
        }
        Some(
            w.evaluate(&params_at(&opts.start, searched, x), profile)
                .map_or(f64::INFINITY, |l| l.neg_log_likelihood),
        )
    };
    let (offset_it, offset_ev) = (end.iterations, end.evaluations);
    let out = NelderMead { settings }.minimize_restarted(
        &end.x,
        |x| NelderMead::log_simplex(x, 0.05),
        opts.restarts.min(2),
        objective,
        |it, ev, f| {
            progress(Progress {
                replicate: 0,
                iteration: offset_it + it,
                evaluations: offset_ev + ev,
                best_objective: f,
            })
        },
    );
    SearchEnd {
        x: out.x,
        iterations: offset_it + out.iterations,
        evaluations: offset_ev + out.evaluations,
        reason: out.reason,
    }
}

/// The estimate where the search ended: K_N profiled there, the Fisher
/// intervals, each trial's periodogram beside the model and the goodness of fit.
fn estimate_at(
    w: &WhittleLikelihood,
    trials: &[(&str, &Periodogram)],
    searched: &[ParamName],
    profile: bool,
    opts: &FitOptions,
    end: SearchEnd,
) -> WhittleEstimate {
    let mut reason = end.reason;
    let mut params = params_at(&opts.start, searched, &end.x);
    let at_estimate = w.evaluate(&params, profile);
    if at_estimate.is_none() && reason != StopReason::Cancelled {
        reason = StopReason::InfeasibleStart;
    }
    if let (true, Some(l)) = (profile, at_estimate) {
        params.kn = l.kn;
    }
    let inflation =
        trials.iter().map(|(_, p)| p.taper_inflation).sum::<f64>() / trials.len().max(1) as f64;
    let uncertainty =
        at_estimate.and_then(|_| fisher_uncertainty(w, &params, &opts.free, inflation));
    let model = w.model(&params);
    let spectra: Vec<TrialSpectrum> = trials
        .iter()
        .zip(&model)
        .map(|((name, p), s)| TrialSpectrum {
            trial: name.to_string(),
            freqs_hz: p.freqs_hz.clone(),
            periodogram_mm2_per_hz: p.power_mm2_per_hz.clone(),
            model_mm2_per_hz: s.clone(),
            beyond_band: None,
        })
        .collect();
    let all_i: Vec<f64> = trials
        .iter()
        .flat_map(|(_, p)| p.power_mm2_per_hz.iter().copied())
        .collect();
    let (confidence, correlation) = uncertainty.unzip();
    WhittleEstimate {
        params,
        neg_log_likelihood: at_estimate.map_or(f64::INFINITY, |l| l.neg_log_likelihood),
        iterations: end.iterations,
        evaluations: end.evaluations,
        reason,
        confidence,
        correlation,
        goodness_of_fit: goodness_of_fit(&all_i, &model.concat()),
        spectra,
    }
}

#[cfg(test)]
mod tests {
    use super::super::fisher::spd_inverse;
    use super::super::likelihood::{LineModel, sum_of_logs};
    use super::*;
    use crate::fit::options::DEFAULT_BAND_HZ;
    use crate::fit::verdict::Verdict;

    /// Options of the plain Whittle fit (spec §11).
    fn plain() -> FitOptions {
        FitOptions {
            likelihood: SpectralLikelihood::Whittle,
            band_hz: DEFAULT_BAND_HZ,
            ..FitOptions::default()
        }
    }

    /// A "periodogram" equal to the model's expectation at `truth` under `opts`.
    fn expected_periodogram(
        truth: &ControlParams,
        duration_s: f64,
        opts: &FitOptions,
    ) -> Periodogram {
        let n = (duration_s * 100.0).round() as usize;
        let band = opts.band_hz;
        let first_line = (1..)
            .find(|k| *k as f64 / duration_s >= band[0] - 1e-9)
            .unwrap_or(1);
        let freqs_hz: Vec<f64> = (first_line..)
            .map(|k| k as f64 / duration_s)
            .take_while(|f| *f <= band[1])
            .collect();
        let mut p = Periodogram {
            power_mm2_per_hz: vec![1.0; freqs_hz.len()],
            freqs_hz,
            taper_inflation: 1.116,
            duration_s,
            samples: n,
            first_line,
        };
        p.power_mm2_per_hz = LineModel::new(&p, opts.likelihood, &opts.body, None)
            .unwrap()
            .evaluate(truth);
        p
    }

    fn assert_recovered(e: &WhittleEstimate, truth: &ControlParams, names: &[ParamName]) {
        assert_eq!(e.reason, StopReason::Tolerance);
        for name in names {
            let rel = e.params.get(*name) / truth.get(*name) - 1.0;
            assert!(
                rel.abs() < 1e-3,
                "{name}: {} vs {}",
                e.params.get(*name),
                truth.get(*name)
            );
        }
        // I = E exactly: the whitened periodogram is 1 everywhere.
        assert!(e.goodness_of_fit.whitened_variance < 1e-9);
        let c = e.confidence.as_ref().unwrap();
        assert_eq!(c.params.len(), names.len());
        assert!(c.params.values().all(|i| i.se_log > 0.0 && i.lo < i.hi));
    }

    #[test]
    fn same_spectrum_recovery_is_exact() {
        let c = ControlParams::center_normal();
        let truth = ControlParams {
            kp: c.kp * 1.1,
            kd: c.kd * 0.9,
            delay: c.delay * 1.1,
            kn: c.kn * 1.2,
            ..c
        };
        let opts = FitOptions {
            tol_fun: 1e-10,
            tol_x: 1e-8,
            ..plain()
        };
        let p = expected_periodogram(&truth, 60.0, &opts);
        let e = whittle_fit(&[("truth", &p)], &opts, &|_| {}, &CancelToken::new()).unwrap();
        let names = [
            ParamName::Kp,
            ParamName::Kd,
            ParamName::Delay,
            ParamName::Kn,
        ];
        assert_recovered(&e, &truth, &names);
    }

    #[test]
    fn debiased_recovery_with_ki_free_is_exact() {
        let truth = ControlParams {
            ki: 4.0,
            kp: 17.0,
            ..ControlParams::center_normal()
        };
        let names = [
            ParamName::Kp,
            ParamName::Kd,
            ParamName::Delay,
            ParamName::Ki,
            ParamName::Kn,
        ];
        let opts = FitOptions {
            tol_fun: 1e-12,
            tol_x: 1e-9,
            free: names.to_vec(),
            ..FitOptions::default()
        };
        let p = expected_periodogram(&truth, 60.0, &opts);
        assert_eq!(p.first_line, 1);
        let e = whittle_fit(&[("truth", &p)], &opts, &|_| {}, &CancelToken::new()).unwrap();
        assert_recovered(&e, &truth, &names);
        // K_I is determined by the lowest lines, but far less well than the gains.
        let c = e.confidence.unwrap();
        assert!(c.params[&ParamName::Ki].se_log > 2.0 * c.params[&ParamName::Kp].se_log);
    }

    #[test]
    fn unstable_points_are_infeasible() {
        let p = expected_periodogram(&ControlParams::center_normal(), 60.0, &plain());
        let w = WhittleLikelihood::new(&[&p], &plain()).unwrap();
        assert!(w.evaluate(&ControlParams::center_normal(), true).is_some());
        let falls = ControlParams {
            kp: 11.0,
            ..ControlParams::center_normal()
        };
        assert!(w.evaluate(&falls, true).is_none());
    }

    #[test]
    fn profiled_kn_is_the_mean_whitened_power() {
        let truth = ControlParams::center_normal();
        let p = expected_periodogram(&truth, 60.0, &FitOptions::default());
        let w = WhittleLikelihood::new(&[&p], &FitOptions::default()).unwrap();
        let l = w
            .evaluate(&ControlParams { kn: 1.0, ..truth }, true)
            .unwrap();
        assert!((l.kn / truth.kn - 1.0).abs() < 1e-12);
        // Profiling gives the same L as evaluating at the profiled K_N.
        let fixed = w
            .evaluate(&ControlParams { kn: l.kn, ..truth }, false)
            .unwrap();
        assert!(
            (fixed.neg_log_likelihood - l.neg_log_likelihood).abs()
                < 1e-9 * l.neg_log_likelihood.abs()
        );
    }

    #[test]
    fn sum_of_logs_matches_the_plain_sum_and_survives_extremes() {
        let v: Vec<f64> = (1..300)
            .map(|k| 1e-3 * k as f64 * (k as f64).sin().abs().max(0.01))
            .collect();
        let plain: f64 = v.iter().map(|x| x.ln()).sum();
        assert!((sum_of_logs(&v) - plain).abs() < 1e-9 * plain.abs());
        let tiny = vec![1e-30; 40];
        assert!((sum_of_logs(&tiny) - 40.0 * (1e-30f64).ln()).abs() < 1e-9);
    }

    #[test]
    fn the_debiased_likelihood_frees_ki_but_not_the_passive_terms() {
        let debiased = SpectralLikelihood::Debiased.unidentifiable();
        assert!(!debiased.contains(&ParamName::Ki));
        assert!(debiased.contains(&ParamName::Kpas) && debiased.contains(&ParamName::Bpas));
        assert!(
            SpectralLikelihood::Whittle
                .unidentifiable()
                .contains(&ParamName::Ki)
        );
        assert_eq!("whittle".parse(), Ok(SpectralLikelihood::Whittle));
        assert!("exact".parse::<SpectralLikelihood>().is_err());
    }

    #[test]
    fn spd_inverse_of_a_known_matrix() {
        let a = vec![vec![4.0, 2.0], vec![2.0, 3.0]];
        let inv = spd_inverse(&a).unwrap();
        // (1/8)·[[3, −2], [−2, 4]]
        assert!((inv[0][0] - 0.375).abs() < 1e-12);
        assert!((inv[0][1] + 0.25).abs() < 1e-12);
        assert!((inv[1][1] - 0.5).abs() < 1e-12);
        assert!(spd_inverse(&[vec![1.0, 1.0], vec![1.0, 1.0]]).is_none());
    }

    #[test]
    fn goodness_of_fit_of_exact_exponential_quantiles_is_good() {
        let n = 300;
        let model = vec![2.0; n];
        let data: Vec<f64> = (0..n)
            .map(|i| -2.0 * (1.0 - (i as f64 + 0.5) / n as f64).ln())
            .collect();
        let g = goodness_of_fit(&data, &model);
        assert!(g.ks_distance < 0.01, "{g:?}");
        assert!((g.whitened_variance - 1.0).abs() < 0.1, "{g:?}");
        assert!((g.share_above_3 - (-3.0f64).exp()).abs() < 0.01);
        assert_eq!(g.verdict, Verdict::Good);
        // A model a factor 3 too low is poor.
        let low = vec![2.0 / 3.0; n];
        assert_eq!(goodness_of_fit(&data, &low).verdict, Verdict::Poor);
    }
}
