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
        let c3d = parse(&fixture(&format!("{name}.c3d"))).unwrap();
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
        compute_measures(&r.cop_ap_mm, r.rate_hz, &Protocol::full_record())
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
    let plates = [plate_cop(&c3d, 1).unwrap(), plate_cop(&c3d, 2).unwrap()];
    let net = net_cop(&c3d, &plates).unwrap();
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
        compute_measures(&r.cop_ap_mm, r.rate_hz, &Protocol::full_record())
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
    assert_eq!(asked.cop_ap_mm, rec.cop_ap_mm);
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
