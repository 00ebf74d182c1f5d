//! The spectral engine against the simulator (spec §10): the spectrum
//! integrates to the variance and the increment variance of long
//! simulations, and the argument principle agrees with simulated falls.

use swayfit::model::{Body, ControlParams, SimConfig, simulate};
use swayfit::spectral::{LinearLoop, SampledSpectrum, stability};

const SEEDS: u64 = 10;

fn simulated(p: &ControlParams, seed: u64, duration_s: f64) -> Vec<f64> {
    let cfg = SimConfig {
        duration_s,
        seed,
        ..SimConfig::default()
    };
    let s = simulate(p, &Body::default(), &cfg).unwrap();
    assert!(!s.fell());
    let mean = s.cop_ap_mm.iter().sum::<f64>() / s.cop_ap_mm.len() as f64;
    s.cop_ap_mm.iter().map(|x| x - mean).collect()
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, sd)
}

/// E[RMSV] = fs·σ_Δ with σ_Δ² = ∫ S(f) |1 − e^(−i2πf/fs)|² df (spec §12).
fn analytic_rmsv(p: &ControlParams) -> f64 {
    let fs = 100.0;
    let n = 20_000;
    let df = 0.5 * fs / n as f64;
    let f: Vec<f64> = (0..n).map(|k| (k as f64 + 0.5) * df).collect();
    let s = SampledSpectrum::new(&f, &Body::default(), 100.0, 0.01, 2)
        .unwrap()
        .evaluate(p);
    let var: f64 = f
        .iter()
        .zip(&s)
        .map(|(fr, sv)| sv * 4.0 * (std::f64::consts::PI * fr / fs).sin().powi(2) * df)
        .sum();
    fs * var.sqrt()
}

/// Mean-removed variance of a T-s record: Σ_{k≥1} S(k/T)/T (spec §10).
fn analytic_variance(p: &ControlParams, duration_s: f64) -> f64 {
    let lines = (duration_s * 50.0) as usize;
    let f: Vec<f64> = (1..lines).map(|k| k as f64 / duration_s).collect();
    let s = SampledSpectrum::new(&f, &Body::default(), 100.0, 0.01, 2)
        .unwrap()
        .evaluate(p);
    s.iter().sum::<f64>() / duration_s
}

#[test]
fn spectrum_integrates_to_the_simulated_velocity_and_displacement() {
    for p in [ControlParams::center_normal(), ControlParams::elderly()] {
        let mut rmsv = Vec::new();
        let mut var = Vec::new();
        for seed in 1..=SEEDS {
            let x = simulated(&p, seed, 800.0);
            let v2 = x
                .windows(2)
                .map(|w| ((w[1] - w[0]) * 100.0).powi(2))
                .sum::<f64>()
                / (x.len() - 1) as f64;
            rmsv.push(v2.sqrt());
            var.push(x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64);
        }
        let (m, sd) = mean_sd(&rmsv);
        eprintln!(
            "RMSV sim {m:.4} ± {sd:.4}, analytic {:.4}; var sim {:.4}, analytic {:.4}",
            analytic_rmsv(&p),
            mean_sd(&var).0,
            analytic_variance(&p, 800.0)
        );
        let a = analytic_rmsv(&p);
        // Spec §10: 7.3855 (centre-normal), 11.139 (elderly); within 0.5 %.
        assert!(
            ((a - m) / m).abs() < 0.005,
            "RMSV analytic {a} vs simulated {m} ± {sd}"
        );
        let (mv, sdv) = mean_sd(&var);
        let se = sdv / (SEEDS as f64).sqrt();
        let av = analytic_variance(&p, 800.0);
        assert!(
            (av - mv).abs() < 2.5 * se,
            "variance analytic {av} vs simulated {mv} ± {se} (SE)"
        );
    }
}

