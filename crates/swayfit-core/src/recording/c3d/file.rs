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

/// A C3D file's parameters and where its analog samples lie. The samples
/// stay in the file's bytes and are decoded one at a time
/// ([`C3dFile::analog_value`]), so reading a plate costs its COP, never a
/// copy of every channel.
#[derive(Debug, Clone)]
pub struct C3dFile<'a> {
    /// `GROUP:NAME` (upper case) → parameter.
    pub parameters: BTreeMap<String, Parameter>,
    /// Video frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Analog samples per channel per frame.
    pub subframes: usize,
    analog: AnalogLayout,
    reader: Reader<'a>,
}

/// The data section's analog part: where each frame's analog values start,
/// their size and the per-channel scaling.
#[derive(Debug, Clone)]
struct AnalogLayout {
    channels: usize,
    frames: usize,
    /// Byte of frame 0's first analog value.
    first_at: usize,
    frame_bytes: usize,
    float_data: bool,
    gen_scale: f64,
    scale: Vec<f64>,
    offset: Vec<f64>,
}

impl C3dFile<'_> {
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

    /// How many analog channels the data section holds (`ANALOG:USED`).
    pub fn analog_channels(&self) -> usize {
        self.analog.channels
    }

    /// Samples per analog channel (frames × subframes), 0 without channels.
    pub fn analog_samples(&self) -> usize {
        if self.analog.channels == 0 {
            return 0;
        }
        self.analog.frames * self.subframes
    }

    /// Channel `channel`'s sample `sample` (both from 0), scaled:
    /// (raw − OFFSET) · SCALE · GEN_SCALE; NaN outside the data (the
    /// section was checked to be in the file when it was parsed).
    pub fn analog_value(&self, channel: usize, sample: usize) -> f64 {
        let a = &self.analog;
        if channel >= a.channels || self.subframes == 0 {
            return f64::NAN;
        }
        let (frame, sub) = (sample / self.subframes, sample % self.subframes);
        let value = if a.float_data { 4 } else { 2 };
        let at = a.first_at + frame * a.frame_bytes + (sub * a.channels + channel) * value;
        let raw = if a.float_data {
            self.reader.f32(at).map(f64::from)
        } else {
            self.reader.i16(at).map(f64::from)
        };
        let o = a.offset.get(channel).copied().unwrap_or(0.0);
        let k = a.scale.get(channel).copied().unwrap_or(1.0);
        raw.map_or(f64::NAN, |raw| (raw - o) * k * a.gen_scale)
    }

    /// Every sample of one channel (for checks and tools; the plates read
    /// theirs sample by sample).
    pub fn analog_channel(&self, channel: usize) -> Vec<f64> {
        (0..self.analog_samples())
            .map(|i| self.analog_value(channel, i))
            .collect()
    }
}

/// The most a count stored in a parameter may be (plates, channels): a
/// real file has a few dozen; a float such as 3e38 is a corrupt one.
pub const MAX_PARAMETER_COUNT: usize = 65_535;

/// A parameter value that must be a whole number in `0..=max` (a count, an
/// index, a type), stored as an integer or as an exact float.
pub fn whole_number(value: f64, what: &str, max: usize) -> C3dResult<usize> {
    if value.is_finite() && value >= 0.0 && value.fract() == 0.0 && value <= max as f64 {
        return Ok(value as usize);
    }
    Err(format!(
        "{what} is {value}, not a whole number from 0 to {max}"
    ))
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
#[derive(Clone, Copy)]
struct Reader<'a> {
    bytes: &'a [u8],
    processor: Processor,
}

impl std::fmt::Debug for Reader<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Reader({} bytes, {:?})",
            self.bytes.len(),
            self.processor
        )
    }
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

