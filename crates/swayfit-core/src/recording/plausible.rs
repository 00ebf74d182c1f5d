//! The plausibility check that catches a wrong guess of the COP's units
//! (spec §7): quiet standing sways by millimetres, not by metres or microns.

use super::error::RecordingError;
use super::units::{Units, UnitsSource};

/// Quiet-stance sway RMS, mm: rarely below 0.5 (a cm file read as mm is
/// 10× too small) and never above 50.
pub const PLAUSIBLE_RMS_MM: (f64, f64) = (0.5, 50.0);

/// Sway RMS outside [`PLAUSIBLE_RMS_MM`] means the units are wrong: an error
/// that names the units under which it would be plausible, or, when the
/// caller chose the units, a warning (an explicit choice wins). Units that
/// were assumed must also be the only plausible reading.
pub(super) fn check_plausible(
    cop_mm: &[f64],
    units: Units,
    source: UnitsSource,
    column: &str,
    warnings: &mut Vec<String>,
) -> Result<(), RecordingError> {
    let rms = (cop_mm.iter().map(|v| v * v).sum::<f64>() / cop_mm.len() as f64).sqrt();
    let (lo, hi) = PLAUSIBLE_RMS_MM;
    let plausible = |r: f64| (lo..=hi).contains(&r);
    // Assumed mm that would be as plausible in cm is a guess, not a reading:
    // a wrong guess changes K_N tenfold, so ask (a warning is not seen by a script).
    if source == UnitsSource::Assumed && plausible(rms) && plausible(rms * 10.0) {
        return Err(RecordingError::UnitsAmbiguous {
            column: column.to_string(),
            rms_mm: rms,
        });
    }
    if plausible(rms) {
        return Ok(());
    }
    if source == UnitsSource::Given {
        warnings.push(format!(
            "the AP sway has an RMS of {rms:.4} mm in the given units ({units}), outside the {lo}–{hi} mm of quiet standing"
        ));
        return Ok(());
    }
    let scale = units.to_mm();
    let fits: Vec<Units> = [Units::Mm, Units::Cm, Units::M]
        .into_iter()
        .filter(|u| (lo..=hi).contains(&(rms / scale * u.to_mm())))
        .collect();
    let hint = match fits.first() {
        Some(u) if *u != units => format!("if the column is in {u}, pass units={u}"),
        _ => "check that the column is the COP in mm, cm or m and pass units".into(),
    };
    Err(RecordingError::ImplausibleSway {
        rms_mm: rms,
        units,
        hint,
    })
}
