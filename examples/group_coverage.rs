//! Monte Carlo of the group-effect model (docs/group.md): simulated studies
//! of per-trial log estimates with known effects — 12 subjects × 2
//! conditions × 3 repeats, a condition effect of +10 % or 0 %, a
//! between-subject SD of 15 %, the effect the same for everyone or varying
//! between subjects (SD 5 %), a within-subject repeat SD of 4.5 % beyond
//! each trial's own estimation noise (SE 3–8 %, known to the model, as a
//! fit's interval gives it) — each fitted by `norms::fit_mixed`. Prints per
//! truth how often the 95 % interval of the effect covers it, how often a
//! null effect's interval excludes 1 (the false-positive rate), and the
//! recovered SDs.
//!
//! ```sh
//! cargo run --release --example group_coverage [-- STUDIES [SUBJECTS]]
//! ```

use swayfit::norms::{MixedRow, fit_mixed};

/// SplitMix64 and Box–Muller: a seeded normal stream without a dependency.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

struct Truth {
    effect: f64,
    /// How much the effect differs between subjects (SD of ln).
    effect_sd: f64,
    between_sd: f64,
    within_sd: f64,
}

fn study(rng: &mut Normal, t: &Truth, subjects: usize) -> Vec<MixedRow> {
    let mut rows = Vec::new();
    for s in 0..subjects {
        let u = t.between_sd * rng.next();
        let own_effect = t.effect + t.effect_sd * rng.next();
        for condition in [0.0, 1.0] {
            for _ in 0..3 {
                let se = 0.03 + 0.05 * rng.uniform();
                let y = 1.5f64.ln()
                    + own_effect * condition
                    + u
                    + t.within_sd * rng.next()
                    + se * rng.next();
                rows.push(MixedRow {
                    subject: s,
                    x: vec![1.0, condition],
                    y,
                    known_var: se * se,
                });
            }
        }
    }
    rows
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let studies = args.first().copied().unwrap_or(2000);
    let subjects = args.get(1).copied().unwrap_or(12);
    println!(
        "| true effect | its SD between subjects | studies | 95 % interval covers the truth | interval excludes no change | between-subject SD (true 0.140) median | within-subject SD (true 0.045) median |"
    );
    println!("|---|---|---|---|---|---|---|");
    let cases = [
        ("+10 %", 1.10f64.ln(), 0.0),
        ("0 %", 0.0, 0.0),
        ("+10 %", 1.10f64.ln(), 0.05),
        ("0 %", 0.0, 0.05),
    ];
    for (label, effect, effect_sd) in cases {
        let truth = Truth {
            effect,
            effect_sd,
            between_sd: 1.15f64.ln(),
            within_sd: 0.045,
        };
        let mut rng = Normal(0x5EED ^ effect.to_bits() ^ effect_sd.to_bits());
        let (mut covered, mut excluded, mut n) = (0usize, 0usize, 0usize);
        let (mut between, mut within) = (Vec::new(), Vec::new());
        for _ in 0..studies {
            let Some(f) = fit_mixed(&study(&mut rng, &truth, subjects)) else {
                continue;
            };
            let (lo, hi) = f.interval_95(1);
            n += 1;
            covered += usize::from(lo <= effect && effect <= hi);
            excluded += usize::from(lo > 0.0 || hi < 0.0);
            between.push(f.between_sd);
            within.push(f.within_sd);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "| {label} | {effect_sd} | {n} | {:.1} % | {:.1} % | {:.3} | {:.3} |",
            100.0 * covered as f64 / n as f64,
            100.0 * excluded as f64 / n as f64,
            median(&mut between),
            median(&mut within)
        );
    }
}
