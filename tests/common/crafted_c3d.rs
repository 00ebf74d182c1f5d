//! A small C3D writer for crafted files: the header, a parameter section of
//! records as given (offsets and dimensions may lie, as a hostile file's
//! do), and a data section of 16-bit analog values. The good files it
//! writes read like ezc3d's; the crafted ones are what the bounded reader
//! must refuse cheaply.
#![allow(dead_code)]

/// A parameter's stored values.
#[derive(Debug, Clone)]
pub enum Stored {
    I8(Vec<i8>),
    I16(Vec<i16>),
    F32(Vec<f32>),
    Text(String),
}

/// One parameter record.
#[derive(Debug, Clone)]
pub struct Record {
    pub group: i8,
    pub name: String,
    pub dims: Vec<u8>,
    pub values: Stored,
    /// The `next` offset to write instead of the true one (overlapping or
    /// lying records).
    pub next_override: Option<i16>,
}

impl Record {
    pub fn new(group: i8, name: &str, values: Stored) -> Record {
        let dims = match &values {
            Stored::I8(v) if v.len() > 1 => vec![v.len() as u8],
            Stored::I16(v) if v.len() > 1 => vec![v.len() as u8],
            Stored::F32(v) if v.len() > 1 => vec![v.len() as u8],
            Stored::Text(s) => vec![s.len() as u8],
            _ => Vec::new(),
        };
        Record {
            group,
            name: name.into(),
            dims,
            values,
            next_override: None,
        }
    }

    pub fn dims(mut self, dims: &[u8]) -> Record {
        self.dims = dims.to_vec();
        self
    }

