//! Fitting: recovery of known parameters, objectives, failure modes (spec §8, §9).

use std::sync::atomic::{AtomicUsize, Ordering};
use swayfit::fit::{
    CancelToken, Engine, FitOptions, Objective, StopReason, Target, fit, fit_with_hooks,
};
use swayfit::measures::{MeasureName, Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, ParamName, SimConfig, simulate};
use swayfit::spectral::expected_measures;

const FREE: [ParamName; 4] = [
    ParamName::Kp,
    ParamName::Kd,
    ParamName::Delay,
    ParamName::Kn,
];

fn scaled(f: [f64; 4]) -> ControlParams {
    let c = ControlParams::center_normal();
    ControlParams {
        kp: c.kp * f[0],
        kd: c.kd * f[1],
        delay: c.delay * f[2],
        kn: c.kn * f[3],
        ..c
    }
}

fn target_of(p: &ControlParams, seed: u64, duration_s: f64) -> Target {
    let cfg = SimConfig {
        seed,
        duration_s,
        ..SimConfig::default()
    };
    let s = simulate(p, &Body::default(), &cfg).unwrap();
    let m = compute_measures(&s.cop_ap_mm, s.rate_hz, &Protocol::full_record()).unwrap();
    Target::from_measures(Protocol::full_record(), &m.measures)
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn same_seed_recovery_is_exact_with_and_without_kn_profiling() {
    for (i, f) in [[1.1, 0.9, 1.1, 0.9], [0.9, 1.1, 0.9, 1.1]]
        .iter()
        .enumerate()
    {
        let truth = scaled(*f);
        let seed = 50 + i as u64;
        let target = target_of(&truth, seed, 800.0);
        for profile_kn in [true, false] {
            let r = fit(
                &target,
                &FitOptions {
                    seed,
                    profile_kn,
                    engine: Some(Engine::Simulation),
                    ..FitOptions::default()
                },
            )
            .unwrap();
            assert!(r.converged, "{:?}", r.stop_reason);
            assert_eq!(r.kn_profiled, profile_kn);
            for p in FREE {
                let e = rel_err(r.params.get(p), truth.get(p));
                assert!(
                    e < 0.005,
                    "target {i}, profile {profile_kn}: {p} off by {:.3}%",
                    100.0 * e
                );
            }
            // Fixed parameters keep their start values.
            assert_eq!(r.params.ki, 0.6);
            assert!(r.objective < 1e-4);
            assert_eq!(r.residuals.len(), 15);
        }
    }
}

/// Eight parameter sets 10 % off centre-normal in each direction.
const TRUTHS: [[f64; 4]; 8] = [
    [1.1, 0.9, 1.1, 0.9],
    [0.9, 1.1, 0.9, 1.1],
    [1.1, 1.1, 0.9, 1.0],
    [0.9, 0.9, 1.0, 1.1],
    [1.0, 1.1, 1.1, 0.9],
    [1.1, 1.0, 1.0, 1.1],
    [0.9, 1.0, 1.1, 1.0],
    [1.0, 0.9, 0.9, 0.9],
];

/// Mean absolute relative error of K_P, K_D, τ_d, K_N over [`TRUTHS`], each
/// fitted from one 800-s simulation (its 13 steadier measures) with `engine`.
fn other_seed_errors(engine: Engine) -> [f64; 4] {
    let truths = TRUTHS;
    let mut err = [0.0; 4];
    for (i, f) in truths.iter().enumerate() {
        let truth = scaled(*f);
        // Without DL and full-record P50, whose seed-to-seed CV is ~0.2 (docs/methods.md):
        // in a target that is itself one noisy draw they mostly add noise.
        use MeasureName::*;
        let target = target_of(&truth, 900 + i as u64, 800.0).restricted_to(&[
            MD, RMS, MAXD, MV, RMSV, MFREQ, POWER, P95, CFREQ, FREQD, DS, TC, XC,
        ]);
        let r = fit(
            &target,
            &FitOptions {
                seed: 1,
                engine: Some(engine),
                ..FitOptions::default()
            },
        )
        .unwrap();
        for (j, p) in FREE.iter().enumerate() {
            err[j] += rel_err(r.params.get(*p), truth.get(*p)) / truths.len() as f64;
        }
    }
    eprintln!("{engine:?} engine, mean abs errors K_P, K_D, tau_d, K_N: {err:.3?}");
    err
}

#[test]
fn other_seed_recovery_is_within_the_spec_s_bounds() {
    let err = other_seed_errors(Engine::Simulation);
    assert!(err[0] <= 0.05, "K_P mean abs error {:.3}", err[0]);
    assert!(err[3] <= 0.05, "K_N mean abs error {:.3}", err[3]);
    assert!(err[1] <= 0.20, "K_D mean abs error {:.3}", err[1]);
    assert!(err[2] <= 0.20, "tau_d mean abs error {:.3}", err[2]);
}

#[test]
fn the_analytic_engine_recovers_at_least_as_well_as_simulations() {
    let err = other_seed_errors(Engine::Analytic);
    assert!(err[0] <= 0.05, "K_P mean abs error {:.3}", err[0]);
    assert!(err[3] <= 0.05, "K_N mean abs error {:.3}", err[3]);
    assert!(err[1] <= 0.20, "K_D mean abs error {:.3}", err[1]);
    assert!(err[2] <= 0.20, "tau_d mean abs error {:.3}", err[2]);
}

#[test]
fn the_analytic_engine_recovers_expected_measures_exactly_and_repeats() {
    for f in [[1.1, 0.9, 1.1, 0.9], [0.9, 1.1, 0.9, 1.1]] {
        let truth = scaled(f);
        let expected =
            expected_measures(&truth, &Body::default(), &Protocol::full_record(), 800.0).unwrap();
        let target = Target::from_measures(Protocol::full_record(), &expected.measures);
        let runs: Vec<_> = [1, 99]
            .iter()
            .map(|seed| {
                fit(
                    &target,
                    &FitOptions {
                        seed: *seed,
                        ..FitOptions::default()
                    },
                )
                .unwrap()
            })
            .collect();
        let r = &runs[0];
        assert_eq!(r.engine, Some(Engine::Analytic));
        assert!(r.converged, "{:?}", r.stop_reason);
        for p in FREE {
            let e = rel_err(r.params.get(p), truth.get(p));
            assert!(e < 0.005, "{p} off by {:.3}%", 100.0 * e);
        }
        // No seed: another seed gives the very same fit.
        assert_eq!(r.params, runs[1].params);
        assert_eq!(r.evaluations, runs[1].evaluations);
        assert!(r.notes.iter().any(|n| n.contains("seed")), "{:?}", r.notes);
        assert!(r.notes.iter().any(|n| n.contains("MAXD")), "{:?}", r.notes);
    }
}

#[test]
fn replicates_choose_simulations_and_refuse_the_analytic_engine() {
    let target = target_of(&ControlParams::center_normal(), 5, 100.0);
    let opts = FitOptions {
        replicates: 2,
        ..FitOptions::default()
    };
    assert_eq!(opts.resolved_engine(), Engine::Simulation);
    let analytic = FitOptions {
        engine: Some(Engine::Analytic),
        ..opts
    };
    let e = fit(&target, &analytic).unwrap_err().to_string();
    assert!(e.contains("replicates") && e.contains("simulation"), "{e}");
}

#[test]
fn zscore_needs_sds_and_reports_z() {
    let text = r#"{"protocol": "full-record", "measures": {
        "RMS": {"value": 3.0, "sd": 0.5}, "MV": {"value": 6.5, "sd": 1.0}, "DS": {"value": 2.6, "sd": 0.4}}}"#;
    let target = Target::from_json(text).unwrap();
    let opts = FitOptions {
        objective: Objective::Zscore,
        free: vec![ParamName::Kn, ParamName::Kp],
        duration_s: 200.0,
        ..FitOptions::default()
    };
    let r = fit(&target, &opts).unwrap();
    assert!(!r.kn_profiled, "profiling is for logratio only");
    for res in &r.residuals {
        let (s, sd) = (
            res.expected.unwrap(),
            target.measures[&res.measure].sd.unwrap(),
        );
        assert!((res.z.unwrap() - (s - res.target) / sd).abs() < 1e-12);
    }
    let shares: f64 = r.residuals.iter().filter_map(|x| x.share).sum();
    assert!((shares - 1.0).abs() < 1e-9 || r.objective == 0.0);

    let no_sd = Target::from_json(r#"{"measures": {"RMS": {"value": 3.0, "sd": 0.5}, "MV": 6.5}}"#)
        .unwrap();
    let e = fit(&no_sd, &opts).unwrap_err().to_string();
    assert!(e.contains("MV") && e.contains("sd"), "{e}");
}

