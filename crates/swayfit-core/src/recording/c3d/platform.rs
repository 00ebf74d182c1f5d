//! Force platforms of a C3D file (`FORCE_PLATFORM` group) and their centre
//! of pressure, in each plate's own frame, for types 1–4 as the C3D user
//! guide defines them (and as ezc3d computes them, which the tests check):
//!
//! - type 1: the COP as channels (Fx Fy Fz Px Py Tz);
//! - type 2: Fx Fy Fz Mx My Mz about the transducer origin;
//! - type 3: Kistler's eight channels (fx12 fx34 fy14 fy23 fz1–fz4) with the
//!   sensor offsets a, b, az0 in `ORIGIN`, and Kistler's COP correction when
//!   the file carries `FPCOPPOLY`;
//! - type 4: type 2 through its 6 × 6 `CAL_MATRIX`.
//!
//! `ORIGIN` points from the plate's surface centre to its transducer origin
//! (z negative: below the surface; a positive z is read as its opposite, as
//! most readers do); the moments are moved to the surface by M + F × o, and
//! COP = (−My / Fz, Mx / Fz). The plate's frame has x from corner 2 to
//! corner 1 and y from corner 4 to corner 1 (`CORNERS`); AP is its x and ML
//! its y, the convention text files follow too.

use super::file::C3dFile;

/// One plate's COP in its own frame, mm, at the analog rate, with Fz, N.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateCop {
    /// Plate number, from 1.
    pub plate: usize,
    pub plate_type: u32,
    pub x_mm: Vec<f64>,
    pub y_mm: Vec<f64>,
    pub fz_n: Vec<f64>,
}

/// How many plates the file declares.
pub fn plate_count(c3d: &C3dFile) -> usize {
    c3d.numbers("FORCE_PLATFORM", "USED")
        .first()
        .map_or(0, |&v| v.max(0.0) as usize)
}

/// Plate `plate` (from 1): its COP, or why it cannot be computed.
pub fn plate_cop(c3d: &C3dFile, plate: usize) -> Result<PlateCop, String> {
    let idx = plate
        .checked_sub(1)
        .filter(|&i| i < plate_count(c3d))
        .ok_or_else(|| {
            format!(
                "it has {} force platform(s), not a platform {plate}",
                plate_count(c3d)
            )
        })?;
    let plate_type =
        c3d.numbers("FORCE_PLATFORM", "TYPE")
            .get(idx)
            .copied()
            .ok_or("FORCE_PLATFORM:TYPE does not give every platform's type")? as u32;
    let n_channels = match plate_type {
        1 | 2 | 4 => 6,
        3 => 8,
        other => {
            return Err(format!(
                "platform {plate} is of type {other}; types 1–4 are read"
            ));
        }
    };
    let channels = plate_channels(c3d, idx, n_channels)?;
    let origin = plate_origin(c3d, idx, plate_type)?;
    let to_mm = position_to_mm(c3d);
    let n = channels[0].len();
    let mut out = PlateCop {
        plate,
        plate_type,
        x_mm: Vec::with_capacity(n),
        y_mm: Vec::with_capacity(n),
        fz_n: Vec::with_capacity(n),
    };
    let cal = if plate_type == 4 {
        Some(cal_matrix(c3d, idx)?)
    } else {
        None
    };
    let poly = cop_polynomial(c3d, idx);
    let mut ch = vec![0.0; n_channels];
    for i in 0..n {
        for (value, channel) in ch.iter_mut().zip(&channels) {
            *value = channel[i];
        }
        let (x, y, fz) = match plate_type {
            1 => (ch[3], ch[4], ch[2]),
            3 => kistler_cop(&ch, origin, poly.as_ref()),
            _ => moment_cop(&ch, origin, cal.as_ref()),
        };
        out.x_mm.push(x * to_mm);
        out.y_mm.push(y * to_mm);
        out.fz_n.push(fz);
    }
    Ok(out)
}

/// Where a plate lies in the lab: its centre and its x and y axes (unit
/// vectors), mm, from its `CORNERS`.
struct PlateAxes {
    center: [f64; 3],
    x: [f64; 3],
    y: [f64; 3],
}

