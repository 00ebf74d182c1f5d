//! C3D force-platform files: the file structure ([`file`], own code: the
//! maintained Rust reader computes a wrong type-3 COP and ignores type-4
//! calibration) and the plates' COP ([`platform`]), read into a
//! [`Recording`] like a text file: the plate's x as AP, its y as ML (or
//! the other way round with `axes=y-ap`), the
//! analog rate brought to the analysis rate by the same band-limited
//! resampler.

mod file;
mod platform;

pub use file::{C3dFile, MAX_PARAMETER_COUNT, Parameter, Values, is_c3d, parse, whole_number};
pub use platform::{MAX_PLATES, PlateCop, net_cop, plate_cop, plate_count, plate_fz};

use super::axis::Axis;
use super::error::RecordingError;
use super::standing::{first_off_plate, median_abs};
use super::types::{ReadOptions, Recording};

use super::units::{Units, UnitsSource};

/// A C3D file's force platform as a recording (`opts.plate`, 0 for the net
/// COP of all; else the platform, or the net COP of the platforms, that
/// carry the weight). The rate, the samples and the duration are checked
/// against the reading limits before a sample is decoded.
pub fn read_c3d(bytes: &[u8], opts: &ReadOptions) -> Result<Recording, RecordingError> {
    let bad = |reason: String| RecordingError::C3d { reason };
    let c3d = parse(bytes).map_err(bad)?;
    let rate = c3d.analog_rate_hz();
    opts.limits.check_rate(rate, true)?;
    check_samples(&c3d, opts)?;
    let duration_s = c3d.analog_samples() as f64 / rate;
    opts.limits.check_duration(duration_s)?;
    let seg = &opts.segmenting;
    if seg.split_on.is_some() {
        return Err(RecordingError::NotForC3d { what: "split_on" });
    }
    seg.check()?;
    let mut warnings = Vec::new();
    let mut cop = chosen_plate(&c3d, opts.plate, &mut warnings).map_err(bad)?;
    let window = window(&mut cop, rate, seg)?;
    let duration_s = cop.x_mm.len() as f64 / rate;
    check_standing(&cop, rate)?;
    check_cop_plausible(&cop, rate)?;
    let (analysed, other) = match opts.axis.plate_letter(opts.axes.unwrap_or_default()) {
        'x' => (&cop.x_mm, &cop.y_mm),
        _ => (&cop.y_mm, &cop.x_mm),
    };
    let which = if cop.plate == 0 {
        "platforms net".to_string()
    } else {
        format!("platform {}", cop.plate)
    };
    let plate_axes = opts.axes.unwrap_or_default();
    let name = |axis: Axis| format!("{which} {}", axis.plate_letter(plate_axes));
    let source = match (cop.plate, cop.plate_type) {
        (0, _) => "the net COP of the loaded C3D force platforms, weighted by their vertical forces, in the first one's frame".to_string(),
        (p, 1) => format!("C3D force platform {p} (type 1): its COP channels"),
        (p, t) => format!("C3D force platform {p} (type {t}): its COP from its forces and moments at the surface"),
    };
    let reason = format!(
        "{source}, the plate's {} (its frame from CORNERS) as {}",
        opts.axis.plate_letter(plate_axes),
        opts.axis.as_str().to_uppercase()
    );
    let mut rec = super::finish::from_axes(
        super::finish::AxesRead {
            moment_units: None,
            analysed: analysed.clone(),
            other: Some(other.clone()),
            rate_hz: rate,
            samples: cop.x_mm.len(),
            duration_s,
            axis: opts.axis,
            axes_reason: super::finish::plate_axes_reason(opts.axes),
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
    )?;
    rec.piece = window;
    Ok(rec)
}

/// The plate's samples inside the window asked for (all of them by
/// default), and where it lies in the file.
fn window(
    cop: &mut PlateCop,
    rate_hz: f64,
    seg: &super::pieces::Segmenting,
) -> Result<Option<super::pieces::Piece>, RecordingError> {
    if seg.start_s.is_none() && seg.end_s.is_none() {
        return Ok(None);
    }
    let times: Vec<f64> = (0..cop.x_mm.len()).map(|i| i as f64 / rate_hz).collect();
    let rows = super::pieces::window_rows(&times, 1.0 / rate_hz, seg)?;
    let keep = |v: &mut Vec<f64>| *v = v[rows.clone()].to_vec();
    keep(&mut cop.x_mm);
    keep(&mut cop.y_mm);
    keep(&mut cop.fz_n);
    Ok(Some(super::pieces::Piece {
        index: 1,
        of: 1,
        label: None,
        start_s: rows.start as f64 / rate_hz,
        end_s: rows.end as f64 / rate_hz,
    }))
}

/// Samples per channel within the reading limits: a C3D channel has as
/// many samples as a text file could have lines (`max_lines`), so the two
/// readers are held to one budget.
fn check_samples(c3d: &C3dFile, opts: &ReadOptions) -> Result<(), RecordingError> {
    let samples = c3d.analog_samples();
    let max = opts.limits.max_lines;
    if samples == 0 {
        return Err(RecordingError::C3d {
            reason: "it has no analog samples (ANALOG:USED is 0 or missing)".into(),
        });
    }
    if samples > max {
        return Err(RecordingError::C3d {
            reason: format!(
                "it has {samples} analog samples per channel, more than the {max} one recording may have: cut it into trials"
            ),
        });
    }
    Ok(())
}

/// The plate asked for (0: the net COP of all), else: the only one; the
/// net COP of the plates that carry a share of the weight (a foot on each);
/// or the one plate that carries it (a warning says which when there are
/// several). The plates are weighed one at a time by their vertical force
/// alone; only the COP read is kept.
fn chosen_plate(
    c3d: &C3dFile,
    asked: Option<usize>,
    warnings: &mut Vec<String>,
) -> Result<PlateCop, String> {
    let n = plate_count(c3d)?;
    if n == 0 {
        return Err("it has no force platform (FORCE_PLATFORM:USED is 0 or missing)".into());
    }
    match asked {
        Some(0) => return net_cop(c3d, &(1..=n).collect::<Vec<_>>()),
        Some(p) => return plate_cop(c3d, p),
        None if n == 1 => return plate_cop(c3d, 1),
        None => {}
    }
    let loads: Vec<(usize, f64)> = (1..=n)
        .filter_map(|p| plate_fz(c3d, p).ok().map(|fz| (p, median_abs(&fz))))
        .collect();
    let total: f64 = loads.iter().map(|(_, load)| load).sum();
    let loaded: Vec<usize> = loads
        .iter()
        .filter(|(_, load)| *load >= LOADED_SHARE * total)
        .map(|(p, _)| *p)
        .collect();
    let numbers: Vec<String> = loaded.iter().map(usize::to_string).collect();
    match loaded.as_slice() {
        [] => Err("none of its force platforms can be read".into()),
        [one] => {
            warnings.push(format!(
                "the file has {n} force platforms; platform {one} carries the weight and is read: pass plate to choose"
            ));
            plate_cop(c3d, *one)
        }
        _ => {
            warnings.push(format!(
                "platforms {} share the weight: their net COP is read (in platform {}'s frame); pass plate to read one",
                numbers.join(" and "),
                numbers[0]
            ));
            net_cop(c3d, &loaded)
        }
    }
}

/// The share of the weight a platform must carry to count as stood on.
const LOADED_SHARE: f64 = 0.1;

/// The least median vertical force of a plate someone stands on, N (a
/// person of 5 kg).
const MIN_STANDING_FZ_N: f64 = 50.0;

/// A median |Fz| of someone standing, and Fz at or above 10 % of it, in
/// the load's direction, on every sample (a sign-stable load).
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
                "platform {}'s vertical force is {:.1} N at {:.3} s (sample {}), below 10 % of its median ({median:.1} N) in the direction of the load: no one was standing on it there; cut the recording to the standing part",
                cop.plate,
                cop.fz_n[i],
                i as f64 / rate_hz,
                i + 1
            ),
        }),
    }
}

