//! Monte Carlo validation of estimation from one 60-s trial (spec §11, §13):
//! simulated trials with known truth (four parameter sets, K_I 0.6 and 4,
//! × N trials, the window 120–180 s of a simulation after its burn-in),
//! each fitted by the spectral method under the debiased likelihood (K_I
//! free, the default) and the plain Whittle likelihood (K_I held at the
//! truth), and by the measures method; per fit and parameter: bias and SD
//! of the log estimates, the share more than 25 % off, the coverage of the
//! 95 % intervals the report says to read (spectral: Fisher, or the
//! profile likelihood's where se_log > 0.3 — K_I, mostly; measures: none),
//! how many fits gave a profile and how many of those did not close, and
//! the estimates left at a bound (each flagged in `at_bound`).
//!
//! `cargo run --release --example monte_carlo [-- --trials=30] [--spectral-only]`

use swayfit::fit::{CancelToken, FitInput, FitOptions, Method, Target, Trial, run_fit};
use swayfit::measures::{Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, ParamName, SimConfig, simulate};

#[path = "shared/fitters.rs"]
mod fitters;
use fitters::{FITTERS, Fitter};
const WINDOW_S: (f64, f64) = (120.0, 180.0);

/// Per parameter: log errors and whether the interval covered the truth.
#[derive(Default, Clone)]
struct Tally {
    log_errors: Vec<f64>,
    covered: Vec<bool>,
    failed: usize,
    /// Estimates flagged at a bound of their range.
    at_bound: usize,
    /// Fits whose interval is the profile's, and of those the ones with an
    /// open end (the parameter not determined on that side).
    profiled: usize,
    open: usize,
}

fn trial(truth: &ControlParams, seed: u64) -> Trial {
    let cfg = SimConfig {
        duration_s: WINDOW_S.1,
        seed,
        ..SimConfig::default()
    };
    let sim = simulate(truth, &Body::default(), &cfg).expect("valid parameters");
    assert!(!sim.fell(), "the truth must stand");
    let from = (WINDOW_S.0 * sim.rate_hz) as usize;
    let mut x = sim.cop_ap_mm[from..].to_vec();
    swayfit::measures::remove_mean(&mut x);
    Trial {
        name: format!("seed-{seed}"),
        rate_hz: sim.rate_hz,
        cop_mm: x,
        axis: swayfit::recording::Axis::Ap,
    }
}

fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    (m, sd)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--help") {
        println!("usage: monte_carlo [--trials=N] [--spectral-only]");
        return;
    }
    let trials: u64 = args
        .iter()
        .find_map(|a| a.strip_prefix("--trials=")?.parse().ok())
        .unwrap_or(30);
    let fitters: Vec<Fitter> = if args.iter().any(|a| a == "--spectral-only") {
        FITTERS[..2].to_vec()
    } else {
        FITTERS.to_vec()
    };
    println!(
        "{} trials of {} s per set (window {}–{} s of each simulation)\n",
        trials,
        WINDOW_S.1 - WINDOW_S.0,
        WINDOW_S.0,
        WINDOW_S.1
    );
    println!(
        "| set | fit | parameter | bias | SD of log | > 25 % off | 95 % coverage | profiled (open) | at a bound | fit time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (set, truth) in parameter_sets() {
        let data: Vec<Trial> = (0..trials).map(|i| trial(&truth, 1000 + i)).collect();
        for fitter in &fitters {
            let free = fitter.free();
            let mut tally = vec![Tally::default(); free.len()];
            let seconds: f64 = data
                .iter()
                .map(|t| fit_and_tally(fitter, &truth, t, &free, &mut tally))
                .sum();
            let ms_per_fit = 1000.0 * seconds / data.len() as f64;
            for (name, t) in free.iter().zip(&tally) {
                print_row(set, fitter, *name, t, ms_per_fit);
            }
        }
    }
}

