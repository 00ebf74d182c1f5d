//! Hostile input, generated: rates from 10⁻⁸ to 10⁹ Hz (and NaN, zero,
//! negative), time steps in any unit under any header, a few to thousands
//! of rows, values from 10⁻⁹ to 10⁹, junk cells, other delimiters. The
//! reader, the measures and the fit entry must answer each with a result
//! or an error that has a code — never a panic, an abort, a NaN or a record
//! longer than the limits allow.

use proptest::prelude::*;
use swayfit::fit::{FitInput, FitOptions, Target, Trial, validate_fit};
use swayfit::measures::{Protocol, compute_measures_trials};
use swayfit::recording::{ReadOptions, RecordingLimits, read_recording_bytes};

/// A generated file and the options it is read with.
#[derive(Debug, Clone)]
struct Case {
    text: String,
    rate_hz: Option<f64>,
}

fn any_rate() -> impl Strategy<Value = f64> {
    prop_oneof![
        (-8.0f64..9.0).prop_map(|e| 10f64.powf(e)),
        Just(0.0),
        Just(-100.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(100.0),
        Just(1000.0),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop_oneof![
            Just("time_s"),
            Just("Time[ms]"),
            Just("t"),
            Just("time_us"),
            Just("")
        ],
        (-7.0f64..4.0).prop_map(|e| 10f64.powf(e)),
        0usize..3000,
        (-9.0f64..9.0).prop_map(|e| 10f64.powf(e)),
        prop_oneof![Just(","), Just("\t"), Just(";"), Just(" ")],
        proptest::option::of(any_rate()),
        proptest::option::of((
            0usize..3000,
            prop_oneof![Just("NaN"), Just("x"), Just(""), Just("1e400")],
        )),
        proptest::option::of(prop_oneof![
            Just("cop_ap_cm"),
            Just("My[Nm]"),
            Just("COPx"),
            Just("ap")
        ]),
    )
        .prop_map(|(time, step, rows, scale, delim, rate_hz, junk, ap)| {
            let ap = ap.unwrap_or("cop_ap_mm");
            let mut text = if time.is_empty() {
                format!("{ap}\n")
            } else {
                format!("{time}{delim}{ap}\n")
            };
            for i in 0..rows {
                let x = scale * ((i as f64 * 0.013).sin() + 0.3 * (i as f64 * 0.17).cos());
                let cell = match junk {
                    Some((at, j)) if at == i => j.to_string(),
                    _ => format!("{x:e}"),
                };
                if time.is_empty() {
                    text.push_str(&format!("{cell}\n"));
                } else {
                    text.push_str(&format!("{:e}{delim}{cell}\n", i as f64 * step));
                }
            }
            Case { text, rate_hz }
        })
}

/// Reader → measures → fit entry; Err(code) where a stage refuses.
fn drive(case: &Case) -> Result<(), String> {
    let limits = RecordingLimits::default();
    let opts = ReadOptions {
        rate_hz: case.rate_hz,
        limits,
        ..ReadOptions::default()
    };
    let rec = read_recording_bytes(case.text.as_bytes(), &opts).map_err(|e| {
        assert!(!e.code().is_empty());
        assert!(!e.to_string().is_empty());
        e.code().to_string()
    })?;
    assert!(
        rec.cop_mm.len() <= limits.max_analysis_samples(),
        "{} samples at the analysis rate",
        rec.cop_mm.len()
    );
    assert!(
        rec.cop_mm.iter().all(|v| v.is_finite()),
        "a non-finite sample"
    );
    assert!(
        (limits.min_rate_hz..=limits.max_rate_hz).contains(&rec.source_rate_hz),
        "rate {}",
        rec.source_rate_hz
    );
    let protocol = Protocol::full_record();
    let m = compute_measures_trials(&[&rec.cop_mm], rec.rate_hz, &protocol)
        .map_err(|e| format!("measures: {e}"))?;
    let (target, _) = Target::from_measures(protocol, &m.measures)
        .without_non_positive(swayfit::fit::Method::Spectral);
    let trials = [Trial {
        name: "case".into(),
        rate_hz: rec.rate_hz,
        cop_mm: rec.cop_mm,
        axis: rec.axis,
    }];
    let input = FitInput::Recording {
        trials: &trials,
        measures: &target,
    };
    validate_fit(input, &FitOptions::default()).map_err(|e| format!("fit: {e}"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn hostile_recordings_get_an_answer(case in case()) {
        let _ = drive(&case);
    }
}

/// The cases that once took the process down, as fixed examples.
#[test]
fn the_reported_crashes_are_refused_with_a_code() {
    let rows = |time: &dyn Fn(usize) -> String| {
        let mut s = String::from("time_s,cop_ap_mm\n");
        for i in 0..6000 {
            s.push_str(&format!(
                "{},{:.3}\n",
                time(i),
                (i as f64 * 0.02).sin() * 3.0
            ));
        }
        s
    };
    let cases = [
        (
            rows(&|i| format!("{:.2}", i as f64 / 100.0)),
            Some(0.01),
            "rate-out-of-range",
        ),
        (
            rows(&|i| format!("{:.2}", i as f64 / 100.0)),
            Some(0.0001),
            "rate-out-of-range",
        ),
        (
            rows(&|i| format!("{}", i * 10_000)),
            None,
            "rate-out-of-range",
        ),
    ];
    for (text, rate_hz, code) in cases {
        let e = drive(&Case { text, rate_hz }).unwrap_err();
        assert_eq!(e, code);
    }
}
