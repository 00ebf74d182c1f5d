//! The C3D file structure (c3d.org's "The C3D File Format User Guide"):
//! the header block, the parameter section (groups and their parameters)
//! and the analog samples of the data section. Every count the file states
//! is checked against the bytes it has before anything is allocated, so a
//! truncated or corrupt file is an error, never a panic or a huge vector.

use std::collections::BTreeMap;

/// Why a C3D file cannot be read.
pub type C3dResult<T> = Result<T, String>;

/// The three processor types of the parameter section's header.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Processor {
    /// Little-endian integers and IEEE floats (84).
    Intel,
    /// Little-endian integers, VAX/DEC floats (85).
    Dec,
    /// Big-endian integers and IEEE floats (86).
    Mips,
}

impl Processor {
    fn i16(self, b: [u8; 2]) -> i16 {
        match self {
            Processor::Mips => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        }
    }

    fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // A DEC float is an IEEE one with its 16-bit words swapped and
            // the exponent biased by 2 more: swap, read, divide by 4.
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
}

/// One parameter's values, as numbers or as strings.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    Numbers(Vec<f64>),
    Strings(Vec<String>),
}

/// One parameter: its dimensions and values (column-major, as stored).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub dims: Vec<usize>,
    pub values: Values,
}

impl Parameter {
    pub fn numbers(&self) -> &[f64] {
        match &self.values {
            Values::Numbers(v) => v,
            Values::Strings(_) => &[],
        }
    }

    pub fn strings(&self) -> &[String] {
        match &self.values {
            Values::Strings(v) => v,
            Values::Numbers(_) => &[],
        }
    }
}

/// A C3D file's parameters and its analog channels.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dFile {
    /// `GROUP:NAME` (upper case) → parameter.
    pub parameters: BTreeMap<String, Parameter>,
    /// Video frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Analog samples per channel per frame.
    pub subframes: usize,
    /// Each channel's samples, scaled by `ANALOG:SCALE`, `OFFSET`, `GEN_SCALE`.
    pub analog: Vec<Vec<f64>>,
}

impl C3dFile {
    pub fn parameter(&self, group: &str, name: &str) -> Option<&Parameter> {
        self.parameters.get(&format!("{group}:{name}"))
    }

    /// Numbers of a parameter, or an empty slice.
    pub fn numbers(&self, group: &str, name: &str) -> &[f64] {
        self.parameter(group, name).map_or(&[], Parameter::numbers)
    }

    /// The analog rate, Hz.
    pub fn analog_rate_hz(&self) -> f64 {
        self.frame_rate_hz * self.subframes as f64
    }
}

const BLOCK: usize = 512;
/// The second byte of a C3D file and of its parameter section.
const MAGIC: u8 = 0x50;

/// True when `bytes` look like a C3D file: the header's key byte, a
/// parameter section where the first byte points, with a known processor.
pub fn is_c3d(bytes: &[u8]) -> bool {
    let (Some(&first), Some(&magic)) = (bytes.first(), bytes.get(1)) else {
        return false;
    };
    if magic != MAGIC || !(2..=64).contains(&first) {
        return false;
    }
    let at = (first as usize - 1) * BLOCK;
    bytes.get(at + 1) == Some(&MAGIC) && matches!(bytes.get(at + 3), Some(84..=86))
}

/// A cursor over the file's bytes that fails instead of reading past them.
struct Reader<'a> {
    bytes: &'a [u8],
    processor: Processor,
}

impl Reader<'_> {
    fn slice(&self, at: usize, len: usize) -> C3dResult<&[u8]> {
        at.checked_add(len)
            .and_then(|end| self.bytes.get(at..end))
            .ok_or_else(|| {
                format!(
                    "it ends at byte {} inside a field at byte {at}",
                    self.bytes.len()
                )
            })
    }

    fn u8(&self, at: usize) -> C3dResult<u8> {
        Ok(self.slice(at, 1)?[0])
    }

    fn i8(&self, at: usize) -> C3dResult<i8> {
        Ok(self.u8(at)? as i8)
    }

    fn i16(&self, at: usize) -> C3dResult<i16> {
        let s = self.slice(at, 2)?;
        Ok(self.processor.i16([s[0], s[1]]))
    }

    fn f32(&self, at: usize) -> C3dResult<f32> {
        let s = self.slice(at, 4)?;
        Ok(self.processor.f32([s[0], s[1], s[2], s[3]]))
    }
}

