//! A lab's own files: the clinical 2-D panel against the BDS authors'
//! values, the COP from forces and moments, and the medio-lateral axis.

use swayfit::measures::{MeasureName, Protocol, compute_measures};
use swayfit::recording::{Axis, ReadOptions, Recording, RecordingError, read_recording};

fn real(name: &str) -> String {
    let path = format!("{}/tests/data/real/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn read(text: &str, opts: ReadOptions) -> Recording {
    read_recording(text, &opts).unwrap_or_else(|e| panic!("{e}"))
}

/// (trial, COParea cm², COPvelo cm/s, COPmfreq Hz) as the authors tabulate them.
fn authors_values() -> Vec<(String, f64, f64, f64)> {
    let table = real("BDSinfo_subset.tsv");
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (area, velo, mfreq) = (col("COParea"), col("COPvelo"), col("COPmfreq"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            let v = |i: usize| c[i].parse::<f64>().unwrap();
            (c[0].to_string(), v(area), v(velo), v(mfreq))
        })
        .collect()
}

/// The mean frequency by the Welch recipe the authors state (Hann,
/// nperseg N/2, noverlap N/4, constant detrend, trapezoidal moments), as
/// SciPy 1.17.1 computes it on these files (`scipy.signal.welch`,
/// `scipy.integrate.trapezoid`).
const SCIPY_MFREQ: [(&str, f64); 4] = [
    ("BDS00001", 0.2565681125575638),
    ("BDS00004", 0.32169676407273323),
    ("BDS00007", 0.39768459193135514),
    ("BDS00037", 0.2537504929203414),
];

#[test]
fn the_2d_panel_reproduces_the_authors_values() {
    for (trial, area_cm2, velo_cm_s, mfreq_hz) in authors_values() {
        let rec = read(&real(&format!("{trial}.txt")), ReadOptions::default());
        let p = rec
            .planar
            .unwrap_or_else(|| panic!("{trial}: no 2-D panel"));
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(
            rel(p.ellipse_area_95_mm2 / 100.0, area_cm2) < 1e-6,
            "{trial} area {} vs {area_cm2}",
            p.ellipse_area_95_mm2 / 100.0
        );
        assert!(
            rel(p.mean_velocity_mm_s / 10.0, velo_cm_s) < 1e-6,
            "{trial} velocity {} vs {velo_cm_s}",
            p.mean_velocity_mm_s / 10.0
        );
        let scipy = SCIPY_MFREQ.iter().find(|(t, _)| *t == trial).unwrap().1;
        assert!(rel(p.mean_frequency_hz, scipy) < 1e-9, "{trial} mfreq");
        // The authors' own column differs from their stated recipe by up
        // to 6e-4 (BDS00004); the rest agree to 1e-4.
        assert!(rel(p.mean_frequency_hz, mfreq_hz) < 1e-3, "{trial} mfreq");
        assert!((p.path_length_mm - p.mean_velocity_mm_s * 60.0).abs() < 1e-9);
        assert_eq!(rec.other_column.as_deref(), Some("COPy[cm]"));
    }
}

#[test]
fn per_axis_values_match_the_shared_readme() {
    // AP RMS 0.296 cm, ML RMS 0.169 cm for BDS00001 (README table).
    let rec = read(&real("BDS00001.txt"), ReadOptions::default());
    let p = rec.planar.unwrap();
    assert!((p.rms_ap_mm - 2.96).abs() < 0.005, "{}", p.rms_ap_mm);
    assert!((p.rms_ml_mm - 1.69).abs() < 0.005, "{}", p.rms_ml_mm);
    let ml = read(
        &real("BDS00001.txt"),
        ReadOptions {
            axis: Axis::Ml,
            ..ReadOptions::default()
        },
    );
    assert_eq!(ml.axis, Axis::Ml);
    assert_eq!(ml.column, "COPy[cm]");
    assert_eq!(ml.other_column.as_deref(), Some("COPx[cm]"));
    let rms = |r: &Recording| {
        compute_measures(&r.cop_mm, r.rate_hz, &Protocol::full_record())
            .unwrap()
            .measures
            .get(MeasureName::RMS)
    };
    assert!((rms(&ml) - 1.69).abs() < 0.005);
    // The panel is the same whichever axis is analysed.
    assert_eq!(ml.planar, rec.planar);
}

/// The first seven columns of a BDS file: time, forces and moments only.
fn forces_only(text: &str) -> String {
    text.lines()
        .map(|l| l.split('\t').take(7).collect::<Vec<_>>().join("\t"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn forces_and_moments_give_the_same_numbers_as_the_cop_columns() {
    for trial in ["BDS00001", "BDS00037"] {
        let text = real(&format!("{trial}.txt"));
        let cop = read(&text, ReadOptions::default());
        let forces = read(&forces_only(&text), ReadOptions::default());
        assert_eq!(forces.column, "-My[Nm]/Fz[N]");
        assert!(
            forces.column_reason.contains("computed from"),
            "{}",
            forces.column_reason
        );
        // The COP columns are the moments' COP rounded to 1e-6 cm.
        let worst = cop
            .cop_mm
            .iter()
            .zip(&forces.cop_mm)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{trial}: {worst} mm");
        let (a, b) = (cop.planar.unwrap(), forces.planar.unwrap());
        assert!((a.ellipse_area_95_mm2 / b.ellipse_area_95_mm2 - 1.0).abs() < 1e-5);
        assert!((a.mean_velocity_mm_s / b.mean_velocity_mm_s - 1.0).abs() < 1e-5);
        assert!(forces.warnings.is_empty(), "{:?}", forces.warnings);
    }
}

#[test]
fn a_moment_column_is_never_taken_as_the_cop() {
    let text = real("BDS00001.txt");
    let e = read_recording(
        &forces_only(&text),
        &ReadOptions {
            column: Some("My[Nm]".into()),
            ..ReadOptions::default()
        },
    )
    .unwrap_err();
    assert_eq!(e.code(), "not-cop-column");
    assert!(e.to_string().contains("-My[Nm]/Fz[N]"), "{e}");
}

#[test]
fn stepping_off_the_plate_is_refused_with_its_line() {
    let text = forces_only(&real("BDS00001.txt"));
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Row 4001 (line 4002): Fz drops to 20 N.
    let mut cells: Vec<String> = lines[4001].split('\t').map(String::from).collect();
    cells[3] = "20.0".into();
    lines[4001] = cells.join("\t");
    let e = read_recording(&lines.join("\n"), &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RecordingError::OffPlate { line: 4002, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("below 10 % of its median"), "{e}");
}

/// A point force at (x, y) on a plate whose moments are about an origin
/// z₀ below its surface (the plate makers' convention: My = −x·Fz − z₀·Fx,
/// Mx = y·Fz + z₀·Fy). The reader, told z₀, finds (x, y) back.
#[test]
fn the_plate_origin_depth_is_undone() {
    let z0_mm = 40.0;
    let mut text = String::from("time\tFx[N]\tFy[N]\tFz[N]\tMx[Nmm]\tMy[Nmm]\n");
    for i in 0..3000 {
        let t = i as f64 / 100.0;
        let (x, y) = (5.0 * (0.7 * t).sin(), 3.0 * (1.1 * t).cos());
        let (fx, fy, fz) = (4.0 * (0.3 * t).cos(), -6.0 + (0.9 * t).sin(), 650.0);
        let mx = y * fz + z0_mm * fy;
        let my = -x * fz - z0_mm * fx;
        text.push_str(&format!("{t:.2}\t{fx}\t{fy}\t{fz}\t{mx}\t{my}\n"));
    }
    let rec = read(
        &text,
        ReadOptions {
            plate_origin_z_mm: z0_mm,
            ..ReadOptions::default()
        },
    );
    let x_mean = (0..3000)
        .map(|i| 5.0 * (0.7 * i as f64 / 100.0).sin())
        .sum::<f64>()
        / 3000.0;
    for (i, v) in rec.cop_mm.iter().enumerate().step_by(97) {
        let x = 5.0 * (0.7 * i as f64 / 100.0).sin() - x_mean;
        assert!((v - x).abs() < 1e-9, "sample {i}: {v} vs {x}");
    }
    // Without z₀ the COP is off by z₀·Fx/Fz.
    let wrong = read(&text, ReadOptions::default());
    let off = (wrong.cop_mm[0] - rec.cop_mm[0]).abs();
    assert!(off > 0.05, "{off}");
}

/// The type-2 C3D fixture's own channels (moments about a transducer
/// origin 40 mm below the surface) as a text file: with plate_origin_z_mm
/// 40, the COP is ezc3d's for that plate (mean removed, both at 200 Hz).
#[test]
fn the_origin_convention_is_ezc3ds() {
    let path = format!("{}/tests/data/c3d/type2.c3d", env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(path).unwrap();
    let c3d = swayfit::recording::c3d::parse(&bytes).unwrap();
    let ch: Vec<Vec<f64>> = (0..c3d.analog_channels())
        .map(|c| c3d.analog_channel(c))
        .collect();
    let mut text = String::from("time\tFx[N]\tFy[N]\tFz[N]\tMx[Nmm]\tMy[Nmm]\n");
    for (i, fx) in ch[0].iter().enumerate() {
        let t = i as f64 / 200.0;
        text.push_str(&format!(
            "{t}\t{fx}\t{}\t{}\t{}\t{}\n",
            ch[1][i], ch[2][i], ch[3][i], ch[4][i]
        ));
    }
    // The 200-Hz COP before resampling: the 2-D panel's RMS per axis.
    let rec = read(
        &text,
        ReadOptions {
            plate_origin_z_mm: 40.0,
            ..ReadOptions::default()
        },
    );
    let reference = real("../c3d/type2.cop.csv");
    let (xs, ys): (Vec<f64>, Vec<f64>) = reference
        .lines()
        .skip(1)
        .map(|l| {
            let (x, y) = l.split_once(',').unwrap();
            (x.parse::<f64>().unwrap(), y.parse::<f64>().unwrap())
        })
        .unzip();
    let rms = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let p = rec.planar.unwrap();
    assert!(
        (p.rms_ap_mm - rms(&xs)).abs() < 0.01,
        "{} vs {}",
        p.rms_ap_mm,
        rms(&xs)
    );
    assert!(
        (p.rms_ml_mm - rms(&ys)).abs() < 0.01,
        "{} vs {}",
        p.rms_ml_mm,
        rms(&ys)
    );
    // The opposite sign would move the COP by 2·40·Fx/Fz: visibly.
    let flipped = read(
        &text,
        ReadOptions {
            plate_origin_z_mm: -40.0,
            ..ReadOptions::default()
        },
    );
    assert!((flipped.planar.unwrap().rms_ap_mm - rms(&xs)).abs() > 0.01);
}

#[test]
fn an_unnamed_axis_is_warned_about() {
    let mut text = String::from("time_s,sway_mm\n");
    for i in 0..2000 {
        let t = i as f64 / 100.0;
        text.push_str(&format!("{t},{}\n", 3.0 * (t * 1.3).sin()));
    }
    let rec = read(&text, ReadOptions::default());
    assert!(
        rec.warnings
            .iter()
            .any(|w| w.contains("does not say which axis")),
        "{:?}",
        rec.warnings
    );
    assert!(rec.planar.is_none());
}

/// The largest sample-by-sample difference of two COP traces, mm.
fn largest_gap_mm(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A BDS trial's forces and moments with the moments multiplied by
/// `scale` and their unit written as `unit`: in the header's brackets, on
/// a units row under the header, or nowhere.
fn moments_as(text: &str, scale: f64, unit: Option<&str>, units_row: bool) -> String {
    let forces = forces_only(text);
    let mut lines = forces.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let names: Vec<String> = header
        .iter()
        .map(|h| {
            let bare = h.split('[').next().unwrap();
            match (bare.starts_with('M'), unit, units_row) {
                (true, Some(u), false) => format!("{bare}[{u}]"),
                (true, _, _) => bare.to_string(),
                (false, _, true) => bare.to_string(),
                (false, _, false) => h.to_string(),
            }
        })
        .collect();
    let mut out = names.join("\t") + "\n";
    if units_row {
        let row: Vec<&str> = header
            .iter()
            .map(|h| match h.chars().next() {
                Some('T') => "s",
                Some('F') => "N",
                _ => unit.unwrap_or("Nm"),
            })
            .collect();
        out += &(row.join("\t") + "\n");
    }
    for l in lines {
        let cells: Vec<String> = l
            .split('\t')
            .enumerate()
            .map(|(i, c)| {
                if (4..7).contains(&i) {
                    format!("{}", c.trim().parse::<f64>().unwrap() * scale)
                } else {
                    c.to_string()
                }
            })
            .collect();
        out += &(cells.join("\t") + "\n");
    }
    out
}

/// Every listed spelling of N·m, N·cm and N·mm, in the header or on a
/// units row, gives the same COP as the trial's own N·m moments.
#[test]
fn moment_units_are_read_in_every_spelling() {
    let text = real("BDS00001.txt");
    let reference = read(&forces_only(&text), ReadOptions::default()).cop_mm;
    let spellings = [
        ("N.mm", 1000.0),
        ("Nmm", 1000.0),
        ("N·mm", 1000.0),
        ("N.cm", 100.0),
        ("Ncm", 100.0),
        ("N.m", 1.0),
        ("Nm", 1.0),
    ];
    for (unit, scale) in spellings {
        for units_row in [false, true] {
            let rec = read(
                &moments_as(&text, scale, Some(unit), units_row),
                ReadOptions::default(),
            );
            let worst = largest_gap_mm(&rec.cop_mm, &reference);
            assert!(worst < 1e-6, "{unit} (units row {units_row}): {worst} mm");
            assert!(
                !rec.warnings.iter().any(|w| w.contains("assumed N·m")),
                "{unit} (units row {units_row}): {:?}",
                rec.warnings
            );
        }
    }
}

/// Moments in N·mm with no unit anywhere: refused with the unit they look
/// like and the option that works; with it, the trial's own COP.
#[test]
fn moments_without_units_are_refused_with_the_unit_they_look_like() {
    use swayfit::recording::MomentUnits;
    let text = real("BDS00001.txt");
    let reference = read(&forces_only(&text), ReadOptions::default()).cop_mm;
    let bare = moments_as(&text, 1000.0, None, false);
    let e = read_recording(&bare, &ReadOptions::default()).unwrap_err();
    assert_eq!(e.code(), "implausible-units");
    assert!(
        e.to_string()
            .contains("the moments look like N·mm: pass moment_units=Nmm"),
        "{e}"
    );
    // units= is for COP columns and says so; it does not change the refusal.
    let e = read_recording(
        &bare,
        &ReadOptions {
            units: Some(swayfit::recording::Units::Cm),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("moment_units=Nmm"), "{e}");
    let rec = read(
        &bare,
        ReadOptions {
            moment_units: Some(MomentUnits::Nmm),
            ..Default::default()
        },
    );
    let worst = largest_gap_mm(&rec.cop_mm, &reference);
    assert!(worst < 1e-6, "{worst} mm");
    // N·m moments without a unit: read, and the assumption said.
    let plain = read(&moments_as(&text, 1.0, None, false), ReadOptions::default());
    assert!(
        plain.warnings.iter().any(|w| w.contains("assumed N·m")),
        "{:?}",
        plain.warnings
    );
}

#[path = "common/lab_day.rs"]
mod lab_day;

/// Four corner loads made from a real trial (its COP from its moments on
/// a board of known spacing, a tare offset and a gain error per sensor,
/// jittered time stamps) give back the trial's COP within 0.5 mm RMS after
/// the tare and the calibration — both axes.
#[test]
fn a_wii_board_gives_back_the_trial_s_cop() {
    use swayfit::recording::BoardOptions;
    let text = real("BDS00001.txt");
    let reference = read(&forces_only(&text), ReadOptions::default());
    let board = lab_day::wii_board(&text, 3.0, 1.0);
    let calibrated = ReadOptions {
        board: BoardOptions {
            tare_s: Some(3.0),
            gains: Some(lab_day::WII_GAINS.to_vec()),
            ..Default::default()
        },
        ..Default::default()
    };
    let rec = read(&board, calibrated.clone());
    let rms_gap = |a: &[f64], b: &[f64]| {
        let n = a.len().min(b.len());
        (a[..n]
            .iter()
            .zip(&b[..n])
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt()
    };
    let gap = rms_gap(&rec.cop_mm, &reference.cop_mm);
    assert!(gap < 0.5, "AP {gap} mm RMS; {:?}", rec.warnings);
    assert!(
        rec.warnings.iter().any(|w| w.contains("uneven")),
        "{:?}",
        rec.warnings
    );
    let (p, q) = (rec.planar.unwrap(), reference.planar.unwrap());
    assert!((p.rms_ml_mm - q.rms_ml_mm).abs() < 0.5, "{p:?} vs {q:?}");
    // Without the calibration the gains' error shows.
    let uncalibrated = read(
        &board,
        ReadOptions {
            board: BoardOptions {
                tare_s: Some(3.0),
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let raw_gap = rms_gap(&uncalibrated.cop_mm, &reference.cop_mm);
    assert!(raw_gap > 2.0 * gap, "{raw_gap} vs {gap}");
    // An 8-kg load is no one standing: refused with its line.
    let light = lab_day::wii_board(&text, 3.0, 8.0 / 70.0);
    let e = read_recording(&light, &calibrated).unwrap_err();
    assert_eq!(e.code(), "board-unloaded", "{e}");
    // A board with no area.
    let e = read_recording(
        &board,
        &ReadOptions {
            board: BoardOptions {
                size_mm: Some(vec![433.0, 0.0]),
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("board_size_mm"), "{e}");
}