fn plate_axes(c3d: &C3dFile, idx: usize) -> Result<PlateAxes, String> {
    let v = c3d.numbers("FORCE_PLATFORM", "CORNERS");
    let c = v
        .get(idx * 12..idx * 12 + 12)
        .ok_or("FORCE_PLATFORM:CORNERS does not give every platform's corners")?;
    let to_mm = position_to_mm(c3d);
    let corner = |k: usize| [c[3 * k] * to_mm, c[3 * k + 1] * to_mm, c[3 * k + 2] * to_mm];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let x = sub(corner(0), corner(1));
    let z = cross(x, sub(corner(0), corner(3)));
    let y = cross(z, x);
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        (n > 0.0).then(|| v.map(|c| c / n))
    };
    let center = std::array::from_fn(|j| (0..4).map(|k| corner(k)[j]).sum::<f64>() / 4.0);
    match (unit(x), unit(y)) {
        (Some(x), Some(y)) => Ok(PlateAxes { center, x, y }),
        _ => Err(format!(
            "platform {}'s corners do not span a plane",
            idx + 1
        )),
    }
}

/// The net COP of `plates` (each read by [`plate_cop`]), weighted by their
/// vertical forces, in the first one's frame: the COP of a person with a
/// foot on each.
pub fn net_cop(c3d: &C3dFile, plates: &[PlateCop]) -> Result<PlateCop, String> {
    let first = plates.first().ok_or("no platform to combine")?;
    let axes: Vec<PlateAxes> = plates
        .iter()
        .map(|p| plate_axes(c3d, p.plate - 1))
        .collect::<Result<_, _>>()?;
    let n = plates.iter().map(|p| p.x_mm.len()).min().unwrap_or(0);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let frame = &axes[0];
    let mut out = PlateCop {
        plate: 0,
        plate_type: first.plate_type,
        x_mm: Vec::with_capacity(n),
        y_mm: Vec::with_capacity(n),
        fz_n: Vec::with_capacity(n),
    };
    for i in 0..n {
        let mut weighted = [0.0; 3];
        let mut total = 0.0;
        for (p, a) in plates.iter().zip(&axes) {
            let fz = p.fz_n[i];
            for (j, w) in weighted.iter_mut().enumerate() {
                *w += fz * (a.center[j] + a.x[j] * p.x_mm[i] + a.y[j] * p.y_mm[i]);
            }
            total += fz;
        }
        let lab: [f64; 3] = std::array::from_fn(|j| weighted[j] / total - frame.center[j]);
        out.x_mm.push(dot(lab, frame.x));
        out.y_mm.push(dot(lab, frame.y));
        out.fz_n.push(total);
    }
    Ok(out)
}

/// The file's position unit in mm (`POINT:UNITS`, mm when not given).
fn position_to_mm(c3d: &C3dFile) -> f64 {
    let unit = c3d
        .parameter("POINT", "UNITS")
        .and_then(|p| p.strings().first().cloned())
        .unwrap_or_default()
        .to_ascii_lowercase();
    match unit.as_str() {
        "m" => 1000.0,
        "cm" => 10.0,
        _ => 1.0,
    }
}

/// The analog channels of platform `idx` (`FORCE_PLATFORM:CHANNEL`, from 1).
fn plate_channels(c3d: &C3dFile, idx: usize, n: usize) -> Result<Vec<&[f64]>, String> {
    let p = c3d
        .parameter("FORCE_PLATFORM", "CHANNEL")
        .ok_or("it has no FORCE_PLATFORM:CHANNEL")?;
    let per_plate = p.dims.first().copied().unwrap_or(0);
    if per_plate < n {
        return Err(format!(
            "FORCE_PLATFORM:CHANNEL lists {per_plate} channels per platform; type needs {n}"
        ));
    }
    (0..n)
        .map(|k| {
            let number = p.numbers().get(idx * per_plate + k).copied().unwrap_or(0.0);
            let channel = (number as usize)
                .checked_sub(1)
                .and_then(|c| c3d.analog.get(c))
                .ok_or_else(|| {
                    format!(
                        "platform {} names analog channel {number}, which the file does not have",
                        idx + 1
                    )
                })?;
            Ok(channel.as_slice())
        })
        .collect()
}

