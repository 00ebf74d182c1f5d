//! Expected measures (spec §12) against the mean of long simulations, for
//! three parameter sets and the three protocols: the agreement table in docs/methods.md.
//!
//! `cargo run --release --example expected_agreement [-- SIMULATIONS]` (default 40 × 800 s)

use swayfit::measures::{MeasureName, Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, SimConfig, simulate};
use swayfit::spectral::expected_measures;

/// Measures held to 2 % (or 3 SE); the rest (approximations) to 10 %.
const TIGHT: [MeasureName; 10] = [
    MeasureName::MD,
    MeasureName::RMS,
    MeasureName::MV,
    MeasureName::RMSV,
    MeasureName::MFREQ,
    MeasureName::POWER,
    MeasureName::CFREQ,
    MeasureName::FREQD,
    MeasureName::DS,
    MeasureName::DL,
];

fn parameter_sets() -> Vec<(&'static str, ControlParams)> {
    vec![
        ("center-normal", ControlParams::center_normal()),
        ("elderly", ControlParams::elderly()),
        (
            "stiff, slow (K_P 20, K_D 6, τ_d 0.15)",
            ControlParams {
                kp: 20.0,
                kd: 6.0,
                delay: 0.15,
                ..ControlParams::center_normal()
            },
        ),
    ]
}

fn protocols() -> Vec<(&'static str, Protocol)> {
    vec![
        ("full-record", Protocol::full_record()),
        ("prieto1996", Protocol::prieto1996()),
        ("matched 60 s", Protocol::matched(60.0, None)),
    ]
}

/// Per protocol, per measure: the simulated values of every seed.
fn simulate_measures(p: &ControlParams, sims: u64, protocols: &[Protocol]) -> Vec<Vec<Vec<f64>>> {
    let run = |seeds: Vec<u64>| {
        let mut out = vec![vec![Vec::new(); 15]; protocols.len()];
        for seed in seeds {
            let cfg = SimConfig {
                seed,
                ..SimConfig::default()
            };
            let s = simulate(p, &Body::default(), &cfg).expect("a stable parameter set");
            for (pi, proto) in protocols.iter().enumerate() {
                let m = compute_measures(&s.cop_ap_mm, s.rate_hz, proto).expect("800-s record");
                for (i, name) in MeasureName::ALL.iter().enumerate() {
                    out[pi][i].push(m.measures.get(*name));
                }
            }
        }
        out
    };
    let (even, odd): (Vec<u64>, Vec<u64>) = (1..=sims).partition(|s| s % 2 == 0);
    let (a, b) = std::thread::scope(|sc| {
        let h = sc.spawn(|| run(even));
        let b = run(odd);
        (h.join().expect("worker thread"), b)
    });
    a.into_iter()
        .zip(b)
        .map(|(pa, pb)| {
            pa.into_iter()
                .zip(pb)
                .map(|(mut x, y)| {
                    x.extend(y);
                    x
                })
                .collect()
        })
        .collect()
}

fn main() {
    let sims: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let protos = protocols();
    let plain: Vec<Protocol> = protos.iter().map(|(_, p)| *p).collect();
    println!(
        "Expected (spec §12) vs the mean of {sims} simulations of 800 s (± its standard error).\n"
    );
    println!("| parameters | protocol | measure | expected | simulated | difference | within |");
    println!("|---|---|---|---|---|---|---|");
    let mut failures = 0;
    for (label, p) in parameter_sets() {
        let simulated = simulate_measures(&p, sims, &plain);
        for (pi, (pname, proto)) in protos.iter().enumerate() {
            let e = expected_measures(&p, &Body::default(), proto, 800.0)
                .expect("a stable parameter set")
                .measures;
            for (i, name) in MeasureName::ALL.iter().enumerate() {
                let v = &simulated[pi][i];
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
                let se = sd / n.sqrt();
                let exp = e.get(*name);
                let diff = exp / mean - 1.0;
                let tight = TIGHT.contains(name);
                let ok = if tight {
                    diff.abs() <= 0.02 || (exp - mean).abs() <= 3.0 * se
                } else {
                    diff.abs() <= 0.10
                };
                if !ok {
                    failures += 1;
                }
                println!(
                    "| {label} | {pname} | {name} | {exp:.4} | {mean:.4} ± {se:.4} | {:+.1} % | {} |",
                    100.0 * diff,
                    match (ok, tight) {
                        (true, true) => "2 % / 3 SE",
                        (true, false) => "10 %",
                        (false, _) => "**no**",
                    }
                );
            }
        }
    }
    println!("\n{failures} rows outside their tolerance.");
}
