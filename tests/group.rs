//! `swayfit group` on a simulated study with known effects: five subjects
//! of different stiffness, eyes closed doubling the noise gain K_N and
//! leaving the controller alone, two 60-s trials per condition. The mixed
//! model finds the doubling inside its interval and no change of K_P/mgh.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use swayfit::model::{Body, ControlParams, SimConfig, simulate};

fn trial(path: &Path, params: &ControlParams, seed: u64) {
    let s = simulate(
        params,
        &Body::default(),
        &SimConfig {
            duration_s: 60.0,
            seed,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut out = Vec::new();
    s.write_csv(&mut out).unwrap();
    std::fs::write(path, out).unwrap();
}

/// The study's folder and subjects table.
fn study(dir: &Path) -> std::path::PathBuf {
    let mut table = String::from("file,subject,age,sex,height_m,mass_kg,vision,surface,trial\n");
    let base = ControlParams::center_normal();
    for s in 0..5u64 {
        let stiffness = 0.9 + 0.05 * s as f64;
        for (vision, kn_factor) in [("open", 1.0), ("closed", 2.0)] {
            for repeat in 0..2u64 {
                let name = format!("S{s}-{vision}-{repeat}.csv");
                let params = ControlParams {
                    kp: base.kp * stiffness,
                    kn: base.kn * kn_factor,
                    ..base
                };
                trial(
                    &dir.join(&name),
                    &params,
                    100 * s + 10 * repeat + kn_factor as u64,
                );
                writeln!(
                    table,
                    "{name},S{s},{},female,,,{vision},firm,{repeat}",
                    30 + 5 * s
                )
                .unwrap();
            }
        }
    }
    let subjects = dir.join("subjects.csv");
    std::fs::write(&subjects, table).unwrap();
    subjects
}

fn group(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["group", "--jobs", "2"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_simulated_studys_known_effects_are_found_with_their_intervals() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("study");
    std::fs::create_dir_all(&folder).unwrap();
    let subjects = study(&folder);
    let (json, csv) = (dir.path().join("e.json"), dir.path().join("e.csv"));
    let xlsx = dir.path().join("e.xlsx");
    for out in [&json, &csv, &xlsx] {
        let run = group(&[
            folder.as_os_str(),
            "--subjects".as_ref(),
            subjects.as_os_str(),
            "--effect".as_ref(),
            "vision".as_ref(),
            "--covariate".as_ref(),
            "age".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let g: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let effect = |q: &str, e: &str| {
        let quantity = g["quantities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["quantity"] == q)
            .unwrap_or_else(|| panic!("{q}: {g}"));
        assert_eq!(quantity["n_subjects"], 5);
        assert_eq!(quantity["n_trials"], 20);
        quantity["effects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["effect"] == e)
            .unwrap_or_else(|| panic!("{q} {e}: {quantity}"))
            .clone()
    };
    let kn = effect("kn", "vision: closed / open");
    let (lo, hi) = (kn["lo"].as_f64().unwrap(), kn["hi"].as_f64().unwrap());
    assert!(lo < 2.0 && 2.0 < hi && lo > 1.5, "{kn}");
    let kp = effect("kp_over_mgh", "vision: closed / open");
    let (lo, hi) = (kp["lo"].as_f64().unwrap(), kp["hi"].as_f64().unwrap());
    assert!(lo < 1.0 && 1.0 < hi && hi / lo < 1.3, "{kp}");
    // Age stands for the stiffness that grows with it here: K_P/mgh ×1.11 per 10 years.
    let age = effect("kp_over_mgh", "age: per 10 years");
    assert!(age["ratio"].as_f64().unwrap() > 1.0, "{age}");
    let table = std::fs::read_to_string(&csv).unwrap();
    assert!(table.starts_with(&swayfit::report::EFFECT_COLUMNS.join(",")));
    // One row per quantity and effect (an AP-only recording has no 2-D measures).
    let quantities = g["quantities"].as_array().unwrap().len();
    assert_eq!(quantities, 4, "{g}");
    assert_eq!(table.lines().count(), 1 + quantities * 2);
    effects_sheet_holds_the_csv(&xlsx, &table, 20);
}

/// The workbook's `effects` sheet holds the CSV's cells (numbers as the same
/// f64), beside the study's trials.
fn effects_sheet_holds_the_csv(path: &Path, csv_text: &str, trials: usize) {
    use calamine::{Data, Reader, Xlsx, open_workbook};
    let mut book: Xlsx<_> = open_workbook(path).unwrap();
    assert_eq!(
        book.sheet_names(),
        ["trials", "subjects", "effects", "columns"]
    );
    assert_eq!(
        book.worksheet_range("trials").unwrap().rows().count(),
        1 + trials
    );
    let sheet = book.worksheet_range("effects").unwrap();
    let mut csv_rows = csv::Reader::from_reader(csv_text.as_bytes());
    let header: Vec<String> = csv_rows
        .headers()
        .unwrap()
        .iter()
        .map(String::from)
        .collect();
    let mut rows = sheet.rows();
    let head: Vec<String> = rows.next().unwrap().iter().map(|d| d.to_string()).collect();
    assert_eq!(head, header);
    let mut numbers = 0;
    for (record, read) in csv_rows.records().map(Result::unwrap).zip(rows) {
        for (i, cell) in record.iter().enumerate() {
            match &read[i] {
                Data::Float(v) => {
                    numbers += 1;
                    assert_eq!(
                        v.to_bits(),
                        cell.parse::<f64>().unwrap().to_bits(),
                        "{}",
                        header[i]
                    );
                }
                Data::String(s) => assert_eq!(s, cell),
                Data::Empty => assert_eq!(cell, ""),
                other => panic!("{}: {other:?}", header[i]),
            }
        }
    }
    assert!(numbers >= 8 * 9, "{numbers} numbers compared");
}

#[test]
fn a_study_without_both_levels_or_enough_subjects_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = format!("{}/tests/data/real", env!("CARGO_MANIFEST_DIR"));
    let subjects = format!("{data}/BDSinfo_subset.tsv");
    let run = group(&[
        data.as_ref(),
        "--subjects".as_ref(),
        subjects.as_ref(),
        "--effect".as_ref(),
        "surface".as_ref(),
        "--out".as_ref(),
        dir.path().join("e.json").as_os_str(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("2 subject(s) with usable trials: group effects need at least 3"),
        "{stderr}"
    );
}
