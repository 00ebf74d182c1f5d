//! The spectral method's costs (spec §10–11, §13): the sampled spectrum on
//! the 298 lines of a 60-s trial in 0.05–5 Hz, the stability check, one
//! likelihood evaluation (plain Whittle on 298 lines; debiased on the 300
//! lines from 1/T, with the exact expectation on the lowest 30), and a
//! whole spectral fit of a 60-s recording with its report under each
//! likelihood (the debiased one with K_I free, its comparison fit with K_I
//! held, the lab-filter check and the expected measures).
//! `cargo bench --bench spectral`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swayfit::fit::{
    CancelToken, FitInput, FitOptions, Method, SpectralLikelihood, Target, Trial,
    WhittleLikelihood, run_fit, tapered_periodogram,
};
use swayfit::measures::{Protocol, compute_measures};
use swayfit::model::{Body, ControlParams, SimConfig, simulate};
use swayfit::spectral::{LinearLoop, SampledSpectrum, stability};

fn spectral(c: &mut Criterion) {
    let p = ControlParams::center_normal();
    let body = Body::default();
    let cfg = SimConfig {
        duration_s: 60.0,
        seed: 11,
        ..SimConfig::default()
    };
    let sim = simulate(&p, &body, &cfg).unwrap();
    let trial = Trial {
        name: "bench".into(),
        rate_hz: sim.rate_hz,
        cop_mm: sim.cop_ap_mm.clone(),
        axis: swayfit::recording::Axis::Ap,
    };
    let opts = FitOptions {
        likelihood: SpectralLikelihood::Whittle,
        band_hz: SpectralLikelihood::Whittle.default_band_hz(),
        ..FitOptions::default()
    };
    let debiased = FitOptions {
        free: FitOptions::default_free(Method::Spectral, SpectralLikelihood::Debiased),
        ..FitOptions::default()
    };
    let periodogram = tapered_periodogram(&trial.cop_mm, 100.0, opts.band_hz);
    let whole = tapered_periodogram(&trial.cop_mm, 100.0, debiased.band_hz);
    let debiased_likelihood = WhittleLikelihood::new(&[&whole], &debiased).unwrap();
    let spectrum = SampledSpectrum::new(&periodogram.freqs_hz, &body, 100.0, 0.01, 2).unwrap();
    let mut out = vec![0.0; spectrum.len()];
    let likelihood = WhittleLikelihood::new(&[&periodogram], &opts).unwrap();
    let protocol = Protocol::matched(60.0, None);
    let m = compute_measures(&trial.cop_mm, 100.0, &protocol).unwrap();
    let target = Target::from_measures(protocol, &m.measures);

    c.bench_function("spectrum_298_lines", |b| {
        b.iter(|| spectrum.unit_noise_into(black_box(&p), &mut out))
    });
    c.bench_function("stability_center_normal", |b| {
        b.iter(|| stability(&LinearLoop::new(black_box(&p), &body, 100.0)))
    });
    c.bench_function("whittle_likelihood_298_lines", |b| {
        b.iter(|| likelihood.evaluate(black_box(&p), true))
    });
    c.bench_function("debiased_likelihood_300_lines", |b| {
        b.iter(|| debiased_likelihood.evaluate(black_box(&p), true))
    });
    for (name, o) in [
        ("spectral_fit_60s_with_report", &opts),
        ("debiased_fit_60s_with_report", &debiased),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                let input = FitInput::Recording {
                    trials: std::slice::from_ref(&trial),
                    measures: &target,
                };
                let fit = input.checked(o.clone()).unwrap();
                run_fit(black_box(&fit), o.threads, &|_| {}, &CancelToken::new()).unwrap()
            })
        });
    }
}

criterion_group!(benches, spectral);
criterion_main!(benches);
