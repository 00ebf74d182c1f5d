//! Recovery of known parameters (spec §9): 81 targets with K_P, K_D, τ_d, K_N
//! each at 90/100/110% of centre-normal, full-record measures of an 800-s
//! simulation, fitted from centre-normal.
//! `cargo run --release --example recovery [-- same-seed|other-seed] [--full] [--engine=E]`
//! `same-seed` fits with the target's own seed (isolates the optimiser);
//! `other-seed` (default) with another seed, as with real data. `--full`
//! searches K_N too instead of solving it in closed form. The target holds the
//! 13 measures other than DL and P50 unless `--all-measures`. `--engine=`
//! `analytic`, `simulation` or `both` (default: both side by side; same-seed
//! only means something for simulation).

use swayfit::fit::{Engine, FitOptions, Target, fit};
use swayfit::measures::MeasureName::{self, *};
use swayfit::measures::{Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, ParamName, SimConfig, simulate};

/// All but DL and full-record P50, whose seed-to-seed CV is ~0.2 (the CV table in docs/methods.md).
const RELIABLE: [MeasureName; 13] = [
    MD, RMS, MAXD, MV, RMSV, MFREQ, POWER, P95, CFREQ, FREQD, DS, TC, XC,
];

/// The command line's choices.
struct Args {
    same_seed: bool,
    full: bool,
    all_measures: bool,
    engines: Vec<Engine>,
    limit: usize,
}

impl Args {
    fn parse() -> Self {
        let args: Vec<String> = std::env::args().collect();
        let same_seed = args.iter().any(|a| a == "same-seed");
        let engines = match args
            .iter()
            .find_map(|a| a.strip_prefix("--engine="))
            .unwrap_or(if same_seed { "simulation" } else { "both" })
        {
            "analytic" => vec![Engine::Analytic],
            "simulation" => vec![Engine::Simulation],
            _ => vec![Engine::Analytic, Engine::Simulation],
        };
        Args {
            same_seed,
            full: args.iter().any(|a| a == "--full"),
            all_measures: args.iter().any(|a| a == "--all-measures"),
            engines,
            limit: args
                .iter()
                .find_map(|a| a.strip_prefix("--limit=")?.parse().ok())
                .unwrap_or(81),
        }
    }
}

const FREE: [ParamName; 4] = [
    ParamName::Kp,
    ParamName::Kd,
    ParamName::Delay,
    ParamName::Kn,
];

/// The 81 true sets: K_P, K_D, τ_d, K_N each at 90/100/110 % of centre-normal.
fn truths() -> Vec<ControlParams> {
    let cn = ControlParams::center_normal();
    let levels = [0.9, 1.0, 1.1];
    let mut out = Vec::new();
    for a in levels {
        for b in levels {
            for c in levels {
                for d in levels {
                    out.push(ControlParams {
                        kp: cn.kp * a,
                        kd: cn.kd * b,
                        delay: cn.delay * c,
                        kn: cn.kn * d,
                        ..cn
                    });
                }
            }
        }
    }
    out
}

/// The full-record measures of an 800-s simulation of `truth` with `seed`.
fn target_of(truth: &ControlParams, seed: u64, all_measures: bool) -> Target {
    let sim = simulate(
        truth,
        &Body::default(),
        &SimConfig {
            seed,
            ..SimConfig::default()
        },
    )
    .expect("valid parameters");
    let m = compute_measures(&sim.cop_ap_mm, sim.rate_hz, &Protocol::full_record()).expect("800 s");
    let target = Target::from_measures(Protocol::full_record(), &m.measures);
    if all_measures {
        target
    } else {
        target.restricted_to(&RELIABLE)
    }
}

/// Per engine: each free parameter's absolute relative errors, evaluations and seconds.
struct Tally {
    errors: Vec<Vec<f64>>,
    evaluations: usize,
    seconds: f64,
}

fn main() {
    let args = Args::parse();
    let mut tallies: Vec<Tally> = args
        .engines
        .iter()
        .map(|_| Tally {
            errors: vec![Vec::new(); FREE.len()],
            evaluations: 0,
            seconds: 0.0,
        })
        .collect();
    println!("| # | engine | true kp kd delay kn | estimated kp kd delay kn | E | evals |");
    println!("|---|---|---|---|---|---|");
    let truths = truths();
    let count = truths.len().min(args.limit);
    for (i, truth) in truths.iter().take(count).enumerate() {
        let target_seed = 1000 + i as u64;
        let target = target_of(truth, target_seed, args.all_measures);
        for (engine, tally) in args.engines.iter().zip(&mut tallies) {
            let opts = FitOptions {
                seed: if args.same_seed { target_seed } else { 1 },
                profile_kn: !args.full,
                engine: Some(*engine),
                ..FitOptions::default()
            };
            let r = fit(&target, &opts).expect("valid fit");
            for (j, p) in FREE.iter().enumerate() {
                tally.errors[j].push((r.params.get(*p) / truth.get(*p) - 1.0).abs());
            }
            tally.evaluations += r.evaluations;
            tally.seconds += r.wall_time_s;
            println!(
                "| {} | {} | {:.2} {:.3} {:.4} {:.0} | {:.2} {:.3} {:.4} {:.0} | {:.4} | {} |",
                i + 1,
                engine.as_str(),
                truth.kp,
                truth.kd,
                truth.delay,
                truth.kn,
                r.params.kp,
                r.params.kd,
                r.params.delay,
                r.params.kn,
                r.objective,
                r.evaluations
            );
        }
    }
    print_summary(&args, &tallies, count);
}

/// The error table per parameter and engine, and the cost per fit.
fn print_summary(args: &Args, tallies: &[Tally], count: usize) {
    println!(
        "\n{} targets, {} seed, K_N {}, {} measures",
        count,
        if args.same_seed { "same" } else { "other" },
        if args.full { "searched" } else { "profiled" },
        if args.all_measures {
            "all 15"
        } else {
            "13 (no DL, P50)"
        }
    );
    let names: Vec<&str> = args.engines.iter().map(|e| e.as_str()).collect();
    println!(
        "| parameter | {} |\n|---|{}",
        names
            .iter()
            .map(|n| format!("{n}: mean abs error | {n}: max abs error"))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|---|".repeat(names.len())
    );
    for (i, p) in FREE.iter().enumerate() {
        let cells: Vec<String> = tallies
            .iter()
            .map(|t| {
                let e = &t.errors[i];
                let mean = e.iter().sum::<f64>() / e.len() as f64;
                let max = e.iter().cloned().fold(0.0, f64::max);
                format!("{:.2}% | {:.2}%", 100.0 * mean, 100.0 * max)
            })
            .collect();
        println!("| {p} | {} |", cells.join(" | "));
    }
    for (name, t) in names.iter().zip(tallies) {
        println!(
            "{name}: mean evaluations per fit {:.0}, mean time per fit {:.3} s, {:.3} ms per evaluation",
            t.evaluations as f64 / count as f64,
            t.seconds / count as f64,
            1000.0 * t.seconds / t.evaluations as f64
        );
    }
}
