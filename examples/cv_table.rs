//! CV of every measure over independent seeds at centre-normal (spec §9).
//! `cargo run --release --example cv_table [-- SEEDS]`

use swayfit::measures::{MeasureName, Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, SimConfig, simulate};

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    let p = ControlParams::center_normal();
    let protocols = [Protocol::full_record(), Protocol::prieto1996()];
    let mut values = vec![vec![Vec::new(); 15]; protocols.len()];
    for seed in 1..=seeds {
        let cfg = SimConfig {
            seed,
            ..SimConfig::default()
        };
        let s = simulate(&p, &Body::default(), &cfg).expect("centre-normal is stable");
        for (pi, proto) in protocols.iter().enumerate() {
            let m = compute_measures(&s.cop_ap_mm, s.rate_hz, proto).expect("800-s record");
            for (i, name) in MeasureName::ALL.iter().enumerate() {
                values[pi][i].push(m.measures.get(*name));
            }
        }
    }
    println!("| measure | unit | mean (full-record) | CV full-record | CV prieto1996 |");
    println!("|---|---|---|---|---|");
    for (i, name) in MeasureName::ALL.iter().enumerate() {
        let stats = |v: &[f64]| {
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            (mean, sd / mean)
        };
        let (mean, cv_full) = stats(&values[0][i]);
        let (_, cv_prieto) = stats(&values[1][i]);
        println!(
            "| {name} | {} | {mean:.4} | {cv_full:.3} | {cv_prieto:.3} |",
            name.unit()
        );
    }
    println!("\n{seeds} seeds × 800 s, centre-normal parameters.");
}
