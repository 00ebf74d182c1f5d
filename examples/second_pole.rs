//! The noise torque's second pole τ₂ (docs/model.md), validated two ways.
//!
//! 1. Monte Carlo with known truth (`--trials=N`, default 100): 60-s
//!    windows of simulations of center-normal with K_I 4 at τ₂ = 0 and at
//!    τ₂ = 0.045 s, each through a lab's 10-Hz zero-lag 4th-order
//!    Butterworth (as BDS's), fitted with the default free set plus τ₂.
//!    Per parameter: bias and SD of the log estimates and the coverage of
//!    the interval the report says to read; per set: how often the test
//!    against τ₂ = 0 rejects at 5 % (its size at τ₂ = 0, its power at
//!    0.045) and how often τ₂ was left out at a bound.
//! 2. With `--real DIR` (BDS trial files and `BDSinfoCOP.txt`, or the
//!    repository's `BDSinfo_subset.tsv`): every firm-surface trial fitted
//!    without and with τ₂ — the median mean(I/Ē) per band (the fitted
//!    band, then the expected spectrum beyond it), the median ln(model /
//!    recording) of the measures, and τ_d's within-cell repeat SD (subject
//!    × vision, three repeats) — and the share of foam trials where τ₂ ran
//!    to its bound and was left out.
//!
//! ```sh
//! cargo run --release --example second_pole [-- --trials=100]
//! cargo run --release --example second_pole -- --real ../shared/data/real/bds
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use swayfit::fit::{CancelToken, FitInput, FitOptions, FitReport, Method, Target, Trial, run_fit};
use swayfit::measures::{LabFilter, LabFilterForm, MeasureName, Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, ParamName, SimConfig, TAU2_START_S, simulate};
use swayfit::request::FitOverrides;

#[path = "shared/files.rs"]
mod files;
use files::median;

const WINDOW_S: (f64, f64) = (120.0, 180.0);
const LAB_LOWPASS_HZ: f64 = 10.0;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--help") {
        println!("usage: second_pole [--trials=N] | --real DIR");
        return Ok(());
    }
    match args.iter().position(|a| a == "--real") {
        Some(i) => real(Path::new(args.get(i + 1).ok_or("--real needs DIR")?)),
        None => {
            let trials = args
                .iter()
                .find_map(|a| a.strip_prefix("--trials=")?.parse().ok())
                .unwrap_or(100);
            monte_carlo(trials);
            Ok(())
        }
    }
}

/// The default free set with τ₂.
fn free_with_tau2() -> Vec<ParamName> {
    let mut free = FitOptions::default_free(Method::Spectral, Default::default());
    free.push(ParamName::Tau2);
    free
}

// ---------------------------------------------------------------- Monte Carlo

/// A 4th-order Butterworth low-pass (two bilinear biquads) run forward and
/// backward: the zero-lag form a lab's software applies.
fn zero_lag_butterworth(x: &mut [f64], cutoff_hz: f64, rate_hz: f64) {
    let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    for q in [0.541_196_100_146_197, 1.306_562_964_876_376_6] {
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        let (a1, a2) = (2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm);
        // Direct form I, starting at rest on the first sample (DC gain 1).
        let pass = |x: &mut dyn Iterator<Item = &mut f64>| {
            let mut state: Option<[f64; 4]> = None; // x₋₁, x₋₂, y₋₁, y₋₂
            for v in x {
                let [x1, x2, y1, y2] = state.unwrap_or([*v; 4]);
                let y = b0 * (*v + 2.0 * x1 + x2) - a1 * y1 - a2 * y2;
                state = Some([*v, x1, y, y1]);
                *v = y;
            }
        };
        pass(&mut x.iter_mut());
        pass(&mut x.iter_mut().rev());
    }
}

fn simulated_trial(truth: &ControlParams, seed: u64) -> Trial {
    let cfg = SimConfig {
        duration_s: WINDOW_S.1,
        seed,
        ..SimConfig::default()
    };
    let sim = simulate(truth, &Body::default(), &cfg).expect("valid parameters");
    assert!(!sim.fell(), "the truth must stand");
    let mut x = sim.cop_ap_mm;
    zero_lag_butterworth(&mut x, LAB_LOWPASS_HZ, sim.rate_hz);
    let from = (WINDOW_S.0 * sim.rate_hz) as usize;
    let mut x = x[from..].to_vec();
    swayfit::measures::remove_mean(&mut x);
    Trial {
        name: format!("seed-{seed}"),
        rate_hz: sim.rate_hz,
        cop_mm: x,
        axis: swayfit::recording::Axis::Ap,
    }
}