/// `ORIGIN` of platform `idx`: below the surface (z ≤ 0); type 1 keeps its z only.
fn plate_origin(c3d: &C3dFile, idx: usize, plate_type: u32) -> Result<[f64; 3], String> {
    let v = c3d.numbers("FORCE_PLATFORM", "ORIGIN");
    let o = v
        .get(idx * 3..idx * 3 + 3)
        .ok_or("FORCE_PLATFORM:ORIGIN does not give every platform's origin")?;
    let mut origin = [o[0], o[1], o[2]];
    if plate_type == 1 {
        origin[0] = 0.0;
        origin[1] = 0.0;
    }
    if origin[2] > 0.0 {
        origin = origin.map(|c| -c);
    }
    Ok(origin)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Type 4's calibration matrix (stored column by column).
fn cal_matrix(c3d: &C3dFile, idx: usize) -> Result<[[f64; 6]; 6], String> {
    let v = c3d.numbers("FORCE_PLATFORM", "CAL_MATRIX");
    let m = v
        .get(idx * 36..idx * 36 + 36)
        .ok_or("a type-4 platform needs FORCE_PLATFORM:CAL_MATRIX")?;
    let mut cal = [[0.0; 6]; 6];
    for (i, row) in cal.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = m[j * 6 + i];
        }
    }
    Ok(cal)
}

/// Kistler's COP correction coefficients of platform `idx`, when non-zero.
fn cop_polynomial(c3d: &C3dFile, idx: usize) -> Option<[f64; 12]> {
    let v = c3d.numbers("FORCE_PLATFORM", "FPCOPPOLY");
    let p: [f64; 12] = v.get(idx * 12..idx * 12 + 12)?.try_into().ok()?;
    p.iter().any(|c| *c != 0.0).then_some(p)
}

/// COP and Fz of types 2 and 4: forces and moments (through the calibration
/// matrix for type 4), moved to the surface.
fn moment_cop(ch: &[f64], origin: [f64; 3], cal: Option<&[[f64; 6]; 6]>) -> (f64, f64, f64) {
    let raw: [f64; 6] = match cal {
        Some(m) => std::array::from_fn(|i| (0..6).map(|j| m[i][j] * ch[j]).sum()),
        None => std::array::from_fn(|i| ch[i]),
    };
    let f = [raw[0], raw[1], raw[2]];
    let fo = cross(f, origin);
    let (mx, my) = (raw[3] + fo[0], raw[4] + fo[1]);
    (-my / f[2], mx / f[2], f[2])
}

/// COP and Fz of a type-3 (Kistler) plate: sensor offsets a, b and az0.
fn kistler_cop(ch: &[f64], origin: [f64; 3], poly: Option<&[f64; 12]>) -> (f64, f64, f64) {
    let [a, b, az0] = origin;
    let f = [ch[0] + ch[1], ch[2] + ch[3], ch[4] + ch[5] + ch[6] + ch[7]];
    let fo = cross(f, [0.0, 0.0, az0]);
    let mx = b * (ch[4] + ch[5] - ch[6] - ch[7]) + fo[0];
    let my = a * (ch[5] + ch[6] - ch[4] - ch[7]) + fo[1];
    let (x, y) = (-my / f[2], mx / f[2]);
    let Some(p) = poly else {
        return (x, y, f[2]);
    };
    let dx = (p[0] * y.powi(4) + p[1] * y * y + p[2]) * x.powi(3)
        + (p[3] * y.powi(4) + p[4] * y * y + p[5]) * x;
    let dy = (p[6] * x.powi(4) + p[7] * x * x + p[8]) * y.powi(3)
        + (p[9] * x.powi(4) + p[10] * x * x + p[11]) * y;
    (x - dx, y - dy, f[2])
}