/// Reads the parameters and the analog channels of a C3D file.
pub fn parse(bytes: &[u8]) -> C3dResult<C3dFile> {
    if !is_c3d(bytes) {
        return Err("it is not a C3D file (no parameter section where its header points)".into());
    }
    let param_start = (bytes[0] as usize - 1) * BLOCK;
    let processor = match bytes[param_start + 3] {
        84 => Processor::Intel,
        85 => Processor::Dec,
        _ => Processor::Mips,
    };
    let r = Reader { bytes, processor };
    let parameters = parameters(&r, param_start)?;
    let header = Header::read(&r)?;
    let analog = analog_channels(&r, &header, &parameters)?;
    Ok(C3dFile {
        parameters,
        frame_rate_hz: header.frame_rate_hz,
        subframes: header.subframes,
        analog,
    })
}

/// What the header block says about the data section.
struct Header {
    points: usize,
    analog_per_frame: usize,
    frames: usize,
    float_data: bool,
    data_start: usize,
    subframes: usize,
    frame_rate_hz: f64,
}

impl Header {
    fn read(r: &Reader<'_>) -> C3dResult<Header> {
        let word = |n: usize| r.i16(2 * (n - 1));
        let count = |n: usize| word(n).map(|w| w as u16 as usize);
        let (first, last) = (count(4)?, count(5)?);
        let frame_rate_hz = r.f32(20)? as f64;
        if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
            return Err(format!("its frame rate is {frame_rate_hz} Hz"));
        }
        let header = Header {
            points: count(2)?,
            analog_per_frame: count(3)?,
            frames: (last + 1).saturating_sub(first),
            float_data: r.f32(12)? < 0.0,
            data_start: count(9)?.saturating_sub(1) * BLOCK,
            subframes: count(10)?,
            frame_rate_hz,
        };
        if header.frames == 0 {
            return Err(format!("it has no frames (first {first}, last {last})"));
        }
        Ok(header)
    }

    /// Bytes of one frame of the data section.
    fn frame_bytes(&self) -> C3dResult<usize> {
        let value = if self.float_data { 4 } else { 2 };
        (self.points * 4)
            .checked_add(self.analog_per_frame)
            .and_then(|n| n.checked_mul(value))
            .ok_or_else(|| "its frame size overflows".to_string())
    }
}

/// Every group's parameters, by `GROUP:NAME`.
fn parameters(r: &Reader<'_>, start: usize) -> C3dResult<BTreeMap<String, Parameter>> {
    let mut groups: BTreeMap<i8, String> = BTreeMap::new();
    let mut pending: Vec<(i8, String, Parameter)> = Vec::new();
    let mut at = start + 4;
    // A record is at least 5 bytes: this many cannot loop forever.
    for _ in 0..r.bytes.len() / 5 + 1 {
        let name_len = r.i8(at)?.unsigned_abs() as usize;
        if name_len == 0 {
            break;
        }
        let id = r.i8(at + 1)?;
        let name = String::from_utf8_lossy(r.slice(at + 2, name_len)?)
            .trim()
            .to_ascii_uppercase();
        let offset_at = at + 2 + name_len;
        let next = r.i16(offset_at)?;
        let body = offset_at + 2;
        if id < 0 {
            groups.insert(-id, name);
        } else if id > 0 {
            pending.push((id, name, parameter(r, body)?));
        }
        if next <= 0 {
            break;
        }
        at = offset_at + next as usize;
    }
    Ok(pending
        .into_iter()
        .filter_map(|(id, name, p)| Some((format!("{}:{name}", groups.get(&id)?), p)))
        .collect())
}

