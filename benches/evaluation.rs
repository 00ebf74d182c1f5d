//! The unit of cost of every fit: one 800-s simulation plus the 15 measures.
//! `cargo bench --bench evaluation`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swayfit::measures::{Protocol, compute_measures};
use swayfit::model::{
    Body, ControlParams, NoiseSequence, SimConfig, simulate, simulate_with_noise,
};

fn evaluation(c: &mut Criterion) {
    let p = ControlParams::center_normal();
    let body = Body::default();
    let cfg = SimConfig::default();
    let noise = NoiseSequence::generate(cfg.seed, cfg.steps());
    let sim = simulate_with_noise(&p, &body, &cfg, &noise).unwrap();
    let full = Protocol::full_record();
    let sixty = &sim.cop_ap_mm[..6000];

    c.bench_function("noise_800s", |b| {
        b.iter(|| NoiseSequence::generate(black_box(7), 80_000))
    });
    c.bench_function("simulate_800s_cached_noise", |b| {
        b.iter(|| simulate_with_noise(black_box(&p), &body, &cfg, &noise).unwrap())
    });
    c.bench_function("simulate_800s_with_noise", |b| {
        b.iter(|| simulate(black_box(&p), &body, &cfg).unwrap())
    });
    c.bench_function("measures_800s_full_record", |b| {
        b.iter(|| compute_measures(black_box(&sim.cop_ap_mm), 100.0, &full).unwrap())
    });
    c.bench_function("measures_800s_matched_60s", |b| {
        let m = Protocol::matched(60.0, None);
        b.iter(|| compute_measures(black_box(&sim.cop_ap_mm), 100.0, &m).unwrap())
    });
    c.bench_function("measures_60s_full_record", |b| {
        b.iter(|| compute_measures(black_box(sixty), 100.0, &full).unwrap())
    });
    c.bench_function("evaluation_800s_full_record", |b| {
        b.iter(|| {
            let s = simulate_with_noise(black_box(&p), &body, &cfg, &noise).unwrap();
            compute_measures(&s.cop_ap_mm, 100.0, &full).unwrap()
        })
    });
}

criterion_group!(benches, evaluation);
criterion_main!(benches);