fn fit_simulated(t: &Trial) -> Result<FitReport, String> {
    let protocol = Protocol::matched(WINDOW_S.1 - WINDOW_S.0, Some(LAB_LOWPASS_HZ));
    let m = compute_measures(&t.cop_mm, t.rate_hz, &protocol).map_err(|e| e.to_string())?;
    let target = Target::from_measures(protocol, &m.measures);
    let opts = FitOptions {
        free: free_with_tau2(),
        start: ControlParams {
            tau2: TAU2_START_S,
            ..FitOptions::default().start
        },
        lab_filter: LabFilter::declared(LAB_LOWPASS_HZ, 4, LabFilterForm::ZeroLag).ok(),
        ..FitOptions::default()
    };
    let input = FitInput::Recording {
        trials: std::slice::from_ref(t),
        measures: &target,
    };
    input
        .checked(opts.clone())
        .and_then(|fit| run_fit(&fit, 1, &|_| {}, &CancelToken::new()))
        .map_err(|e| e.to_string())
}

fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    (m, sd)
}

fn monte_carlo(trials: u64) {
    println!(
        "{trials} trials of {} s per set, 10-Hz zero-lag Butterworth, free {:?}\n",
        WINDOW_S.1 - WINDOW_S.0,
        free_with_tau2()
            .iter()
            .map(|p| p.as_str())
            .collect::<Vec<_>>()
    );
    println!("| truth τ₂ | parameter | bias | SD of log | 95 % coverage |");
    println!("|---|---|---|---|---|");
    let mut summary = Vec::new();
    for tau2 in [0.0, 0.045] {
        let truth = ControlParams {
            ki: 4.0,
            tau2,
            ..ControlParams::center_normal()
        };
        let mut errors: BTreeMap<ParamName, Vec<f64>> = BTreeMap::new();
        let mut covered: BTreeMap<ParamName, Vec<bool>> = BTreeMap::new();
        let (mut rejected, mut left_out, mut failed, mut seconds) = (0, 0, 0, 0.0);
        for i in 0..trials {
            let t = simulated_trial(&truth, 5000 + i);
            let started = std::time::Instant::now();
            let r = match fit_simulated(&t) {
                Ok(r) => r,
                Err(_) => {
                    failed += 1;
                    continue;
                }
            };
            seconds += started.elapsed().as_secs_f64();
            let test = r.tau2_test.expect("τ₂ free: the test is in the result");
            rejected += usize::from(test.p_value < 0.05);
            left_out += usize::from(!test.kept);
            for name in free_with_tau2() {
                let v = truth.get(name);
                if v <= 0.0 || (name == ParamName::Tau2 && !test.kept) {
                    continue;
                }
                errors
                    .entry(name)
                    .or_default()
                    .push((r.params.get(name) / v).ln());
                if let Some(i) = r.confidence.as_ref().and_then(|c| c.params.get(&name)) {
                    let (lo, hi, _) = i.to_read();
                    let inside = lo.is_none_or(|lo| lo <= v) && hi.is_none_or(|hi| v <= hi);
                    covered.entry(name).or_default().push(inside);
                }
            }
        }
        for (name, e) in &errors {
            let (bias, sd) = stats(e);
            let c = covered.get(name).map_or(String::from("–"), |c| {
                format!(
                    "{:.0} %",
                    100.0 * c.iter().filter(|x| **x).count() as f64 / c.len().max(1) as f64
                )
            });
            println!(
                "| {tau2} s | {name} | {:+.1} % | {:.1} % | {c} |",
                100.0 * bias,
                100.0 * sd
            );
        }
        let fitted = (trials as usize - failed).max(1);
        summary.push(format!(
            "| {tau2} s | {:.1} % | {:.1} % | {failed} | {:.1} ms |",
            100.0 * rejected as f64 / fitted as f64,
            100.0 * left_out as f64 / fitted as f64,
            1000.0 * seconds / fitted as f64
        ));
    }
    println!(
        "\n| truth τ₂ | test rejects τ₂ = 0 at 5 % | τ₂ left out at a bound | failed | fit time |"
    );
    println!("|---|---|---|---|---|");
    summary.iter().for_each(|s| println!("{s}"));
}

// ---------------------------------------------------------------- real trials

