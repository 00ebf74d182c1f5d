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

use super::file::{C3dFile, MAX_PARAMETER_COUNT, whole_number};

/// One plate's COP in its own frame, mm, at the analog rate, with Fz, N.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateCop {
    /// Plate number, from 1 (0: the net COP of several).
    pub plate: usize,
    pub plate_type: u32,
    pub x_mm: Vec<f64>,
    pub y_mm: Vec<f64>,
    pub fz_n: Vec<f64>,
}

/// The most force platforms a file may declare: a gait lab has a dozen; a
/// file that declares more is corrupt or crafted, and each costs a pass
/// over the data.
pub const MAX_PLATES: usize = 32;

/// How many plates the file declares (`FORCE_PLATFORM:USED`, a whole
/// number up to [`MAX_PLATES`]).
pub fn plate_count(c3d: &C3dFile) -> Result<usize, String> {
    let Some(&used) = c3d.numbers("FORCE_PLATFORM", "USED").first() else {
        return Ok(0);
    };
    let n = whole_number(used, "FORCE_PLATFORM:USED", MAX_PARAMETER_COUNT)?;
    if n > MAX_PLATES {
        return Err(format!(
            "it declares {n} force platforms (FORCE_PLATFORM:USED); at most {MAX_PLATES} are read"
        ));
    }
    Ok(n)
}

/// One plate, ready to give its COP sample by sample from the file's bytes.
struct Plate<'f, 'a> {
    c3d: &'f C3dFile<'a>,
    number: usize,
    plate_type: u32,
    /// Its analog channels, from 0.
    channels: Vec<usize>,
    origin: [f64; 3],
    cal: Option<[[f64; 6]; 6]>,
    poly: Option<[f64; 12]>,
    to_mm: f64,
}

impl<'f, 'a> Plate<'f, 'a> {
    /// Plate `plate` (from 1), or why it cannot be read.
    fn open(c3d: &'f C3dFile<'a>, plate: usize) -> Result<Self, String> {
        let count = plate_count(c3d)?;
        let idx = plate
            .checked_sub(1)
            .filter(|&i| i < count)
            .ok_or_else(|| format!("it has {count} force platform(s), not a platform {plate}"))?;
        let stored_type = c3d
            .numbers("FORCE_PLATFORM", "TYPE")
            .get(idx)
            .copied()
            .ok_or("FORCE_PLATFORM:TYPE does not give every platform's type")?;
        let plate_type = whole_number(stored_type, "FORCE_PLATFORM:TYPE", MAX_PARAMETER_COUNT)
            .map_err(|_| format!("platform {plate} is of type {stored_type}; types 1–4 are read"))?
            as u32;
        let n_channels = match plate_type {
            1 | 2 | 4 => 6,
            3 => 8,
            other => {
                return Err(format!(
                    "platform {plate} is of type {other}; types 1–4 are read"
                ));
            }
        };
        Ok(Plate {
            c3d,
            number: plate,
            plate_type,
            channels: plate_channels(c3d, idx, n_channels)?,
            origin: plate_origin(c3d, idx, plate_type)?,
            cal: if plate_type == 4 {
                Some(cal_matrix(c3d, idx)?)
            } else {
                None
            },
            poly: cop_polynomial(c3d, idx),
            to_mm: position_to_mm(c3d),
        })
    }

    /// Sample `i`'s COP (mm, the plate's frame) and Fz (N).
    fn sample(&self, i: usize, ch: &mut [f64; 8]) -> (f64, f64, f64) {
        for (value, &c) in ch.iter_mut().zip(&self.channels) {
            *value = self.c3d.analog_value(c, i);
        }
        let (x, y, fz) = match self.plate_type {
            1 => (ch[3], ch[4], ch[2]),
            3 => kistler_cop(ch, self.origin, self.poly.as_ref()),
            _ => moment_cop(ch, self.origin, self.cal.as_ref()),
        };
        (x * self.to_mm, y * self.to_mm, fz)
    }
}