/// Farthest a COP may lie from its plate's centre, mm: the largest force
/// plates (walkways, treadmills) are about 2 m long.
const MAX_COP_FROM_CENTRE_MM: f64 = 1000.0;

/// A COP on the plate and a sway of quiet standing: a text file's units
/// check (spec §7) is replaced here by the plate's geometry, as a C3D's
/// units are known, so a corrupt moment channel is refused, not fitted.
fn check_cop_plausible(cop: &PlateCop, rate_hz: f64) -> Result<(), RecordingError> {
    let far = |v: &[f64]| v.iter().position(|x| x.abs() > MAX_COP_FROM_CENTRE_MM);
    if let Some((i, axis, v)) = far(&cop.x_mm)
        .map(|i| (i, "x", cop.x_mm[i]))
        .or_else(|| far(&cop.y_mm).map(|i| (i, "y", cop.y_mm[i])))
    {
        return Err(RecordingError::C3d {
            reason: format!(
                "platform {}'s COP {axis} is {v:.1} mm at {:.3} s (sample {}), farther than the {MAX_COP_FROM_CENTRE_MM} mm of any plate's edge: check its channels, their scale and FORCE_PLATFORM:CHANNEL",
                cop.plate,
                i as f64 / rate_hz,
                i + 1
            ),
        });
    }
    let (_, max_rms_mm) = super::PLAUSIBLE_RMS_MM;
    for (axis, v) in [("x", &cop.x_mm), ("y", &cop.y_mm)] {
        let rms = centred_rms(v);
        if rms > max_rms_mm {
            return Err(RecordingError::C3d {
                reason: format!(
                    "platform {}'s COP {axis} sways with an RMS of {rms:.1} mm, more than the {max_rms_mm} mm of quiet standing: check its channels, their scale and FORCE_PLATFORM:CHANNEL",
                    cop.plate
                ),
            });
        }
    }
    Ok(())
}

/// Root mean square about the mean.
fn centred_rms(v: &[f64]) -> f64 {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}
