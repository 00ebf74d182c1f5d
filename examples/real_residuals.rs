//! The fitted model against the recordings it came from, on every BDS trial
//! of a folder: the residual of each measure (the record as the fit saw it,
//! line removed, against the model's expectation for such a record), the
//! same with only the mean removed (the raw record), how often |z| ≤ 2 on
//! the measure's sampling spread, the verdicts, and how often the lab's
//! low-pass was detected — for the AP and the ML axis.
//!
//! ```sh
//! cargo run --release --example real_residuals -- DIR
//! ```
//! DIR holds trial files `BDSnnnnn.txt` (other files are skipped). Prints
//! markdown tables (docs/methods.md keeps them).

use std::path::{Path, PathBuf};
use swayfit::fit::{CancelToken, FitReport, Verdict};
use swayfit::measures::{Detrend, MeasureName, Protocol, ProtocolInput, ProtocolKind};
use swayfit::recording::Axis;
use swayfit::request::{
    FitLimits, FitOverrides, FitRequest, FitSource, RecordingOptions, TrialUpload,
};

/// Fits one file on `axis`, comparing with the record under `detrend`.
fn fit(path: &Path, axis: Axis, detrend: Detrend) -> Result<FitReport, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let request = FitRequest {
        source: FitSource::Recordings(vec![TrialUpload {
            name: path.display().to_string(),
            bytes,
        }]),
        reading: RecordingOptions {
            axis: Some(axis),
            protocol: Some(ProtocolInput::Settings(Protocol {
                detrend: Some(detrend),
                ..Protocol::new(ProtocolKind::Matched)
            })),
            ..RecordingOptions::default()
        },
        overrides: FitOverrides::default(),
    };
    let planned = request
        .plan(&FitLimits::unbounded())
        .map_err(|e| e.to_string())?;
    planned
        .plan
        .run(1, &|_| {}, &CancelToken::new())
        .map(|r| r.report)
        .map_err(|e| e.to_string())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Per measure: the ln(model / record) of every report.
fn ln_ratios(reports: &[FitReport], m: MeasureName) -> Vec<f64> {
    reports
        .iter()
        .flat_map(|r| r.residuals.iter().filter(|x| x.measure == m))
        .filter_map(|x| x.ln_ratio)
        .collect()
}

fn abs_ln(reports: &[FitReport], m: MeasureName) -> Vec<f64> {
    ln_ratios(reports, m).into_iter().map(f64::abs).collect()
}

fn main() -> Result<(), String> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: real_residuals DIR (the BDS trials)")?,
    );
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with("BDS") && n.ends_with(".txt") && n != "BDSinfoCOP.txt"
            })
        })
        .collect();
    files.sort();
    for axis in [Axis::Ap, Axis::Ml] {
        let (mut line, mut mean) = (Vec::new(), Vec::new());
        for f in &files {
            match (fit(f, axis, Detrend::Line), fit(f, axis, Detrend::Mean)) {
                (Ok(l), Ok(m)) => {
                    line.push(l);
                    mean.push(m);
                }
                (Err(e), _) | (_, Err(e)) => eprintln!("{}: {e}", f.display()),
            }
        }
        let n = line.len();
        let count = |v: Verdict| line.iter().filter(|r| r.quality == v).count();
        let filtered = line.iter().filter(|r| r.lab_filter.is_some()).count();
        let drifting = line
            .iter()
            .filter(|r| {
                r.removed_lines
                    .iter()
                    .any(|l| l.rms_share > swayfit::fit::DRIFT_NOTE_SHARE && l.beyond_model)
            })
            .count();
        println!(
            "\n### {} axis: {n} trials\n\nverdicts: {} good, {} fair, {} poor; lab low-pass detected on {filtered} of {n}; removed line over {:.0} % of the raw RMS and beyond the model's 95 % on {drifting}.\n",
            axis.words(),
            count(Verdict::Good),
            count(Verdict::Fair),
            count(Verdict::Poor),
            100.0 * swayfit::fit::DRIFT_NOTE_SHARE
        );
        println!(
            "| measure | median \\|ln(model/record)\\|, line removed | P90 | median ln (signed) | median \\|ln\\|, mean removed only | P90 | \\|z\\| ≤ 2 |"
        );
        println!("|---|---|---|---|---|---|---|");
        for m in MeasureName::ALL {
            let (mut a, mut b) = (abs_ln(&line, m), abs_ln(&mean, m));
            let z: Vec<f64> = line
                .iter()
                .flat_map(|r| r.residuals.iter().filter(|x| x.measure == m))
                .filter_map(|x| x.z)
                .collect();
            let within = z.iter().filter(|z| z.abs() <= 2.0).count();
            let mut signed = ln_ratios(&line, m);
            println!(
                "| {m} | {:.3} | {:.3} | {:+.3} | {:.3} | {:.3} | {:.0} % |",
                quantile(&mut a, 0.5),
                quantile(&mut a, 0.9),
                quantile(&mut signed, 0.5),
                quantile(&mut b, 0.5),
                quantile(&mut b, 0.9),
                100.0 * within as f64 / z.len().max(1) as f64
            );
        }
    }
    Ok(())
}
