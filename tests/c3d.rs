//! C3D force platforms against ezc3d: the fixtures in tests/data/c3d were
//! written by ezc3d 1.7.2 from a real BDS trial (`make_fixtures.py` beside
//! them), each with ezc3d's own COP; swayfit's must agree within 0.01 mm.
//! Truncated and mutated files never panic and never allocate more than a
//! small multiple of their size.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use swayfit::measures::{MeasureName, Protocol, compute_measures};
use swayfit::recording::c3d::{net_cop, parse, plate_cop};
use swayfit::recording::{Axis, ReadOptions, read_recording, read_recording_bytes};

/// Counts each thread's live bytes and their peak (tests run in parallel
/// threads), to bound what a parse allocates.
struct Counting;

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn track(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let now = live.get().saturating_add_signed(delta);
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        track(layout.size() as isize);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        track(-(layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
    // As the system allocator grows a block (in place where it can), not
    // as a second block beside the first.
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        track(new_size as isize - layout.size() as isize);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn fixture(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/data/c3d/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// ezc3d's COP of platform 1 in the plate's frame, mm.
fn ezc3d_cop(name: &str) -> Vec<(f64, f64)> {
    let text = String::from_utf8(fixture(&format!("{name}.cop.csv"))).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let (x, y) = l.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

/// The largest distance on either axis between a COP and ezc3d's, mm.
fn worst_mm(cop: &swayfit::recording::c3d::PlateCop, reference: &[(f64, f64)]) -> f64 {
    cop.x_mm
        .iter()
        .zip(&cop.y_mm)
        .zip(reference)
        .map(|((x, y), (rx, ry))| (x - rx).abs().max((y - ry).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn every_plate_type_gives_ezc3ds_cop() {
    for name in ["type1", "type2", "type3", "type4", "rotated"] {
        let bytes = fixture(&format!("{name}.c3d"));
        let c3d = parse(&bytes).unwrap();
        assert_eq!(c3d.analog_rate_hz(), 200.0);
        let cop = plate_cop(&c3d, 1).unwrap();
        let reference = ezc3d_cop(name);
        assert_eq!(cop.x_mm.len(), reference.len(), "{name}");
        let worst = worst_mm(&cop, &reference);
        assert!(worst < 0.01, "{name}: {worst} mm from ezc3d");
    }
}

/// The first 12 s of the BDS trial the fixtures were made from, AP and ML.
fn bds_head() -> swayfit::recording::Recording {
    let path = format!(
        "{}/tests/data/real/BDS00001.txt",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let head: String = text
        .lines()
        .take(1 + 1199)
        .map(|l| format!("{l}\n"))
        .collect();
    read_recording(&head, &ReadOptions::default()).unwrap()
}

#[test]
fn a_c3d_gives_the_numbers_of_the_text_file_it_was_made_from() {
    let text = bds_head();
    let measures = |r: &swayfit::recording::Recording| {
        compute_measures(&r.cop_mm, r.rate_hz, &Protocol::full_record())
            .unwrap()
            .measures
    };
    let m_text = measures(&text);
    for name in ["type1", "type2", "type4", "rotated"] {
        let rec = read_recording_bytes(&fixture(&format!("{name}.c3d")), &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(rec.source_rate_hz, 200.0);
        assert_eq!(rec.rate_hz, 100.0);
        assert!(
            rec.column_reason.contains("C3D force platform 1"),
            "{}",
            rec.column_reason
        );
        let m = measures(&rec);
        for k in [MeasureName::RMS, MeasureName::MD] {
            let ratio = m.get(k) / m_text.get(k);
            assert!((ratio - 1.0).abs() < 0.01, "{name} {k:?}: {ratio}");
        }
        let (p, q) = (rec.planar.unwrap(), text.planar.unwrap());
        assert!(
            (p.ellipse_area_95_mm2 / q.ellipse_area_95_mm2 - 1.0).abs() < 0.01,
            "{name}"
        );
    }
    // The ML axis of a C3D is the plate's y.
    let ml = read_recording_bytes(
        &fixture("type2.c3d"),
        &ReadOptions {
            axis: Axis::Ml,
            ..ReadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(ml.column, "platform 1 y");
    assert_eq!(ml.axis, Axis::Ml);
}

#[test]
fn a_foot_on_each_plate_reads_their_net_cop() {
    let bytes = fixture("two_plates.c3d");
    let c3d = parse(&bytes).unwrap();
    let net = net_cop(&c3d, &[1, 2]).unwrap();
    let reference = ezc3d_cop("two_plates");
    let worst = worst_mm(&net, &reference);
    assert!(worst < 0.01, "net COP {worst} mm from ezc3d's");
    // Read by default: both plates carry weight, so the net COP, said so;
    // the same AP measures as the text trial it was made from.
    let rec = read_recording_bytes(&bytes, &ReadOptions::default()).unwrap();
    assert_eq!(rec.column, "platforms net x");
    assert!(
        rec.warnings.iter().any(|w| w.contains("share the weight")),
        "{:?}",
        rec.warnings
    );
    let rms = |r: &swayfit::recording::Recording| {
        compute_measures(&r.cop_mm, r.rate_hz, &Protocol::full_record())
            .unwrap()
            .measures
            .get(MeasureName::RMS)
    };
    assert!((rms(&rec) / rms(&bds_head()) - 1.0).abs() < 0.01);
    // One foot's plate alone is not the body's COP (its ML sway differs).
    let one = read_recording_bytes(
        &bytes,
        &ReadOptions {
            plate: Some(2),
            ..ReadOptions::default()
        },
    )
    .unwrap();
    let ml = |r: &swayfit::recording::Recording| r.planar.unwrap().rms_ml_mm;
    assert!(
        (ml(&one) / ml(&rec) - 1.0).abs() > 0.05,
        "{} vs {}",
        ml(&one),
        ml(&rec)
    );
    let asked = read_recording_bytes(
        &bytes,
        &ReadOptions {
            plate: Some(0),
            ..ReadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(asked.cop_mm, rec.cop_mm);
}

#[test]
fn several_plates_read_the_loaded_one_or_the_one_asked() {
    let bytes = fixture("rotated.c3d");
    let rec = read_recording_bytes(&bytes, &ReadOptions::default()).unwrap();
    assert!(
        rec.warnings
            .iter()
            .any(|w| w.contains("platform 1 carries the weight")),
        "{:?}",
        rec.warnings
    );
    let e = read_recording_bytes(
        &bytes,
        &ReadOptions {
            plate: Some(2),
            ..ReadOptions::default()
        },
    )
    .unwrap_err();
    // Plate 2 carries 5 N of noise: no one stands on it.
    assert_eq!(e.code(), "bad-c3d");
    assert!(e.to_string().contains("choose the platform"), "{e}");
    let e = read_recording_bytes(
        &bytes,
        &ReadOptions {
            plate: Some(3),
            ..ReadOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("not a platform 3"), "{e}");
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1024))]

        /// A C3D cut anywhere, or with bytes changed anywhere, is read or
        /// refused; parsing it allocates at most 8 × its size (+ 64 kB).
        #[test]
        fn truncated_and_mutated_files_never_panic(
            cut in 0usize..59_392,
            flips in proptest::collection::vec((0usize..59_392, any::<u8>()), 0..12),
        ) {
            let mut bytes = fixture("type2.c3d");
            for (at, value) in flips {
                if let Some(b) = bytes.get_mut(at) {
                    *b = value;
                }
            }
            bytes.truncate(cut.max(2));
            let before = LIVE.with(Cell::get);
            PEAK.with(|p| p.set(before));
            let parsed = parse(&bytes);
            let peak = PEAK.with(Cell::get) - before;
            prop_assert!(peak <= 8 * bytes.len() + 65_536, "{peak} bytes for a {}-byte file", bytes.len());
            if let Ok(c3d) = parsed {
                let _ = plate_cop(&c3d, 1);
            }
            let _ = read_recording_bytes(&bytes, &ReadOptions::default());
        }
    }
}

#[path = "common/crafted_c3d.rs"]
mod crafted_c3d;

mod crafted {
    use super::crafted_c3d::{self as craft, Record, Stored};
    use super::*;
    use proptest::prelude::*;
    use std::time::Duration;

    /// Reads `bytes` on a thread of its own: the outcome, the bytes it
    /// allocated at its peak beyond the input, or a failure when it has not
    /// finished within `within` (a hang, not a timing).
    fn read_bounded(bytes: Vec<u8>, within: Duration) -> (Result<(), String>, usize) {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            PEAK.with(|p| p.set(LIVE.with(Cell::get)));
            let before = LIVE.with(Cell::get);
            let outcome = read_recording_bytes(&bytes, &ReadOptions::default())
                .map(|_| ())
                .map_err(|e| format!("{}: {e}", e.code()));
            let peak = PEAK.with(Cell::get) - before;
            let _ = tx.send((outcome, peak));
        });
        rx.recv_timeout(within)
            .unwrap_or_else(|_| panic!("the read did not finish within {within:?}"))
    }

    /// What band-limited resampling costs whatever the record's length:
    /// its sinc table (256 taps, 256-fold oversampled), built once per
    /// resampled axis. A small file at another rate than 100 Hz pays it on
    /// top of its size (a 10-s, 200-Hz file: about 1.6 MB), which is a
    /// fixed cost and no bomb.
    fn resampler_table_bytes() -> usize {
        static BYTES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
        *BYTES.get_or_init(|| {
            let x = vec![0.0; 64];
            PEAK.with(|p| p.set(LIVE.with(Cell::get)));
            let before = LIVE.with(Cell::get);
            let _ = swayfit::recording::resample(&x, 200.0, 100.0);
            PEAK.with(Cell::get) - before
        })
    }

    #[test]
    fn the_writer_makes_files_that_read() {
        let (outcome, _) = read_bounded(craft::good(), Duration::from_secs(10));
        outcome.unwrap();
        let bytes = craft::good();
        let rec = read_recording_bytes(&bytes, &ReadOptions::default()).unwrap();
        assert_eq!(rec.source_rate_hz, 100.0);
        let rms = rec.planar.unwrap().rms_ap_mm;
        assert!((rms - 5.0 / 2f64.sqrt()).abs() < 0.1, "{rms}");
    }

    /// The bombs the hostile-input probe found, plain and gzipped: each
    /// refused with a code, within seconds and tens of MB, never hanging.
    #[test]
    fn crafted_files_are_refused_cheaply() {
        let cases: [(&str, Vec<u8>, &str); 4] = [
            (
                "overlapping records",
                craft::overlapping_records(),
                "overlap",
            ),
            ("USED as 3e38", craft::float_used(), "not a whole number"),
            ("250 plates", craft::many_plates(), "at most 32"),
            (
                "a large data section",
                craft::large_data(),
                "analog samples per channel",
            ),
        ];
        for (what, bytes, says) in cases {
            let gz = craft::gzip(&bytes);
            for (form, body) in [("plain", bytes.clone()), ("gzip", gz.clone())] {
                let (outcome, peak) = read_bounded(body, Duration::from_secs(20));
                let e = outcome.expect_err(what);
                assert!(
                    e.starts_with("bad-c3d") && e.contains(says),
                    "{what}, {form}: {e}"
                );
                // Beyond the input: the decompressed copy of a gzip file and
                // what the parameter section holds.
                let allowed = if form == "gzip" { bytes.len() * 2 } else { 0 } + 2_000_000;
                eprintln!("{what}, {form}: refused in {peak} bytes beyond the input");
                assert!(peak < allowed, "{what}, {form}: {peak} bytes");
            }
            assert!(gz.len() < 400_000, "{what}: {} bytes gzipped", gz.len());
        }
    }

    /// A group record with id −128 (no parameter can belong to it: their
    /// ids run 1–127) is skipped, not negated past i8 (found by the
    /// generated files below).
    #[test]
    fn a_group_numbered_minus_128_is_skipped() {
        let groups = [craft::GROUPS[0], craft::GROUPS[1], (i8::MIN, "ODD")];
        let bytes = craft::write(
            &groups,
            &craft::platform_records(1, Stored::I16(vec![1]), false),
            &craft::standing_analog(6, 1, 3000, 100.0),
        );
        let rec = read_recording_bytes(&bytes, &ReadOptions::default());
        assert!(rec.is_ok(), "{rec:?}");
    }

    fn with_records(edit: impl Fn(&mut Vec<Record>)) -> Vec<u8> {
        let mut records = craft::platform_records(1, Stored::I16(vec![1]), false);
        edit(&mut records);
        craft::write(
            &craft::GROUPS,
            &records,
            &craft::standing_analog(6, 1, 3000, 100.0),
        )
    }

    #[test]
    fn a_cop_off_the_plate_or_a_flipping_load_is_refused() {
        // A moment channel scaled by 1e30: the COP runs kilometres away.
        let huge = with_records(|r| {
            r[1] = Record::new(1, "SCALE", Stored::F32(vec![1.0, 1.0, 1.0, 1.0, 1e30, 1.0]))
                .dims(&[6]);
        });
        let e = read_recording_bytes(&huge, &ReadOptions::default()).unwrap_err();
        assert_eq!(e.code(), "bad-c3d");
        assert!(e.to_string().contains("farther than"), "{e}");
        // A moment scaled so that the sway is 20 cm RMS, still on the plate.
        let wide = with_records(|r| {
            r[1] = Record::new(
                1,
                "SCALE",
                Stored::F32(vec![1.0, 1.0, 1.0, 1.0, 6000.0, 1.0]),
            )
            .dims(&[6]);
        });
        let e = read_recording_bytes(&wide, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("quiet standing"), "{e}");
        // Fz flipping sign every sample: no one stands on such a plate.
        let mut analog = craft::standing_analog(6, 1, 3000, 100.0);
        analog.values = |c, i| match c {
            2 => {
                if i % 2 == 0 {
                    700
                } else {
                    -700
                }
            }
            _ => 0,
        };
        let flipping = craft::write(
            &craft::GROUPS,
            &craft::platform_records(1, Stored::I16(vec![1]), false),
            &analog,
        );
        let e = read_recording_bytes(&flipping, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("direction of the load"), "{e}");
    }

    /// The limits are read before a sample is decoded: a file over the
    /// duration limit is refused for its duration.
    #[test]
    fn the_duration_and_rate_are_checked_before_the_data() {
        let bytes = craft::write(
            &craft::GROUPS,
            &craft::platform_records(1, Stored::I16(vec![1]), false),
            &craft::standing_analog(6, 1, 3000, 100.0),
        );
        let short = ReadOptions {
            limits: swayfit::recording::RecordingLimits {
                max_duration_s: 10.0,
                ..Default::default()
            },
            ..ReadOptions::default()
        };
        let e = read_recording_bytes(&bytes, &short).unwrap_err();
        assert_eq!(e.code(), "recording-too-long", "{e}");
        let slow = craft::write(
            &craft::GROUPS,
            &craft::platform_records(1, Stored::I16(vec![1]), false),
            &craft::standing_analog(6, 1, 3000, 1.0),
        );
        let e = read_recording_bytes(&slow, &ReadOptions::default()).unwrap_err();
        assert_eq!(e.code(), "rate-out-of-range", "{e}");
    }

    /// One of the parameters a plate reads, with any type and value.
    fn any_record() -> impl Strategy<Value = Record> {
        let names = prop_oneof![
            Just((1i8, "USED")),
            Just((1, "SCALE")),
            Just((1, "OFFSET")),
            Just((1, "GEN_SCALE")),
            Just((2, "USED")),
            Just((2, "TYPE")),
            Just((2, "CHANNEL")),
            Just((2, "CORNERS")),
            Just((2, "ORIGIN")),
            Just((2, "CAL_MATRIX")),
            Just((3, "UNITS")),
        ];
        let number = prop_oneof![
            -3.0f32..300.0,
            Just(3e38f32),
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(0.5f32),
            (0u16..300).prop_map(f32::from),
        ];
        let values = prop_oneof![
            proptest::collection::vec(any::<i16>(), 0..40).prop_map(Stored::I16),
            proptest::collection::vec(number, 0..40).prop_map(Stored::F32),
            proptest::collection::vec(any::<i8>(), 0..40).prop_map(Stored::I8),
            "[a-z]{0,4}".prop_map(Stored::Text),
        ];
        (
            names,
            values,
            proptest::option::of(proptest::collection::vec(any::<u8>(), 0..4)),
            proptest::option::of(-10i16..400),
        )
            .prop_map(|((group, name), values, dims, next)| {
                let mut r = Record::new(group, name, values);
                if let Some(d) = dims {
                    r.dims = d;
                }
                r.next_override = next;
                r
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Generated headers and parameter sections (not only mutations of
        /// good files): each is read or refused with a code, within a fixed
        /// multiple of its size and without hanging.
        #[test]
        fn generated_files_are_read_or_refused_within_their_budget(
            extra in proptest::collection::vec(any_record(), 0..12),
            channels in 0u16..14,
            subframes in 0u16..6,
            frames in 0u16..3000,
            rate in prop_oneof![Just(100.0f32), Just(0.0), Just(-5.0), Just(f32::NAN), 1.0f32..5000.0],
        ) {
            let mut records = craft::platform_records(1, Stored::I16(vec![1]), false);
            records.extend(extra);
            let groups = [(1, "ANALOG"), (2, "FORCE_PLATFORM"), (3, "POINT")];
            let analog = craft::standing_analog(channels, subframes, frames, rate);
            let bytes = craft::write(&groups, &records, &analog);
            let size = bytes.len();
            let (outcome, peak) = read_bounded(bytes, Duration::from_secs(20));
            if let Err(e) = &outcome {
                prop_assert!(!e.starts_with(':'), "{e}");
            }
            let fixed = 1_000_000 + resampler_table_bytes();
            prop_assert!(peak <= 16 * size + fixed, "{peak} bytes for a {size}-byte file");
        }
    }
}