/// (trial, subject, vision, surface) of the info table's rows.
fn info(dir: &Path) -> Result<Vec<(String, String, String, String)>, String> {
    let table = ["BDSinfoCOP.txt", "BDSinfo_subset.tsv"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.exists())
        .ok_or("no BDSinfoCOP.txt or BDSinfo_subset.tsv in DIR")?;
    let text = std::fs::read_to_string(&table).map_err(|e| e.to_string())?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            (c.len() > 3).then(|| (c[0].into(), c[1].into(), c[2].into(), c[3].into()))
        })
        .collect())
}

fn fit_file(path: &Path, tau2: bool) -> Result<FitReport, String> {
    fit_files(&[path.to_path_buf()], tau2)
}

/// One fit of `paths` under the default options, with τ₂ free if `tau2`.
fn fit_files(paths: &[PathBuf], tau2: bool) -> Result<FitReport, String> {
    files::fit_files(
        paths,
        FitOverrides {
            free: tau2.then(free_with_tau2),
            ..FitOverrides::default()
        },
    )
}

const BANDS_HZ: [(f64, f64); 6] = [
    (0.0, 0.1),
    (0.1, 1.0),
    (1.0, 3.0),
    (3.0, 5.0),
    (5.0, 7.0),
    (7.0, 9.0),
];

/// mean(I/Ē) in each band: the fitted lines, then the bins beyond the band.
fn band_ratios(r: &FitReport) -> Vec<f64> {
    let Some(s) = r.spectra.first() else {
        return vec![f64::NAN; BANDS_HZ.len()];
    };
    let mut lines: Vec<(f64, f64)> = s
        .freqs_hz
        .iter()
        .zip(s.periodogram_mm2_per_hz.iter().zip(&s.model_mm2_per_hz))
        .map(|(f, (i, e))| (*f, i / e))
        .collect();
    if let Some(b) = &s.beyond_band {
        for (k, f) in b.freqs_hz.iter().enumerate() {
            let ratio = b.periodogram_mm2_per_hz[k] / b.model_mm2_per_hz[k];
            lines.extend(std::iter::repeat_n((*f, ratio), b.lines[k]));
        }
    }
    BANDS_HZ
        .iter()
        .map(|(lo, hi)| {
            let v: Vec<f64> = lines
                .iter()
                .filter(|(f, _)| f >= lo && f < hi)
                .map(|(_, x)| *x)
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        })
        .collect()
}