/// The four true sets; K_I = 4 is the level the BDS trials give (spec §13: 1.8–7.5).
fn parameter_sets() -> [(&'static str, ControlParams); 4] {
    let stiff_fast = ControlParams {
        kp: 22.0,
        kd: 5.5,
        delay: 0.14,
        kn: 550.0,
        ..ControlParams::center_normal()
    };
    [
        ("center-normal (ki 0.6)", ControlParams::center_normal()),
        (
            "center-normal, ki 4",
            ControlParams {
                ki: 4.0,
                ..ControlParams::center_normal()
            },
        ),
        ("elderly", ControlParams::elderly()),
        (
            "stiff-fast, ki 4",
            ControlParams {
                ki: 4.0,
                ..stiff_fast
            },
        ),
    ]
}

/// Fits one trial with `fitter` and adds each free parameter's error,
/// interval coverage and bound to its tally; the fit's time, s.
fn fit_and_tally(
    fitter: &Fitter,
    truth: &ControlParams,
    t: &Trial,
    free: &[ParamName],
    tally: &mut [Tally],
) -> f64 {
    let protocol = Protocol::matched(WINDOW_S.1 - WINDOW_S.0, None);
    let m = compute_measures(&t.cop_mm, t.rate_hz, &protocol).expect("measures");
    let target = Target::from_measures(protocol, &m.measures);
    // Fixed parameters (K_I under whittle) at the truth. The measures
    // method fits the 13 measures of the recovery table in docs/methods.md;
    // measures that come out non-positive are left out.
    let opts = fitter.options(FitOptions {
        start: ControlParams {
            ki: truth.ki,
            ..FitOptions::default().start
        },
        ..FitOptions::default()
    });
    let target = match fitter.method {
        Method::Measures => positive_only(target),
        Method::Spectral => target,
    };
    let input = FitInput::Recording {
        trials: std::slice::from_ref(t),
        measures: &target,
    };
    let started = std::time::Instant::now();
    let report = input
        .checked(opts.clone())
        .and_then(|fit| run_fit(&fit, opts.threads, &|_| {}, &CancelToken::new()));
    let seconds = started.elapsed().as_secs_f64();
    for (k, name) in free.iter().enumerate() {
        match &report {
            Ok(r) if r.params.get(*name) > 0.0 => {
                if r.at_bound.contains(name) {
                    tally[k].at_bound += 1;
                }
                let est = r.params.get(*name);
                tally[k].log_errors.push((est / truth.get(*name)).ln());
                if let Some(i) = r.confidence.as_ref().and_then(|c| c.params.get(name)) {
                    let v = truth.get(*name);
                    let covered = match i.profile {
                        Some(p) => {
                            tally[k].profiled += 1;
                            tally[k].open += usize::from(!p.closed());
                            p.covers(v)
                        }
                        None => i.lo <= v && v <= i.hi,
                    };
                    tally[k].covered.push(covered);
                }
            }
            _ => tally[k].failed += 1,
        }
    }
    seconds
}

/// One row of the table: a set, a fit and a parameter.
fn print_row(set: &str, fitter: &Fitter, name: ParamName, t: &Tally, ms_per_fit: f64) {
    let (bias, sd) = stats(&t.log_errors);
    let off = t
        .log_errors
        .iter()
        .filter(|e| e.abs() > 1.25f64.ln())
        .count() as f64
        / t.log_errors.len().max(1) as f64;
    let coverage = if t.covered.is_empty() {
        "–".to_string()
    } else {
        format!(
            "{:.0} %",
            100.0 * t.covered.iter().filter(|c| **c).count() as f64 / t.covered.len() as f64
        )
    };
    println!(
        "| {set} | {} | {name} | {:+.1} % | {:.1} % | {:.0} % | {coverage} | {} ({}) | {} | {:.1} ms{} |",
        fitter.label,
        100.0 * bias,
        100.0 * sd,
        100.0 * off,
        t.profiled,
        t.open,
        t.at_bound,
        ms_per_fit,
        if t.failed > 0 {
            format!(" ({} failed)", t.failed)
        } else {
            String::new()
        }
    );
}

/// The target without DL and P50 (CV ≈ 0.2, docs/methods.md) and any non-positive measure.
fn positive_only(mut t: Target) -> Target {
    use swayfit::measures::MeasureName;
    t.measures
        .retain(|k, m| m.value > 0.0 && !matches!(k, MeasureName::DL | MeasureName::P50));
    t
}