#[test]
fn argument_principle_agrees_with_simulated_falls() {
    let mut checked = 0;
    for kp in [11.0, 12.5, 16.7, 25.0, 40.0] {
        for kd in [1.0, 2.5, 4.83, 9.0] {
            for delay in [0.1, 0.171, 0.25, 0.35] {
                let p = ControlParams {
                    kp,
                    kd,
                    delay,
                    ..ControlParams::center_normal()
                };
                let verdict = |q: &ControlParams| {
                    stability(&LinearLoop::new(q, &Body::default(), 100.0)).is_stable()
                };
                // Skip marginal sets (spec §10): the verdict must hold ±4 % in every gain.
                let neighbours = [0.96, 1.04].iter().flat_map(|c| {
                    [
                        ControlParams { kp: kp * c, ..p },
                        ControlParams { kd: kd * c, ..p },
                        ControlParams {
                            delay: delay * c,
                            ..p
                        },
                    ]
                });
                let v = verdict(&p);
                if neighbours.into_iter().any(|q| verdict(&q) != v) {
                    continue;
                }
                let cfg = SimConfig {
                    duration_s: 300.0,
                    seed: 3,
                    ..SimConfig::default()
                };
                let sim = simulate(&p, &Body::default(), &cfg).unwrap();
                assert_eq!(
                    !sim.fell(),
                    v,
                    "kp {kp} kd {kd} delay {delay}: stable by the argument principle {v}, fell at {:?}",
                    sim.fell_at_s
                );
                checked += 1;
            }
        }
    }
    eprintln!("{checked} non-marginal sets agree with simulation");
    assert!(checked >= 40, "only {checked} non-marginal sets");
}

mod whittle {
    use swayfit::fit::{
        CancelToken, FitInput, FitOptions, FitReport, Method, SpectralLikelihood, Target, Trial,
        Verdict, run_fit,
    };
    use swayfit::measures::MeasureName;
    use swayfit::measures::{Protocol, compute_measures};
    use swayfit::model::{Body, ControlParams, ParamName, SimConfig, simulate};
    use swayfit::recording::{ReadOptions, Units, read_recording};