fn real(dir: &Path) -> Result<(), String> {
    let rows = info(dir)?;
    let path = |t: &str| -> Option<PathBuf> {
        [
            dir.join(format!("{t}.txt")),
            dir.join("..").join(format!("{t}.txt")),
        ]
        .into_iter()
        .find(|p| p.exists())
    };
    let mut firm: Vec<(String, String, FitReport, FitReport)> = Vec::new();
    let (mut foam, mut foam_left_out) = (0, 0);
    for (trial, subject, vision, surface) in &rows {
        let Some(p) = path(trial) else { continue };
        let with = fit_file(&p, true)?;
        if surface.eq_ignore_ascii_case("foam") {
            foam += 1;
            foam_left_out += usize::from(with.tau2_test.is_some_and(|t| !t.kept));
            continue;
        }
        let without = fit_file(&p, false)?;
        firm.push((format!("{subject}|{vision}"), trial.clone(), without, with));
    }
    println!(
        "{} firm-surface trials; foam: τ₂ left out at a bound on {foam_left_out} of {foam}\n",
        firm.len()
    );
    let kept = firm
        .iter()
        .filter(|(.., w)| w.tau2_test.is_some_and(|t| t.kept))
        .count();
    let rejects = firm
        .iter()
        .filter(|(.., w)| w.tau2_test.is_some_and(|t| t.p_value < 0.05))
        .count();
    let tau2s: Vec<f64> = firm.iter().map(|(.., w)| w.params.tau2).collect();
    let gains: Vec<f64> = firm
        .iter()
        .filter_map(|(.., w)| w.tau2_test.map(|t| t.two_delta_log_likelihood / 2.0))
        .collect();
    println!(
        "τ₂ kept on {kept} of {}, test rejects τ₂ = 0 on {rejects}; median τ₂ {:.1} ms (kept ones), median log-likelihood gain {:.1}\n",
        firm.len(),
        1000.0 * median(tau2s.into_iter().filter(|t| *t > 0.0).collect()),
        median(gains)
    );
    println!("| band, Hz | median mean(I/Ē) without τ₂ | with τ₂ |");
    println!("|---|---|---|");
    for (k, (lo, hi)) in BANDS_HZ.iter().enumerate() {
        let col = |w: bool| {
            median(
                firm.iter()
                    .map(|(_, _, a, b)| band_ratios(if w { b } else { a })[k])
                    .collect(),
            )
        };
        println!("| {lo}–{hi} | {:.2} | {:.2} |", col(false), col(true));
    }
    println!("\n| measure | median ln(model/recording) without τ₂ | with τ₂ |");
    println!("|---|---|---|");
    for m in MeasureName::ALL {
        let col = |w: bool| {
            median(
                firm.iter()
                    .filter_map(|(_, _, a, b)| {
                        let r = if w { b } else { a };
                        r.residuals.iter().find(|x| x.measure == m)?.ln_ratio
                    })
                    .collect(),
            )
        };
        println!(
            "| {} | {:+.3} | {:+.3} |",
            m.as_str(),
            col(false),
            col(true)
        );
    }
    // One τ₂ per subject: a joint fit of the subject's firm trials, each
    // trial's own fit holding τ₂ at it.
    let mut by_subject: BTreeMap<String, Vec<(String, PathBuf)>> = BTreeMap::new();
    for (cell, trial, ..) in &firm {
        let subject = cell.split('|').next().unwrap_or_default().to_string();
        if let Some(p) = path(trial) {
            by_subject
                .entry(subject)
                .or_default()
                .push((cell.clone(), p));
        }
    }
    let mut shared: BTreeMap<String, ControlParams> = BTreeMap::new();
    let mut shared_tau2 = Vec::new();
    for files in by_subject.values() {
        let paths: Vec<PathBuf> = files.iter().map(|(_, p)| p.clone()).collect();
        let r = fit_files(&paths, true)?;
        shared_tau2.push(r.params.tau2);
        for t in &r.trials {
            shared.insert(t.trial.clone(), t.params);
        }
    }
    println!(
        "\nτ₂ shared per subject ({} subjects): median {:.1} ms, range {:.1}–{:.1} ms\n",
        shared_tau2.len(),
        1000.0 * median(shared_tau2.clone()),
        1000.0 * shared_tau2.iter().copied().fold(f64::INFINITY, f64::min),
        1000.0 * shared_tau2.iter().copied().fold(0.0, f64::max)
    );
    println!(
        "| parameter | repeat SD of ln (ICC), without τ₂ | τ₂ per trial | τ₂ shared per subject |"
    );
    println!("|---|---|---|---|");
    for name in [
        ParamName::Kp,
        ParamName::Kd,
        ParamName::Delay,
        ParamName::Kn,
    ] {
        let column = |estimate: &dyn Fn(&str, &FitReport, &FitReport) -> Option<f64>| {
            let mut cells: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
            for (cell, trial, a, b) in &firm {
                if let Some(v) = estimate(trial, a, b) {
                    cells.entry(cell).or_default().push(v.ln());
                }
            }
            repeat_sd_and_icc(&cells)
        };
        let without = column(&|_, a, _| Some(a.params.get(name)));
        let per_trial = column(&|_, _, b| Some(b.params.get(name)));
        let joint = column(&|trial, _, _| {
            let p = path(trial)?;
            shared.get(&p.display().to_string()).map(|q| q.get(name))
        });
        let cell = |(sd, icc): (f64, f64)| format!("{:.1} % ({icc:.2})", 100.0 * sd);
        println!(
            "| {name} | {} | {} | {} |",
            cell(without),
            cell(per_trial),
            cell(joint)
        );
    }
    Ok(())
}

/// The pooled within-cell SD of the logs and ICC(1) over the cells.
fn repeat_sd_and_icc(cells: &BTreeMap<&str, Vec<f64>>) -> (f64, f64) {
    let groups: Vec<&Vec<f64>> = cells.values().filter(|v| v.len() > 1).collect();
    let all: Vec<f64> = groups.iter().flat_map(|v| v.iter().copied()).collect();
    let grand = all.iter().sum::<f64>() / all.len().max(1) as f64;
    let (mut ssw, mut ssb, mut dfw) = (0.0, 0.0, 0.0);
    for v in &groups {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        ssw += v.iter().map(|x| (x - m).powi(2)).sum::<f64>();
        ssb += v.len() as f64 * (m - grand).powi(2);
        dfw += v.len() as f64 - 1.0;
    }
    let msw = ssw / dfw.max(1.0);
    let msb = ssb / (groups.len() as f64 - 1.0).max(1.0);
    let k = all.len() as f64 / groups.len().max(1) as f64;
    (msw.sqrt(), (msb - msw) / (msb + (k - 1.0) * msw))
}