/// Reads the parameters of a C3D file and checks that its data section is
/// in it; no sample is decoded (see [`C3dFile::analog_value`]).
pub fn parse(bytes: &[u8]) -> C3dResult<C3dFile<'_>> {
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
    let (analog, subframes) = analog_layout(&r, &header, &parameters)?;
    Ok(C3dFile {
        parameters,
        frame_rate_hz: header.frame_rate_hz,
        subframes,
        analog,
        reader: r,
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

/// The parameter section's largest size: its header counts its 512-byte
/// blocks in one byte. Every record must lie inside it, which bounds the
/// records (and what they allocate) whatever the file's length.
const MAX_PARAMETER_BYTES: usize = 255 * BLOCK;

/// Every group's parameters, by `GROUP:NAME`. Records follow each other:
/// one whose values run past the start of the next (overlapping records,
/// each re-reading the same bytes as a new parameter) is refused.
fn parameters(r: &Reader<'_>, start: usize) -> C3dResult<BTreeMap<String, Parameter>> {
    let mut groups: BTreeMap<i8, String> = BTreeMap::new();
    let mut pending: Vec<(i8, String, Parameter)> = Vec::new();
    let section_end = (start + MAX_PARAMETER_BYTES).min(r.bytes.len());
    let section = Reader {
        bytes: &r.bytes[..section_end],
        processor: r.processor,
    };
    let mut at = start + 4;
    // A record is at least 5 bytes, and each starts past the last one.
    while at < section_end {
        let name_len = section.i8(at)?.unsigned_abs() as usize;
        if name_len == 0 {
            break;
        }
        let id = section.i8(at + 1)?;
        let name = String::from_utf8_lossy(section.slice(at + 2, name_len)?)
            .trim()
            .to_ascii_uppercase();
        let offset_at = at + 2 + name_len;
        let next = section.i16(offset_at)?;
        let body = offset_at + 2;
        let next_at = (next > 0).then(|| offset_at + next as usize);
        if id < 0 {
            // Group −128 has no counterpart: parameter ids run 1–127.
            if let Some(group) = id.checked_neg() {
                groups.insert(group, name);
            }
        } else if id > 0 {
            let (p, end) = parameter(&section, body)?;
            if let Some(next_at) = next_at.filter(|&n| end > n) {
                return Err(format!(
                    "parameter {name}'s values end at byte {end}, past the next record at byte {next_at}: its records overlap"
                ));
            }
            pending.push((id, name, p));
        }
        match next_at {
            Some(n) => at = n,
            None => break,
        }
    }
    Ok(pending
        .into_iter()
        .filter_map(|(id, name, p)| Some((format!("{}:{name}", groups.get(&id)?), p)))
        .collect())
}

/// One parameter's type, dimensions and values at `at`, and the byte just
/// past its values.
fn parameter(r: &Reader<'_>, at: usize) -> C3dResult<(Parameter, usize)> {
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
    // The values must be in the section before they are allocated.
    let bytes = count.saturating_mul(size.max(1));
    r.slice(data, bytes)?;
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
    Ok((Parameter { dims, values }, data + bytes))
}

/// Where the analog channels lie and how they are scaled, and the analog
/// samples per frame; the whole data section must be in the file.
fn analog_layout(
    r: &Reader<'_>,
    header: &Header,
    parameters: &BTreeMap<String, Parameter>,
) -> C3dResult<(AnalogLayout, usize)> {
    let numbers = |name: &str| parameters.get(name).map_or(&[][..], Parameter::numbers);
    let channels = match numbers("ANALOG:USED").first() {
        Some(&v) => whole_number(v, "ANALOG:USED", MAX_PARAMETER_COUNT)?,
        None => 0,
    };
    let empty = AnalogLayout {
        channels: 0,
        frames: header.frames,
        first_at: 0,
        frame_bytes: 0,
        float_data: header.float_data,
        gen_scale: 1.0,
        scale: Vec::new(),
        offset: Vec::new(),
    };
    if channels == 0 || header.analog_per_frame == 0 {
        return Ok((empty, header.subframes));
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
    // The whole data section must be in the file before a sample is read.
    let data_bytes = frame
        .checked_mul(header.frames)
        .ok_or("its data section's size overflows")?;
    r.slice(header.data_start, data_bytes)?;
    let value = if header.float_data { 4 } else { 2 };
    let finite = |name: &str| -> C3dResult<Vec<f64>> {
        let v = numbers(name);
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(format!("{name}[{}] is {}, not a number", i + 1, v[i])),
            None => Ok(v.to_vec()),
        }
    };
    let gen_scale = finite("ANALOG:GEN_SCALE")?.first().copied().unwrap_or(1.0);
    let layout = AnalogLayout {
        channels,
        frames: header.frames,
        first_at: header.data_start + header.points * 4 * value,
        frame_bytes: frame,
        float_data: header.float_data,
        gen_scale,
        scale: finite("ANALOG:SCALE")?,
        offset: finite("ANALOG:OFFSET")?,
    };
    Ok((layout, subframes))
}