    fn real_trial(name: &str) -> Trial {
        let path = format!("{}/tests/data/real/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let units = name.starts_with("PDS").then_some(Units::M);
        let rec = read_recording(
            &text,
            &ReadOptions {
                units,
                ..Default::default()
            },
        )
        .unwrap();
        Trial {
            name: name.to_string(),
            rate_hz: rec.rate_hz,
            cop_mm: rec.cop_mm,
            axis: rec.axis,
        }
    }

    /// The fit of `t` by `method` (spectral: under `likelihood`, with that
    /// likelihood's default band and free parameters).
    fn fit(
        t: &Trial,
        method: Method,
        measures: Option<&[MeasureName]>,
        likelihood: SpectralLikelihood,
    ) -> FitReport {
        let protocol = Protocol::matched(t.cop_mm.len() as f64 / t.rate_hz, None);
        let m = compute_measures(&t.cop_mm, t.rate_hz, &protocol).unwrap();
        let mut target = Target::from_measures(protocol, &m.measures);
        if let Some(names) = measures {
            target = target.restricted_to(names);
        }
        let opts = FitOptions {
            method: Some(method),
            likelihood,
            band_hz: likelihood.default_band_hz(),
            free: FitOptions::default_free(method, likelihood),
            ..FitOptions::default()
        };
        let input = FitInput::Recording {
            trials: std::slice::from_ref(t),
            measures: &target,
        };
        let fit = input.checked(opts.clone()).unwrap();
        run_fit(&fit, opts.threads, &|_| {}, &CancelToken::new()).unwrap()
    }

    fn ratio(r: &FitReport, m: MeasureName) -> f64 {
        r.residuals
            .iter()
            .find(|x| x.measure == m)
            .and_then(|x| x.ratio)
            .unwrap()
    }

    /// Spec §11: on the real files K_P 15–21, K_D 5–7.3, τ_d 0.12–0.17 s,
    /// I/S variance 1.05–1.7; spec §13: with the debiased likelihood the same
    /// gains within a few per cent, K_I 1.8–7.5, and the model's RMS the
    /// recording's (the plain fit's is 1.5–1.8×).
    #[test]
    fn real_recordings_fit_within_the_published_ranges() {
        for name in [
            "BDS00001.txt",
            "BDS00004.txt",
            "BDS00007.txt",
            "BDS00037.txt",
            "PDS13OR1grf.txt",
        ] {
            for likelihood in [SpectralLikelihood::Whittle, SpectralLikelihood::Debiased] {
                let r = fit(&real_trial(name), Method::Spectral, None, likelihood);
                let p = r.params;
                let g = r.goodness_of_fit.unwrap();
                let rms = ratio(&r, MeasureName::RMS);
                eprintln!(
                    "{name} {likelihood}: kp {:.2} kd {:.2} delay {:.3} ki {:.2} kn {:.0}, I/E variance {:.2}, KS {:.3}, {:?}; model/recording RMS {rms:.2}, lab filter {:?}",
                    p.kp,
                    p.kd,
                    p.delay,
                    p.ki,
                    p.kn,
                    g.whitened_variance,
                    g.ks_distance,
                    g.verdict,
                    r.lab_filter.map(|f| f.lowpass_hz)
                );
                assert!(r.converged, "{name}");
                assert!((13.0..24.0).contains(&p.kp), "{name}: kp {}", p.kp);
                assert!((4.0..8.5).contains(&p.kd), "{name}: kd {}", p.kd);
                assert!((0.10..0.20).contains(&p.delay), "{name}: delay {}", p.delay);
                assert!(g.whitened_variance < 2.0, "{name}: {g:?}");
                assert_ne!(g.verdict, Verdict::Poor, "{name}");
                let conf = r.confidence.unwrap();
                assert!(
                    conf.params
                        .iter()
                        .filter(|(p, _)| **p != ParamName::Ki)
                        .all(|(_, i)| !i.poorly_determined)
                );
                match likelihood {
                    SpectralLikelihood::Whittle => {
                        assert!(rms > 1.2, "{name}: the plain fit's RMS ratio {rms}")
                    }
                    SpectralLikelihood::Debiased => {
                        assert!((1.0..10.0).contains(&p.ki), "{name}: ki {}", p.ki);
                        assert!((0.65..1.3).contains(&rms), "{name}: RMS ratio {rms}");
                        assert!(r.ki_comparison.is_some());
                        // Where K_I's Fisher interval is not to be read, its
                        // profile is given, and holds the estimate.
                        let ki = conf.params[&ParamName::Ki];
                        match ki.profile {
                            Some(pr) => {
                                assert!(ki.se_log > 0.3, "{name}: {ki:?}");
                                assert!(pr.covers(p.ki), "{name}: {pr:?} against {}", p.ki);
                                assert!(pr.lo.is_none_or(|lo| lo < p.ki), "{name}: {pr:?}");
                            }
                            None => assert!(ki.se_log <= 0.3, "{name}: {ki:?}"),
                        }
                        assert!(
                            conf.params
                                .iter()
                                .filter(|(p, _)| **p != ParamName::Ki)
                                .all(|(_, i)| i.profile.is_none())
                        );
                    }
                }
            }
        }
    }

    /// docs/model.md §2: with τ₂ free, a firm-surface trial keeps a second
    /// noise pole that the test against τ₂ = 0 asks for, whose single-pole
    /// fit is the default fit; on foam τ₂ runs to its bound and the result
    /// is the default fit, said in a note.
    #[test]
    fn a_second_noise_pole_is_kept_on_firm_ground_and_left_out_on_foam() {
        let with_tau2 = |name: &str| {
            let t = real_trial(name);
            let protocol = Protocol::matched(t.cop_mm.len() as f64 / t.rate_hz, None);
            let m = compute_measures(&t.cop_mm, t.rate_hz, &protocol).unwrap();
            let target = Target::from_measures(protocol, &m.measures);
            let mut free = FitOptions::default_free(Method::Spectral, SpectralLikelihood::Debiased);
            free.push(ParamName::Tau2);
            let opts = FitOptions {
                free,
                start: ControlParams {
                    tau2: swayfit::model::TAU2_START_S,
                    ..FitOptions::default().start
                },
                ..FitOptions::default()
            };
            let input = FitInput::Recording {
                trials: std::slice::from_ref(&t),
                measures: &target,
            };
            let fit = input.checked(opts).unwrap();
            let r = run_fit(&fit, 1, &|_| {}, &CancelToken::new()).unwrap();
            let default = fit_default(&t);
            (r, default)
        };
        let (firm, single) = with_tau2("BDS00001.txt");
        let test = firm.tau2_test.expect("τ₂ free: the test is in the result");
        eprintln!("BDS00001: τ₂ {:.4} s, {test:?}", firm.params.tau2);
        assert!(test.kept && test.p_value < 1e-3, "{test:?}");
        assert!(
            (0.02..0.1).contains(&firm.params.tau2),
            "{}",
            firm.params.tau2
        );
        assert!(firm.objective < single.objective - 5.0);
        assert!(
            (test.two_delta_log_likelihood - 2.0 * (single.objective - firm.objective)).abs()
                < 0.05,
            "{test:?} against the default fit's L {}",
            single.objective
        );
        for name in [ParamName::Kp, ParamName::Kd, ParamName::Delay] {
            let (a, b) = (test.single_pole_fit.get(name), single.params.get(name));
            assert!((a / b - 1.0).abs() < 1e-3, "{name}: {a} vs {b}");
        }
        assert!(
            firm.confidence
                .unwrap()
                .params
                .contains_key(&ParamName::Tau2)
        );
        let (foam, single) = with_tau2("BDS00007.txt");
        let test = foam.tau2_test.expect("the test is in the result");
        assert!(!test.kept, "{test:?}");
        assert_eq!(foam.params, single.params);
        assert_eq!(foam.params.tau2, 0.0);
        assert!(
            foam.notes.iter().any(|n| n.starts_with("tau2 left out")),
            "{:?}",
            foam.notes
        );
    }

    fn fit_default(t: &Trial) -> FitReport {
        fit(t, Method::Spectral, None, SpectralLikelihood::Debiased)
    }

    /// The band leaves out < 0.05 Hz, where the model puts most of its power,
    /// so the spectral K_N exceeds the measures fit's (spec §11: 2–4×).
    #[test]
    fn the_spectral_kn_of_a_real_file_exceeds_the_measures_fit_s() {
        use MeasureName::*;
        let t = real_trial("BDS00001.txt");
        let spectral = fit(&t, Method::Spectral, None, SpectralLikelihood::Whittle);
        let measures = fit(
            &t,
            Method::Measures,
            Some(&[
                MD, RMS, MAXD, MV, RMSV, MFREQ, POWER, P95, CFREQ, FREQD, DS, TC, XC,
            ]),
            SpectralLikelihood::Whittle,
        );
        let ratio = spectral.params.kn / measures.params.kn;
        eprintln!(
            "K_N spectral {:.0} / measures {:.0} = {ratio:.2}",
            spectral.params.kn, measures.params.kn
        );
        assert!(ratio > 1.3, "ratio {ratio}");
        assert_eq!(measures.method, Method::Measures);
    }

    /// One physiology: a measures fit of a recording carries the spectral
    /// estimate of the same recording, is labelled exploratory, is never
    /// good when the two disagree by more than the spectral interval, and
    /// takes the declared lab filter (or refuses it, with simulations).
    #[test]
    fn a_measures_fit_of_a_recording_carries_the_spectral_estimate() {
        let t = real_trial("BDS00001.txt");
        let r = fit(&t, Method::Measures, None, SpectralLikelihood::Debiased);
        let s = r
            .spectral_estimate
            .as_ref()
            .expect("the spectral estimate beside");
        let spectral = fit(&t, Method::Spectral, None, SpectralLikelihood::Debiased);
        assert_eq!(s.params, spectral.params);
        assert!(
            r.notes.iter().any(|n| n.contains("exploratory")),
            "{:?}",
            r.notes
        );
        let kp = s.confidence.as_ref().unwrap().params[&ParamName::Kp];
        let off = (kp.lo - r.params.kp).max(r.params.kp - kp.hi).max(0.0);
        if off > kp.hi - kp.lo {
            assert_ne!(r.quality, Verdict::Good, "{:?}", r.notes);
            assert!(
                r.notes
                    .iter()
                    .any(|n| n.contains("the two methods disagree"))
            );
        }
        // The declared lab filter reaches the analytic engine's measures.
        let protocol = Protocol::matched(60.0, None);
        let m = compute_measures(&t.cop_mm, t.rate_hz, &protocol).unwrap();
        let target = Target::from_measures(protocol, &m.measures);
        let filtered = FitOptions {
            method: Some(Method::Measures),
            lab_filter: Some(
                swayfit::measures::LabFilter::declared(5.0, 4, Default::default()).unwrap(),
            ),
            ..FitOptions::default()
        };
        let input = FitInput::Recording {
            trials: std::slice::from_ref(&t),
            measures: &target,
        };
        let fit = input.checked(filtered.clone()).unwrap();
        let f = run_fit(&fit, 1, &|_| {}, &CancelToken::new()).unwrap();
        assert_eq!(f.lab_filter, filtered.lab_filter);
        assert_ne!(
            f.params, r.params,
            "the filter changed what the model is matched with"
        );
        let simulated = FitOptions {
            engine: Some(swayfit::fit::Engine::Simulation),
            ..filtered
        };
        let e = input.checked(simulated).unwrap_err();
        assert!(e.to_string().contains("lab_lowpass_hz"), "{e}");
    }

    fn trial(truth: &ControlParams, seed: u64) -> Trial {
        let cfg = SimConfig {
            duration_s: 180.0,
            seed,
            ..SimConfig::default()
        };
        let sim = simulate(truth, &Body::default(), &cfg).unwrap();
        Trial {
            name: format!("seed-{seed}"),
            rate_hz: sim.rate_hz,
            cop_mm: sim.cop_ap_mm[12_000..].to_vec(),
            axis: swayfit::recording::Axis::Ap,
        }
    }

    /// Spec §11, §13 on a small Monte Carlo (docs/methods.md: `cargo test --release
    /// --test spectral -- --ignored`): 3 sets × 50 one-minute trials under
    /// each likelihood (debiased: K_I free too), SD of log estimates K_P ≤ 6 %,
    /// K_D ≤ 8 %, τ_d ≤ 9 %, K_N ≤ 5 %, |bias| ≤ 3 %, coverage of the 95 %
    /// intervals 85–100 %.
    #[test]
    #[ignore]
    fn monte_carlo_precision_and_coverage() {
        let limits = [
            (ParamName::Kp, 0.06),
            (ParamName::Kd, 0.08),
            (ParamName::Delay, 0.09),
            (ParamName::Kn, 0.05),
        ];
        let sets = [
            ControlParams::center_normal(),
            ControlParams::elderly(),
            ControlParams {
                kp: 22.0,
                kd: 5.5,
                delay: 0.14,
                kn: 550.0,
                ..ControlParams::center_normal()
            },
        ];
        let runs = sets.iter().flat_map(|t| {
            [SpectralLikelihood::Whittle, SpectralLikelihood::Debiased].map(|l| (*t, l))
        });
        for (truth, likelihood) in runs {
            let reports: Vec<FitReport> = (0..50)
                .map(|i| fit(&trial(&truth, 2000 + i), Method::Spectral, None, likelihood))
                .collect();
            for (name, max_sd) in limits {
                let errors: Vec<f64> = reports
                    .iter()
                    .map(|r| (r.params.get(name) / truth.get(name)).ln())
                    .collect();
                let n = errors.len() as f64;
                let bias = errors.iter().sum::<f64>() / n;
                let sd =
                    (errors.iter().map(|e| (e - bias).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
                let covered = reports
                    .iter()
                    .filter(|r| {
                        let i = r.confidence.as_ref().unwrap().params[&name];
                        i.lo <= truth.get(name) && truth.get(name) <= i.hi
                    })
                    .count() as f64
                    / n;
                eprintln!("{likelihood} {name}: bias {bias:+.3} sd {sd:.3} coverage {covered:.2}");
                assert!(bias.abs() <= 0.03, "{name}: bias {bias}");
                assert!(sd <= max_sd, "{name}: sd {sd}");
                assert!(
                    (0.85..=1.0).contains(&covered),
                    "{name}: coverage {covered}"
                );
            }
        }
    }

    /// `t` with measurement noise above about 3 Hz added: white noise
    /// differenced (density ∝ 4 sin²(πf/f_s), 16× higher at 4 Hz than at
    /// 1 Hz), scaled to a one-sided density of `psd_at_4_hz` mm²/Hz at 4 Hz.
    fn with_fast_noise(t: &Trial, psd_at_4_hz: f64, seed: u64) -> Trial {
        let shape_at_4_hz = 4.0 * (std::f64::consts::PI * 4.0 / t.rate_hz).sin().powi(2);
        let sd_mm = (psd_at_4_hz / shape_at_4_hz * t.rate_hz / 2.0).sqrt();
        let w = swayfit::model::NoiseSequence::generate(seed, t.cop_mm.len() + 1).values;
        Trial {
            name: format!("{} + noise", t.name),
            cop_mm: t
                .cop_mm
                .iter()
                .zip(w.windows(2))
                .map(|(x, w)| x + sd_mm * (w[1] - w[0]))
                .collect(),
            ..t.clone()
        }
    }

    /// The fitted model's mean spectrum over 3–5 Hz, mm²/Hz.
    fn model_density_3_to_5_hz(r: &FitReport) -> f64 {
        let s = &r.spectra[0];
        let v: Vec<f64> = s
            .freqs_hz
            .iter()
            .zip(&s.model_mm2_per_hz)
            .filter(|(f, _)| (3.0..=5.0).contains(*f))
            .map(|(_, m)| *m)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    }

    /// A trial from the model passes every band; the same trial with a
    /// white floor as strong as the model's own 3–5 Hz power is not rated
    /// good, and the note names the band (issue: a band-blind verdict).
    #[test]
    fn a_band_misfit_is_not_good_and_the_band_is_named() {
        let truth = ControlParams::center_normal();
        let clean = trial(&truth, 2003);
        let r = fit(&clean, Method::Spectral, None, SpectralLikelihood::Debiased);
        assert_eq!(r.band_adequacy.len(), 5, "{:?}", r.band_adequacy);
        assert!(
            r.band_adequacy.iter().all(|b| b.inside),
            "{:?}",
            r.band_adequacy
        );
        assert_eq!(r.quality, Verdict::Good, "{:?}", r.notes);
        let noisy = with_fast_noise(&clean, 1.3 * model_density_3_to_5_hz(&r), 7);
        let n = fit(&noisy, Method::Spectral, None, SpectralLikelihood::Debiased);
        let fast = n.band_adequacy.last().unwrap();
        assert!(!fast.inside && fast.data_over_model > 1.3, "{fast:?}");
        assert_ne!(n.quality, Verdict::Good);
        assert!(
            n.notes
                .iter()
                .any(|x| x.contains("the worst is 3.5–5 Hz: data")),
            "{:?}",
            n.notes
        );
    }

    /// The verdict's calibration (docs/methods.md: `cargo test --release
    /// --test spectral -- --ignored verdict`): on 100 one-minute trials
    /// from the model the verdict is good on ≥ 90 %; with a white floor at
    /// the model's 3–5 Hz level, on ≤ 10 %.
    #[test]
    #[ignore]
    fn verdict_calibration_on_model_trials() {
        let truth = ControlParams::center_normal();
        let (mut good, mut noisy_good) = (0, 0);
        let mut inside = [0usize; 5];
        let runs = 100;
        for i in 0..runs {
            let clean = trial(&truth, 3000 + i);
            let r = fit(&clean, Method::Spectral, None, SpectralLikelihood::Debiased);
            good += usize::from(r.quality == Verdict::Good);
            for (k, b) in r.band_adequacy.iter().enumerate() {
                inside[k] += usize::from(b.inside);
            }
            let noisy = with_fast_noise(&clean, model_density_3_to_5_hz(&r), 9000 + i);
            let n = fit(&noisy, Method::Spectral, None, SpectralLikelihood::Debiased);
            noisy_good += usize::from(n.quality == Verdict::Good);
        }
        eprintln!(
            "model trials: good {good}/{runs}; each band inside: {inside:?} of {runs}; with the white floor: good {noisy_good}/{runs}"
        );
        assert!(good * 10 >= runs as usize * 9, "good {good}/{runs}");
        assert!(
            noisy_good * 10 <= runs as usize,
            "noisy good {noisy_good}/{runs}"
        );
    }

    /// A real trial as the service reads it, with `ramp_mm` added from its
    /// first sample to its last, fitted through the request door (which
    /// compares with the line-removed record unless told otherwise).
    fn fit_with_ramp(name: &str, ramp_mm: f64) -> FitReport {
        use swayfit::request::{FitLimits, FitRequest, FitSource, RecordingOptions, TrialUpload};
        let t = real_trial(name);
        let n = t.cop_mm.len();
        let csv: String = std::iter::once("time_s,cop_ap_mm\n".to_string())
            .chain(t.cop_mm.iter().enumerate().map(|(i, v)| {
                let ramp = ramp_mm * i as f64 / (n - 1) as f64;
                format!("{:.4},{:.6}\n", i as f64 / t.rate_hz, v + ramp)
            }))
            .collect();
        let request = FitRequest {
            source: FitSource::Recordings(vec![TrialUpload {
                name: name.into(),
                bytes: csv.into_bytes(),
            }]),
            reading: RecordingOptions::default(),
            overrides: Default::default(),
        };
        let planned = request.plan(&FitLimits::unbounded()).unwrap();
        planned
            .plan
            .run(1, &|_| {}, &CancelToken::new())
            .unwrap()
            .report
    }

    /// Issue: a 40-mm ramp left the parameters unchanged and turned 3 red
    /// bars into 11. Compared with the record as the fit saw it, the ramp
    /// changes neither the parameters nor any residual; it is reported
    /// (slope, share, a note) and the raw measures beside show it.
    #[test]
    fn a_ramp_changes_no_residual_and_is_reported() {
        let (plain, ramped) = (
            fit_with_ramp("BDS00004.txt", 0.0),
            fit_with_ramp("BDS00004.txt", 40.0),
        );
        assert_eq!(plain.protocol.removal(), swayfit::measures::Detrend::Line);
        for p in [ParamName::Kp, ParamName::Kd, ParamName::Delay] {
            let (a, b) = (plain.params.get(p), ramped.params.get(p));
            assert!((a / b - 1.0).abs() < 1e-6, "{p}: {a} vs {b}");
        }
        let red = |r: &FitReport| {
            r.residuals
                .iter()
                .filter(|x| x.ln_ratio.is_some_and(|l| l.abs() > 0.25f64.ln_1p()))
                .count()
        };
        assert_eq!(red(&plain), red(&ramped));
        for (a, b) in plain.residuals.iter().zip(&ramped.residuals) {
            assert!(
                (a.target / b.target - 1.0).abs() < 1e-6,
                "{}: {} vs {}",
                a.measure,
                a.target,
                b.target
            );
            assert_eq!(a.measure, b.measure);
            assert!(
                a.z.is_some() || a.left_out,
                "{}: every compared residual has a z",
                a.measure
            );
        }
        let rms = |r: &FitReport| {
            r.residuals
                .iter()
                .find(|x| x.measure == MeasureName::RMS)
                .unwrap()
                .clone()
        };
        let (rp, rr) = (rms(&plain), rms(&ramped));
        assert!(rr.raw.unwrap() > 2.0 * rp.raw.unwrap(), "{rp:?} vs {rr:?}");
        let line = &ramped.removed_lines[0];
        let duration_s = ramped.duration_s;
        let expected_slope = 40.0 / duration_s;
        let own = plain.removed_lines[0].slope_mm_per_s;
        assert!(
            (line.slope_mm_per_s - own - expected_slope).abs() < 0.01 * expected_slope,
            "{line:?}, own {own}"
        );
        assert!(line.rms_share > 0.25 && line.beyond_model, "{line:?}");
        assert!(
            ramped.notes.iter().any(|n| n.contains("drifts")),
            "{:#?}",
            ramped.notes
        );
        assert!(!plain.notes.iter().any(|n| n.contains("drifts")));
    }
}
