//! The JSON document of a recording's measures, as `swayfit measures` and
//! `expected` print it and the Python package returns it (one shape).

use crate::measures::MeasureReport;
use crate::norms::Standing;
use crate::recording::Recording;

/// `{"protocol", "segments", "measures"}`, with `"recording"` (what was
/// read) for a recording and `"norms"` when the subject was placed.
pub fn measures_document(
    report: &MeasureReport,
    recording: Option<&Recording>,
    norms: Option<&Standing>,
) -> Result<serde_json::Value, serde_json::Error> {
    let mut out = serde_json::json!({
        "protocol": report.protocol.name,
        "segments": report.segments,
        "measures": report.measures,
    });
    if let Some(rec) = recording {
        out["recording"] = serde_json::to_value(rec)?;
    }
    if let Some(n) = norms {
        out["norms"] = serde_json::to_value(n)?;
    }
    Ok(out)
}