/// One parameter's type, dimensions and values at `at`.
fn parameter(r: &Reader<'_>, at: usize) -> C3dResult<Parameter> {
    let kind = r.i8(at)?;
    let ndims = r.u8(at + 1)? as usize;
    let dims: Vec<usize> = (0..ndims)
        .map(|i| r.u8(at + 2 + i).map(usize::from))
        .collect::<C3dResult<_>>()?;
    let count = dims
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or("a parameter's dimensions overflow")?;
    let data = at + 2 + ndims;
    let size = kind.unsigned_abs() as usize;
    // The values must be in the file before they are allocated.
    r.slice(data, count.saturating_mul(size.max(1)))?;
    let values = match kind {
        -1 => {
            let len = dims.first().copied().unwrap_or(0);
            let n = if ndims <= 1 { 1 } else { count / len.max(1) };
            Values::Strings(
                (0..n)
                    .map(|i| {
                        r.slice(data + i * len, len)
                            .map(|s| String::from_utf8_lossy(s).trim().to_string())
                    })
                    .collect::<C3dResult<_>>()?,
            )
        }
        1 => Values::Numbers(
            (0..count)
                .map(|i| r.i8(data + i).map(f64::from))
                .collect::<C3dResult<_>>()?,
        ),
        2 => Values::Numbers(
            (0..count)
                .map(|i| r.i16(data + 2 * i).map(f64::from))
                .collect::<C3dResult<_>>()?,
        ),
        4 => Values::Numbers(
            (0..count)
                .map(|i| r.f32(data + 4 * i).map(f64::from))
                .collect::<C3dResult<_>>()?,
        ),
        other => return Err(format!("a parameter has the unknown type {other}")),
    };
    Ok(Parameter { dims, values })
}

/// The analog channels, scaled: (raw − OFFSET) · SCALE · GEN_SCALE.
fn analog_channels(
    r: &Reader<'_>,
    header: &Header,
    parameters: &BTreeMap<String, Parameter>,
) -> C3dResult<Vec<Vec<f64>>> {
    let numbers = |name: &str| parameters.get(name).map_or(&[][..], Parameter::numbers);
    let channels = numbers("ANALOG:USED")
        .first()
        .map_or(0, |&v| v.max(0.0) as usize);
    if channels == 0 || header.analog_per_frame == 0 {
        return Ok(Vec::new());
    }
    let subframes = header.analog_per_frame / channels;
    if subframes == 0 || subframes * channels != header.analog_per_frame {
        return Err(format!(
            "{} analog values per frame is not a multiple of its {channels} channels",
            header.analog_per_frame
        ));
    }
    if header.subframes != 0 && header.subframes != subframes {
        return Err(format!(
            "its header says {} analog samples per frame, its channels {subframes}",
            header.subframes
        ));
    }
    let frame = header.frame_bytes()?;
    // The whole data section must be in the file before it is allocated.
    r.slice(header.data_start, frame.saturating_mul(header.frames))?;
    let value = if header.float_data { 4 } else { 2 };
    let gen_scale = numbers("ANALOG:GEN_SCALE").first().copied().unwrap_or(1.0);
    let scale = numbers("ANALOG:SCALE");
    let offset = numbers("ANALOG:OFFSET");
    let mut out = vec![Vec::with_capacity(header.frames * subframes); channels];
    for f in 0..header.frames {
        let analog_at = header.data_start + f * frame + header.points * 4 * value;
        for s in 0..subframes {
            for (c, channel) in out.iter_mut().enumerate() {
                let at = analog_at + (s * channels + c) * value;
                let raw = if header.float_data {
                    r.f32(at)? as f64
                } else {
                    r.i16(at)? as f64
                };
                let o = offset.get(c).copied().unwrap_or(0.0);
                let k = scale.get(c).copied().unwrap_or(1.0);
                channel.push((raw - o) * k * gen_scale);
            }
        }
    }
    Ok(out)
}
