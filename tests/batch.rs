//! `swayfit batch` on a nested session folder: one row per file, named by
//! its path relative to the folder; files of one name in different folders
//! are two rows and two reports.

use std::path::Path;
use std::process::Command;

fn real(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/data/real/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(path).unwrap()
}

fn put(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn a_nested_session_names_rows_by_their_relative_paths() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("S01/EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("S02/EO1.txt"), &real("BDS00037.txt"));
    put(&session.join("S02/.hidden.txt"), b"not a recording");
    put(&session.join("S02/deep/EC1.txt"), &real("BDS00004.txt"));
    let out = dir.path().join("table.csv");
    let reports = dir.path().join("reports");
    let run = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args([
            "batch", "--jobs", "2", "--height", "1.575", "--mass", "54.2", "--out",
        ])
        .arg(&out)
        .arg("--report-dir")
        .arg(&reports)
        .arg(&session)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let table = std::fs::read_to_string(&out).unwrap();
    let mut rows = csv::Reader::from_reader(table.as_bytes());
    let header = rows.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let records: Vec<csv::StringRecord> = rows.records().map(Result::unwrap).collect();
    let files: Vec<&str> = records.iter().map(|r| &r[col("file")]).collect();
    assert_eq!(files, ["S01/EO1.txt", "S02/EO1.txt", "S02/deep/EC1.txt"]);
    for r in &records {
        assert_eq!(&r[col("status")], "succeeded");
        // K_P per m·g·h of this subject's body: above 1 to stand.
        let kp_mgh: f64 = r[col("kp_over_mgh")].parse().unwrap();
        assert!((1.0..4.0).contains(&kp_mgh), "{kp_mgh}");
        assert_eq!(&r[col("axis")], "ap");
    }
    assert_ne!(records[0][col("kp")], records[1][col("kp")]);
    for name in [
        "S01/EO1.txt.html",
        "S02/EO1.txt.html",
        "S02/deep/EC1.txt.html",
    ] {
        let html = std::fs::read_to_string(reports.join(name)).unwrap();
        assert!(html.contains("1.57 m, 54.2 kg"), "{name}: no subject");
    }
}
