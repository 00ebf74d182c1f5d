//! One standard fit, and replicates in parallel vs in sequence.
//! `cargo bench --bench fit`

use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Instant;
use swayfit::fit::{FitOptions, Target, fit};
use swayfit::measures::{Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, SimConfig, simulate};

fn target(duration_s: f64) -> Target {
    let c = ControlParams::center_normal();
    let truth = ControlParams {
        kp: c.kp * 1.1,
        kd: c.kd * 0.9,
        delay: c.delay * 1.1,
        kn: c.kn * 0.9,
        ..c
    };
    let cfg = SimConfig {
        seed: 5,
        duration_s,
        ..SimConfig::default()
    };
    let s = simulate(&truth, &Body::default(), &cfg).expect("stable");
    let m =
        compute_measures(&s.cop_ap_mm, s.rate_hz, &Protocol::full_record()).expect("long enough");
    Target::from_measures(Protocol::full_record(), &m.measures)
}

fn bench(c: &mut Criterion) {
    let t = target(800.0);
    let r = fit(&t, &FitOptions::default()).expect("fit");
    eprintln!(
        "4-parameter fit: {} evaluations, {} iterations, {:.2} ms per evaluation",
        r.evaluations,
        r.iterations,
        1000.0 * r.wall_time_s / r.evaluations as f64
    );
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    g.bench_function("fit_4_params_800s", |b| {
        b.iter(|| fit(&t, &FitOptions::default()).expect("fit"))
    });
    g.finish();

    // Replicates: 8 fits of a 200-s target, 2 threads vs 1 (timed once each).
    let t200 = target(200.0);
    let opts = |threads| FitOptions {
        duration_s: 200.0,
        replicates: 8,
        threads,
        ..FitOptions::default()
    };
    let time = |threads| {
        let start = Instant::now();
        fit(&t200, &opts(threads)).expect("fit");
        start.elapsed().as_secs_f64()
    };
    let (seq, par) = (time(1), time(2));
    eprintln!(
        "replicates=8 (200-s fits): 1 thread {seq:.2} s, 2 threads {par:.2} s, ratio {:.2}",
        par / seq
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
