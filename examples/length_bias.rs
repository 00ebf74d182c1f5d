//! Where one trial's measure falls from its expectation under a true model,
//! by record length: the Monte Carlo behind the residual table's "not
//! interpretable at this length" (spec §7, §12). For each parameter set and
//! length, simulated trials (past 20 s of settling) are measured as a
//! recording's fit compares them (full record, least-squares line removed);
//! per measure it prints the median over the mean (where a typical trial
//! lies from the expectation) and the share of trials ≤ 0 (left out of a
//! comparison, as a recording's would be).
//!
//! ```sh
//! cargo run --release --example length_bias [-- TRIALS]
//! ```
//! docs/methods.md keeps the table; `fit::LENGTH_BIASED_BELOW_S` holds the
//! lengths it gives.

use swayfit::measures::{Detrend, MeasureName, Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, SimConfig, simulate};

const LENGTHS_S: [f64; 5] = [30.0, 60.0, 120.0, 300.0, 600.0];
const SETTLE_S: f64 = 20.0;

fn sets() -> Vec<(&'static str, ControlParams)> {
    let cn = ControlParams::center_normal();
    vec![
        ("centre-normal", cn),
        ("elderly", ControlParams::elderly()),
        (
            // BDS00001's default fit (docs/methods.md): K_I 2.7, K_D high.
            "BDS-like",
            ControlParams {
                kp: 17.27,
                kd: 7.41,
                ki: 2.67,
                delay: 0.144,
                kn: 979.0,
                ..cn
            },
        ),
        (
            "stiff",
            ControlParams {
                kp: 20.0,
                kd: 6.0,
                delay: 0.15,
                ..cn
            },
        ),
    ]
}

fn main() {
    let trials: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let protocol = Protocol {
        detrend: Some(Detrend::Line),
        ..Protocol::full_record()
    };
    println!(
        "| measure | set | {} |",
        LENGTHS_S.map(|t| format!("{t:.0} s")).join(" | ")
    );
    println!("|---|---|{}", "---|".repeat(LENGTHS_S.len()));
    let mut rows = vec![Vec::new(); MeasureName::ALL.len()];
    for (set, p) in sets() {
        for (li, &length_s) in LENGTHS_S.iter().enumerate() {
            let mut values = vec![Vec::new(); MeasureName::ALL.len()];
            for seed in 1..=trials {
                let cfg = SimConfig {
                    seed,
                    duration_s: length_s + SETTLE_S,
                    ..SimConfig::default()
                };
                let Ok(s) = simulate(&p, &Body::default(), &cfg) else {
                    continue;
                };
                if s.fell() {
                    continue;
                }
                let settle = (SETTLE_S * s.rate_hz).round() as usize;
                let Ok(m) = compute_measures(&s.cop_ap_mm[settle..], s.rate_hz, &protocol) else {
                    continue;
                };
                for (i, name) in MeasureName::ALL.iter().enumerate() {
                    values[i].push(m.measures.get(*name));
                }
            }
            for (i, v) in values.iter_mut().enumerate() {
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                v.sort_by(f64::total_cmp);
                let median = v[v.len() / 2];
                let non_positive = v.iter().filter(|x| **x <= 0.0).count() as f64 / n;
                if li == 0 {
                    rows[i].push(format!("| {} | {set} |", MeasureName::ALL[i]));
                }
                let last = rows[i].last_mut().expect("pushed above");
                last.push_str(&format!(
                    " {:.2} / {:.0} % |",
                    median / mean,
                    100.0 * non_positive
                ));
            }
        }
    }
    for r in rows.iter().flatten() {
        println!("{r}");
    }
}
