//! C3D force-platform files: the file structure ([`file`], own code: the
//! maintained Rust reader computes a wrong type-3 COP and ignores type-4
//! calibration) and the plates' COP ([`platform`]), read into a
//! [`Recording`] like a text file: the plate's x as AP, its y as ML, the
//! analog rate brought to the analysis rate by the same band-limited
//! resampler.

mod file;
mod platform;

pub use file::{C3dFile, Parameter, Values, is_c3d, parse};
pub use platform::{PlateCop, plate_cop, plate_count};

use super::axis::Axis;
use super::error::RecordingError;
use super::read::{ReadOptions, Recording};
use super::standing::{first_off_plate, median_abs};
use super::units::{Units, UnitsSource};

/// A C3D file's force platform as a recording (`opts.plate`, else the
/// platform that carries the most weight).
pub fn read_c3d(bytes: &[u8], opts: &ReadOptions) -> Result<Recording, RecordingError> {
    let bad = |reason: String| RecordingError::C3d { reason };
    let c3d = parse(bytes).map_err(bad)?;
    let mut warnings = Vec::new();
    let cop = chosen_plate(&c3d, opts.plate, &mut warnings).map_err(bad)?;
    let rate = c3d.analog_rate_hz();
    opts.limits.check_rate(rate, true)?;
    let duration_s = cop.x_mm.len() as f64 / rate;
    opts.limits.check_duration(duration_s)?;
    check_standing(&cop, rate)?;
    let (analysed, other) = match opts.axis {
        Axis::Ap => (&cop.x_mm, &cop.y_mm),
        Axis::Ml => (&cop.y_mm, &cop.x_mm),
    };
    let name = |axis: Axis| {
        format!(
            "platform {} {}",
            cop.plate,
            match axis {
                Axis::Ap => "x",
                Axis::Ml => "y",
            }
        )
    };
    let reason = format!(
        "C3D force platform {} (type {}): its COP {}, the plate's {} as {}",
        cop.plate,
        cop.plate_type,
        if cop.plate_type == 1 {
            "channels"
        } else {
            "from its forces and moments at the surface"
        },
        if opts.axis == Axis::Ap { "x" } else { "y" },
        opts.axis.as_str().to_uppercase()
    );
    super::read::from_axes(
        super::read::AxesRead {
            analysed: analysed.clone(),
            other: Some(other.clone()),
            rate_hz: rate,
            samples: cop.x_mm.len(),
            duration_s,
            axis: opts.axis,
            column: name(opts.axis),
            column_reason: reason,
            other_column: name(opts.axis.other()),
            units: Units::Mm,
            units_source: UnitsSource::Header,
            units_certain: true,
            time_column: None,
        },
        opts,
        warnings,
    )
}

/// The plate asked for, or the one with the largest median Fz (said in a
/// warning when the file has several).
fn chosen_plate(
    c3d: &C3dFile,
    asked: Option<usize>,
    warnings: &mut Vec<String>,
) -> Result<PlateCop, String> {
    let n = plate_count(c3d);
    if n == 0 {
        return Err("it has no force platform (FORCE_PLATFORM:USED is 0 or missing)".into());
    }
    if let Some(p) = asked {
        return plate_cop(c3d, p);
    }
    if n == 1 {
        return plate_cop(c3d, 1);
    }
    let plates: Vec<PlateCop> = (1..=n).filter_map(|p| plate_cop(c3d, p).ok()).collect();
    let load = |p: &PlateCop| median_abs(&p.fz_n);
    let best = plates
        .into_iter()
        .max_by(|a, b| load(a).total_cmp(&load(b)))
        .ok_or("none of its force platforms can be read")?;
    warnings.push(format!(
        "the file has {n} force platforms; platform {} carries the weight (median Fz {:.0} N) and is read: pass plate to choose",
        best.plate,
        load(&best)
    ));
    Ok(best)
}

/// The least median vertical force of a plate someone stands on, N (a
/// person of 5 kg).
const MIN_STANDING_FZ_N: f64 = 50.0;

/// A median |Fz| of someone standing, and |Fz| at or above 10 % of it on
/// every sample.
fn check_standing(cop: &PlateCop, rate_hz: f64) -> Result<(), RecordingError> {
    let finite = |v: &[f64]| v.iter().position(|x| !x.is_finite());
    if let Some(i) = finite(&cop.fz_n)
        .or(finite(&cop.x_mm))
        .or(finite(&cop.y_mm))
    {
        return Err(RecordingError::C3d {
            reason: format!(
                "platform {}'s COP is not a finite number at {:.3} s (sample {}): a gap or a zero vertical force in its channels",
                cop.plate,
                i as f64 / rate_hz,
                i + 1
            ),
        });
    }
    let median = median_abs(&cop.fz_n);
    if median < MIN_STANDING_FZ_N {
        return Err(RecordingError::C3d {
            reason: format!(
                "platform {} carries a median vertical force of {median:.1} N, less than the {MIN_STANDING_FZ_N} N of anyone standing on it: choose the platform the subject stood on (plate)",
                cop.plate
            ),
        });
    }
    match first_off_plate(&cop.fz_n) {
        None => Ok(()),
        Some((i, median)) => Err(RecordingError::C3d {
            reason: format!(
                "platform {}'s vertical force is {:.1} N at {:.3} s (sample {}), below 10 % of its median ({median:.1} N): no one was standing on it there; cut the recording to the standing part",
                cop.plate,
                cop.fz_n[i],
                i as f64 / rate_hz,
                i + 1
            ),
        }),
    }
}
