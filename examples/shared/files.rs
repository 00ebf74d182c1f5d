//! What the examples on real files share: one fit of a set of files through
//! the request's front door, and a median.

use std::path::PathBuf;
use swayfit::fit::{CancelToken, FitReport};
use swayfit::request::{
    FitLimits, FitOverrides, FitRequest, FitSource, RecordingOptions, TrialUpload,
};

/// One fit of `paths` with `overrides` (several files: jointly, each
/// trial's own fit under `trials`).
pub fn fit_files(paths: &[PathBuf], overrides: FitOverrides) -> Result<FitReport, String> {
    let uploads = paths
        .iter()
        .map(|p| {
            Ok(TrialUpload {
                name: p.display().to_string(),
                bytes: std::fs::read(p).map_err(|e| e.to_string())?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let request = FitRequest {
        source: FitSource::Recordings(uploads),
        reading: RecordingOptions::default(),
        overrides,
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

/// The median of the finite values (NaN when there are none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}