#[test]
fn a_falling_start_returns_a_report() {
    let target = target_of(&ControlParams::center_normal(), 3, 100.0);
    let opts = FitOptions {
        start: ControlParams {
            kp: 8.0,
            ..ControlParams::center_normal()
        },
        duration_s: 100.0,
        ..FitOptions::default()
    };
    let r = fit(&target, &opts).unwrap();
    assert_eq!(r.stop_reason, StopReason::InfeasibleStart);
    assert!(!r.converged);
    assert!(r.objective.is_infinite());
    assert!(r.residuals.iter().all(|x| x.expected.is_none()));
}

#[test]
fn a_cancelled_fit_stops_within_one_evaluation() {
    let target = target_of(&scaled([1.1, 0.9, 1.1, 0.9]), 4, 200.0);
    let token = CancelToken::new();
    let at_cancel = AtomicUsize::new(0);
    let progress = |p: swayfit::fit::Progress| {
        if p.iteration == 5 && !token.is_cancelled() {
            at_cancel.store(p.evaluations, Ordering::SeqCst);
            token.cancel();
        }
    };
    let opts = FitOptions {
        duration_s: 200.0,
        ..FitOptions::default()
    };
    let r = fit_with_hooks(&target, &opts, &progress, &token).unwrap();
    assert_eq!(r.stop_reason, StopReason::Cancelled);
    // The evaluation counted after the cancel is the one refused at once.
    assert!(
        r.evaluations <= at_cancel.load(Ordering::SeqCst) + 1,
        "{} evaluations",
        r.evaluations
    );
    // Stopped later than its start: an estimate, said to be stopped early.
    assert!(r.has_estimate());
    assert_ne!(r.quality, swayfit::fit::Verdict::Good);
    assert!(
        r.notes.iter().any(|n| n.starts_with("stopped early")),
        "{:?}",
        r.notes
    );
}