    fn body(&self) -> Vec<u8> {
        let mut b = Vec::new();
        let (kind, data): (i8, Vec<u8>) = match &self.values {
            Stored::I8(v) => (1, v.iter().map(|x| *x as u8).collect()),
            Stored::I16(v) => (2, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
            Stored::F32(v) => (4, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
            Stored::Text(s) => (-1, s.as_bytes().to_vec()),
        };
        b.push(kind as u8);
        b.push(self.dims.len() as u8);
        b.extend(&self.dims);
        b.extend(data);
        b.push(0); // no description
        b
    }
}

/// The analog layout of a file.
#[derive(Debug, Clone)]
pub struct Analog {
    pub channels: u16,
    pub subframes: u16,
    pub frames: u16,
    pub frame_rate_hz: f32,
    /// Each channel's raw value at sample i.
    pub values: fn(usize, usize) -> i16,
}

/// Writes a C3D file (Intel, 16-bit analog data, no points) with `groups`
/// (id from 1, name) and `records`.
pub fn write(groups: &[(i8, &str)], records: &[Record], analog: &Analog) -> Vec<u8> {
    let mut params = vec![1u8, 0x50, 0, 84];
    for (id, name) in groups {
        params.push(name.len() as u8);
        params.push(id.wrapping_neg() as u8);
        params.extend(name.as_bytes());
        params.extend(3i16.to_le_bytes());
        params.push(0);
    }
    for (k, r) in records.iter().enumerate() {
        let body = r.body();
        params.push(r.name.len() as u8);
        params.push(r.group as u8);
        params.extend(r.name.as_bytes());
        let last = k + 1 == records.len();
        let next = r
            .next_override
            .unwrap_or(if last { 0 } else { body.len() as i16 + 2 });
        params.extend(next.to_le_bytes());
        params.extend(body);
    }
    let blocks = params.len().div_ceil(512).max(1);
    params[2] = blocks.min(255) as u8;
    params.resize(blocks * 512, 0);
    let data_start_block = 2 + blocks;
    let mut out = vec![0u8; 512];
    let word = |out: &mut Vec<u8>, n: usize, v: i16| {
        out[2 * (n - 1)..2 * n].copy_from_slice(&v.to_le_bytes());
    };
    out[0] = 2;
    out[1] = 0x50;
    word(&mut out, 2, 0);
    word(&mut out, 3, (analog.channels * analog.subframes) as i16);
    word(&mut out, 4, 1);
    word(&mut out, 5, analog.frames as i16);
    out[12..16].copy_from_slice(&1.0f32.to_le_bytes());
    word(&mut out, 9, data_start_block as i16);
    word(&mut out, 10, analog.subframes as i16);
    out[20..24].copy_from_slice(&analog.frame_rate_hz.to_le_bytes());
    out.extend(params);
    let samples = analog.frames as usize * analog.subframes as usize;
    for i in 0..samples {
        for c in 0..analog.channels as usize {
            out.extend((analog.values)(c, i).to_le_bytes());
        }
    }
    out
}

/// A person of ~700 N standing still on a type-2 plate: Fz 700 N, the COP
/// swaying ±5 mm (My = −x·Fz), 1 N per unit.
fn standing(channel: usize, i: usize) -> i16 {
    let x_mm = 5.0 * (i as f64 * 0.013).sin();
    let y_mm = 3.0 * (i as f64 * 0.007).cos();
    match channel % 6 {
        2 => 700,
        3 => (y_mm * 700.0 / 100.0) as i16,  // Mx in 100 N·mm
        4 => (-x_mm * 700.0 / 100.0) as i16, // My in 100 N·mm
        _ => 0,
    }
}

/// The parameter records of `plates` type-2 platforms on six channels each
/// (`shared`: all on channels 1–6), with `used` as FORCE_PLATFORM:USED.
pub fn platform_records(plates: usize, used: Stored, shared: bool) -> Vec<Record> {
    let channels = if shared { 6 } else { 6 * plates };
    let mut scale = vec![1.0f32; channels];
    for (c, s) in scale.iter_mut().enumerate() {
        if matches!(c % 6, 3 | 4) {
            *s = 100.0;
        }
    }
    let channel: Vec<i16> = (0..plates)
        .flat_map(|p| {
            (1..=6).map(move |k| {
                if shared {
                    k
                } else {
                    (6 * p + k as usize) as i16
                }
            })
        })
        .collect();
    let corners: Vec<f32> = (0..plates)
        .flat_map(|p| {
            let x0 = 600.0 * p as f32;
            [
                x0 + 250.0,
                200.0,
                0.0,
                x0 - 250.0,
                200.0,
                0.0,
                x0 - 250.0,
                -200.0,
                0.0,
                x0 + 250.0,
                -200.0,
                0.0,
            ]
        })
        .collect();
    let two_dims = |n: usize| vec![(n / plates) as u8, plates as u8];
    vec![
        Record::new(1, "USED", Stored::I16(vec![channels as i16])),
        Record::new(1, "SCALE", Stored::F32(scale.clone())).dims(&[channels as u8]),
        Record::new(1, "OFFSET", Stored::I16(vec![0; channels])).dims(&[channels as u8]),
        Record::new(1, "GEN_SCALE", Stored::F32(vec![1.0])),
        Record::new(2, "USED", used),
        Record::new(2, "TYPE", Stored::I16(vec![2; plates])).dims(&[plates as u8]),
        Record::new(2, "CHANNEL", Stored::I16(channel)).dims(&two_dims(6 * plates)),
        Record::new(2, "CORNERS", Stored::F32(corners)).dims(&[3, 4, plates as u8]),
        Record::new(2, "ORIGIN", Stored::F32(vec![0.0; 3 * plates])).dims(&[3, plates as u8]),
    ]
}

pub const GROUPS: [(i8, &str); 2] = [(1, "ANALOG"), (2, "FORCE_PLATFORM")];

/// A good file: one type-2 plate, 30 s at 100 Hz (frames of one sample).
pub fn good() -> Vec<u8> {
    let records = platform_records(1, Stored::I16(vec![1]), false);
    write(&GROUPS, &records, &standing_analog(6, 1, 3000, 100.0))
}

pub fn standing_analog(channels: u16, subframes: u16, frames: u16, rate: f32) -> Analog {
    Analog {
        channels,
        subframes,
        frames,
        frame_rate_hz: rate,
        values: standing,
    }
}

/// Parameter records that overlap: each says the next starts 5 bytes on,
/// while its own values (a 255 × 255 byte array) run 65 kB past it; the
/// unbounded reader read every one as a new 65-kB parameter.
pub fn overlapping_records() -> Vec<u8> {
    let mut records = platform_records(1, Stored::I16(vec![1]), false);
    for k in 0..20 {
        let mut r = Record::new(1, "X", Stored::I8(vec![1; 255 * 255])).dims(&[255, 255]);
        r.name = format!("X{k:04}");
        r.next_override = Some(7);
        records.insert(0, r);
    }
    write(&GROUPS, &records, &standing_analog(6, 1, 3000, 100.0))
}

/// FORCE_PLATFORM:USED stored as the float 3e38.
pub fn float_used() -> Vec<u8> {
    let records = platform_records(1, Stored::F32(vec![3e38]), false);
    write(&GROUPS, &records, &standing_analog(6, 1, 3000, 100.0))
}

/// 250 plates declared, every one on the same six channels.
pub fn many_plates() -> Vec<u8> {
    let records = platform_records(250, Stored::I16(vec![250]), true);
    write(&GROUPS, &records, &standing_analog(6, 40, 2000, 500.0))
}

/// A large data section: 65,535 frames of 40 samples of 6 channels (31 MB,
/// 2.6 million samples per channel at 20 kHz).
pub fn large_data() -> Vec<u8> {
    let records = platform_records(1, Stored::I16(vec![1]), false);
    let analog = Analog {
        values: |c, _| if c == 2 { 700 } else { 0 },
        ..standing_analog(6, 40, 65_535, 500.0)
    };
    write(&GROUPS, &records, &analog)
}

/// Gzip of `bytes` (the form a hostile upload takes: small on the wire).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    e.write_all(bytes).expect("gzip");
    e.finish().expect("gzip")
}
