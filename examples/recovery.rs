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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let same_seed = args.iter().any(|a| a == "same-seed");
    let full = args.iter().any(|a| a == "--full");
    let all_measures = args.iter().any(|a| a == "--all-measures");
    let engines: Vec<Engine> = match args
        .iter()
        .find_map(|a| a.strip_prefix("--engine="))
        .unwrap_or(if same_seed { "simulation" } else { "both" })
    {
        "analytic" => vec![Engine::Analytic],
        "simulation" => vec![Engine::Simulation],
        _ => vec![Engine::Analytic, Engine::Simulation],
    };
    let limit: usize = args
        .iter()
        .find_map(|a| a.strip_prefix("--limit=")?.parse().ok())
        .unwrap_or(81);
    let cn = ControlParams::center_normal();
    let free = [
        ParamName::Kp,
        ParamName::Kd,
        ParamName::Delay,
        ParamName::Kn,
    ];
    let levels = [0.9, 1.0, 1.1];
    let mut errors = vec![vec![Vec::new(); 4]; engines.len()];
    let mut evals = vec![0usize; engines.len()];
    let mut secs = vec![0.0; engines.len()];
    let mut count = 0usize;
    println!("| # | engine | true kp kd delay kn | estimated kp kd delay kn | E | evals |");
    println!("|---|---|---|---|---|---|");
    'outer: for a in levels {
        for b in levels {
            for c in levels {
                for d in levels {
                    if count >= limit {
                        break 'outer;
                    }
                    let truth = ControlParams {
                        kp: cn.kp * a,
                        kd: cn.kd * b,
                        delay: cn.delay * c,
                        kn: cn.kn * d,
                        ..cn
                    };
                    let target_seed = 1000 + count as u64;
                    let sim = simulate(
                        &truth,
                        &Body::default(),
                        &SimConfig {
                            seed: target_seed,
                            ..SimConfig::default()
                        },
                    )
                    .expect("valid parameters");
                    let m = compute_measures(&sim.cop_ap_mm, sim.rate_hz, &Protocol::full_record())
                        .expect("800 s");
                    let target = Target::from_measures(Protocol::full_record(), &m.measures);
                    let target = if all_measures {
                        target
                    } else {
                        target.restricted_to(&RELIABLE)
                    };
                    count += 1;
                    for (ei, engine) in engines.iter().enumerate() {
                        let opts = FitOptions {
                            seed: if same_seed { target_seed } else { 1 },
                            profile_kn: !full,
                            engine: Some(*engine),
                            ..FitOptions::default()
                        };
                        let r = fit(&target, &opts).expect("valid fit");
                        for (i, p) in free.iter().enumerate() {
                            errors[ei][i].push((r.params.get(*p) / truth.get(*p) - 1.0).abs());
                        }
                        evals[ei] += r.evaluations;
                        secs[ei] += r.wall_time_s;
                        println!(
                            "| {count} | {} | {:.2} {:.3} {:.4} {:.0} | {:.2} {:.3} {:.4} {:.0} | {:.4} | {} |",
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
            }
        }
    }
    println!(
        "\n{} targets, {} seed, K_N {}, {} measures",
        count,
        if same_seed { "same" } else { "other" },
        if full { "searched" } else { "profiled" },
        if all_measures {
            "all 15"
        } else {
            "13 (no DL, P50)"
        }
    );
    let names: Vec<&str> = engines.iter().map(|e| e.as_str()).collect();
    println!(
        "| parameter | {} |\n|---|{}",
        names
            .iter()
            .map(|n| format!("{n}: mean abs error | {n}: max abs error"))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|---|".repeat(engines.len())
    );
    for (i, p) in free.iter().enumerate() {
        let cells: Vec<String> = errors
            .iter()
            .map(|per_engine| {
                let e = &per_engine[i];
                let mean = e.iter().sum::<f64>() / e.len() as f64;
                let max = e.iter().cloned().fold(0.0, f64::max);
                format!("{:.2}% | {:.2}%", 100.0 * mean, 100.0 * max)
            })
            .collect();
        println!("| {p} | {} |", cells.join(" | "));
    }
    for (ei, name) in names.iter().enumerate() {
        println!(
            "{name}: mean evaluations per fit {:.0}, mean time per fit {:.3} s, {:.3} ms per evaluation",
            evals[ei] as f64 / count as f64,
            secs[ei] / count as f64,
            1000.0 * secs[ei] / evals[ei] as f64
        );
    }
}