#[test]
fn a_fit_cancelled_before_it_starts_has_no_estimate() {
    let target = target_of(&scaled([1.1, 0.9, 1.1, 0.9]), 4, 200.0);
    let token = CancelToken::new();
    token.cancel();
    let opts = FitOptions {
        duration_s: 200.0,
        ..FitOptions::default()
    };
    let r = fit_with_hooks(&target, &opts, &|_| {}, &token).unwrap();
    assert_eq!(r.stop_reason, StopReason::Cancelled);
    assert!(!r.has_estimate(), "{} iterations", r.iterations);
}

#[test]
fn passive_stiffness_fits_an_active_target_worse() {
    // The paper's check, with simulations. (With expected measures the two
    // fits end within 6 % of each other's objective, either way round:
    // spontaneous sway does not determine K_pas, spec §11.)
    let target = target_of(&ControlParams::center_normal(), 77, 800.0);
    let simulation = FitOptions {
        engine: Some(Engine::Simulation),
        ..FitOptions::default()
    };
    let active = fit(&target, &simulation).unwrap();
    let passive = fit(
        &target,
        &FitOptions {
            start: ControlParams {
                kpas: 10.2,
                ..ControlParams::center_normal()
            },
            ..simulation
        },
    )
    .unwrap();
    assert_eq!(passive.params.kpas, 10.2);
    assert!(
        passive.objective > active.objective,
        "{} vs {}",
        passive.objective,
        active.objective
    );
}

#[test]
fn replicates_report_spread() {
    let target = target_of(&ControlParams::center_normal(), 8, 200.0).restricted_to(&[
        MeasureName::RMS,
        MeasureName::MV,
        MeasureName::DS,
        MeasureName::MFREQ,
    ]);
    let opts = FitOptions {
        free: vec![ParamName::Kp, ParamName::Kn],
        duration_s: 200.0,
        replicates: 3,
        threads: 2,
        ..FitOptions::default()
    };
    let r = fit(&target, &opts).unwrap();
    let u = r.uncertainty.expect("replicates > 1");
    assert_eq!(u.replicates, 3);
    assert_eq!(u.seeds, vec![1, 2, 3]);
    let kp = &u.params[&ParamName::Kp];
    assert_eq!(kp.estimates.len(), 3);
    assert_eq!(kp.estimates[0], r.params.kp);
    assert!(kp.sd > 0.0 && kp.cv < 0.5);
}

/// A cancel during replicate 2 of 6 (one thread): the spread comes from the
/// two that finished, and says so.
#[test]
fn a_cancelled_fit_s_uncertainty_counts_only_finished_replicates() {
    use swayfit::fit::{CancelToken, FitOptions, Progress, Target, fit_with_hooks};
    use swayfit::measures::{Protocol, compute_measures};
    use swayfit::model::{Body, ControlParams, ParamName, SimConfig, simulate};
    let cfg = SimConfig {
        duration_s: 100.0,
        seed: 40,
        ..SimConfig::default()
    };
    let sim = simulate(&ControlParams::center_normal(), &Body::default(), &cfg).unwrap();
    let m = compute_measures(&sim.cop_ap_mm, 100.0, &Protocol::full_record()).unwrap();
    let target = Target::from_measures(Protocol::full_record(), &m.measures);
    let opts = FitOptions {
        free: vec![ParamName::Kp, ParamName::Kn],
        duration_s: 100.0,
        replicates: 6,
        threads: 1,
        ..FitOptions::default()
    };
    let cancel = CancelToken::new();
    let on_progress = |p: Progress| {
        if p.replicate >= 2 {
            cancel.cancel();
        }
    };
    let r = fit_with_hooks(&target, &opts, &on_progress, &cancel).unwrap();
    let u = r.uncertainty.expect("two replicates finished");
    assert_eq!(u.requested, 6);
    assert_eq!(u.replicates, 2);
    assert_eq!(u.seeds, vec![1, 2]);
    assert_eq!(u.params[&ParamName::Kp].estimates.len(), 2);
    // The main fit finished before the cancel: its estimate is not the start.
    assert_ne!(r.params.kp, ControlParams::center_normal().kp);
}