/// Plate `plate` (from 1): its COP, or why it cannot be computed.
pub fn plate_cop(c3d: &C3dFile, plate: usize) -> Result<PlateCop, String> {
    let p = Plate::open(c3d, plate)?;
    let n = c3d.analog_samples();
    let mut out = PlateCop {
        plate,
        plate_type: p.plate_type,
        x_mm: Vec::with_capacity(n),
        y_mm: Vec::with_capacity(n),
        fz_n: Vec::with_capacity(n),
    };
    let mut ch = [0.0; 8];
    for i in 0..n {
        let (x, y, fz) = p.sample(i, &mut ch);
        out.x_mm.push(x);
        out.y_mm.push(y);
        out.fz_n.push(fz);
    }
    Ok(out)
}

/// Plate `plate`'s vertical force alone, N: enough to tell whether it is
/// stood on, without keeping its COP.
pub fn plate_fz(c3d: &C3dFile, plate: usize) -> Result<Vec<f64>, String> {
    let p = Plate::open(c3d, plate)?;
    let mut ch = [0.0; 8];
    Ok((0..c3d.analog_samples())
        .map(|i| p.sample(i, &mut ch).2)
        .collect())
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

/// The net COP of `plates` (numbers from 1), weighted by their vertical
/// forces, in the first one's frame: the COP of a person with a foot on
/// each. One plate is read at a time into the running sums, so the cost is
/// four samples' worth per sample whatever the number of plates.
pub fn net_cop(c3d: &C3dFile, plates: &[usize]) -> Result<PlateCop, String> {
    let first = Plate::open(c3d, *plates.first().ok_or("no platform to combine")?)?;
    let frame = plate_axes(c3d, first.number - 1)?;
    let n = c3d.analog_samples();
    // Σ Fz·(COP in the lab) per lab axis, then Σ Fz.
    let mut weighted = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let mut total = vec![0.0; n];
    let mut ch = [0.0; 8];
    for &number in plates {
        let plate = Plate::open(c3d, number)?;
        let a = plate_axes(c3d, number - 1)?;
        for i in 0..n {
            let (x, y, fz) = plate.sample(i, &mut ch);
            for (j, w) in weighted.iter_mut().enumerate() {
                w[i] += fz * (a.center[j] + a.x[j] * x + a.y[j] * y);
            }
            total[i] += fz;
        }
    }
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let [mut wx, mut wy, wz] = weighted;
    for i in 0..n {
        let lab: [f64; 3] = [wx[i], wy[i], wz[i]].map(|w| w / total[i]);
        let lab = std::array::from_fn(|j| lab[j] - frame.center[j]);
        wx[i] = dot(lab, frame.x);
        wy[i] = dot(lab, frame.y);
    }
    Ok(PlateCop {
        plate: 0,
        plate_type: first.plate_type,
        x_mm: wx,
        y_mm: wy,
        fz_n: total,
    })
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

/// The analog channels of platform `idx` (`FORCE_PLATFORM:CHANNEL` counts
/// from 1; returned from 0), each one the file has.
fn plate_channels(c3d: &C3dFile, idx: usize, n: usize) -> Result<Vec<usize>, String> {
    let p = c3d
        .parameter("FORCE_PLATFORM", "CHANNEL")
        .ok_or("it has no FORCE_PLATFORM:CHANNEL")?;
    let per_plate = p.dims.first().copied().unwrap_or(0);
    if per_plate < n {
        return Err(format!(
            "FORCE_PLATFORM:CHANNEL lists {per_plate} channels per platform; type needs {n}"
        ));
    }
    let available = c3d.analog_channels();
    (0..n)
        .map(|k| {
            let number = p.numbers().get(idx * per_plate + k).copied().unwrap_or(0.0);
            whole_number(
                number,
                "a FORCE_PLATFORM:CHANNEL entry",
                MAX_PARAMETER_COUNT,
            )
            .ok()
            .and_then(|c| c.checked_sub(1))
            .filter(|&c| c < available)
            .ok_or_else(|| {
                format!(
                    "platform {} names analog channel {number}, which the file does not have",
                    idx + 1
                )
            })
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
