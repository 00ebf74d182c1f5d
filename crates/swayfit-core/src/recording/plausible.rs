//! The plausibility check that catches a wrong guess of the COP's units
//! (spec §7): quiet standing sways by millimetres, not by metres or microns.

use super::error::RecordingError;
use super::units::{MomentUnits, Units, UnitsSource};

/// Quiet-stance sway RMS, mm: rarely below 0.5 (a cm file read as mm is
/// 10× too small) and never above 50.
pub const PLAUSIBLE_RMS_MM: (f64, f64) = (0.5, 50.0);

/// A typical quiet-stance sway RMS, mm: between two plausible readings of
/// moments a factor 10 apart, the nearer one is named.
const TYPICAL_RMS_MM: f64 = 5.0;

/// The RMS of a mean-removed COP, mm.
fn rms_mm(cop_mm: &[f64]) -> f64 {
    (cop_mm.iter().map(|v| v * v).sum::<f64>() / cop_mm.len().max(1) as f64).sqrt()
}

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
    let rms = rms_mm(cop_mm);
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

/// The same check for a COP computed from moments: wrong units there are
/// the moments' (N·m, N·cm, N·mm), and the refusal names the one the values
/// look like. Moments in the unit given are warned about, not refused.
pub(super) fn check_plausible_moments(
    cop_mm: &[f64],
    units: MomentUnits,
    source: UnitsSource,
    column: &str,
    warnings: &mut Vec<String>,
) -> Result<(), RecordingError> {
    let (rms, (lo, hi)) = (rms_mm(cop_mm), PLAUSIBLE_RMS_MM);
    if (lo..=hi).contains(&rms) {
        return Ok(());
    }
    if source == UnitsSource::Given {
        warnings.push(format!(
            "the sway from the moments of '{column}' has an RMS of {rms:.4} mm in the given units ({}), outside the {lo}–{hi} mm of quiet standing",
            units.words()
        ));
        return Ok(());
    }
    // N·cm and N·mm are a factor 10 apart and can both be plausible: the
    // one nearer the typical quiet-standing sway is named.
    let as_unit = |u: MomentUnits| rms / units.to_nmm() * u.to_nmm();
    let looks_like = MomentUnits::ALL
        .into_iter()
        .filter(|u| (lo..=hi).contains(&as_unit(*u)))
        .min_by(|a, b| {
            let off = |u: MomentUnits| (as_unit(u) / TYPICAL_RMS_MM).ln().abs();
            off(*a).total_cmp(&off(*b))
        });
    Err(RecordingError::ImplausibleMoments {
        column: column.to_string(),
        rms_mm: rms,
        units,
        looks_like,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_a_thousand_times_too_large_look_like_n_mm() {
        // 3 mm of sway from N·mm moments read as N·m: 3000 mm.
        let cop: Vec<f64> = (0..1000).map(|i| 3000.0 * (i as f64 / 7.0).sin()).collect();
        let e = check_plausible_moments(
            &cop,
            MomentUnits::Nm,
            UnitsSource::Assumed,
            "-My/Fz",
            &mut Vec::new(),
        )
        .unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("look like N·mm: pass moment_units=Nmm"),
            "{text}"
        );
        assert_eq!(e.code(), "implausible-units");
        let mut warnings = Vec::new();
        check_plausible_moments(
            &cop,
            MomentUnits::Nm,
            UnitsSource::Given,
            "-My/Fz",
            &mut warnings,
        )
        .unwrap();
        assert_eq!(warnings.len(), 1);
        let fine: Vec<f64> = cop.iter().map(|v| v / 1000.0).collect();
        check_plausible_moments(
            &fine,
            MomentUnits::Nm,
            UnitsSource::Assumed,
            "-My/Fz",
            &mut Vec::new(),
        )
        .unwrap();
    }
}
