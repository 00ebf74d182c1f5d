//! `swayfit compare`: two visits' folders fitted alike and compared per
//! condition, as JSON, CSV and a page; two people's visits are refused.

use std::path::Path;
use std::process::{Command, Output};

fn put(dir: &Path, name: &str) {
    std::fs::create_dir_all(dir).unwrap();
    let from = format!("{}/tests/data/real/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(from, dir.join(name)).unwrap();
}

fn subjects() -> String {
    format!(
        "{}/tests/data/real/BDSinfo_subset.tsv",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn compare(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["compare", "--jobs", "2", "--subjects", &subjects()])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn two_visits_compare_per_condition_in_json_csv_and_a_page() {
    let dir = tempfile::tempdir().unwrap();
    let (march, september) = (dir.path().join("march"), dir.path().join("september"));
    put(&march, "BDS00001.txt");
    put(&march, "BDS00004.txt");
    put(&september, "BDS00001.txt");
    put(&september, "BDS00007.txt");
    let (json, csv, page) = (
        dir.path().join("c.json"),
        dir.path().join("c.csv"),
        dir.path().join("c.html"),
    );
    for out in [&json, &csv] {
        let run = compare(&[
            "--first".as_ref(),
            march.as_os_str(),
            "--second".as_ref(),
            september.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--page".as_ref(),
            page.as_os_str(),
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let changes = c["changes"].as_array().unwrap();
    // Only eyes open on firm ground is in both visits, and it is one trial.
    assert!(
        changes
            .iter()
            .all(|ch| ch["vision"] == "open" && ch["surface"] == "firm")
    );
    assert!(
        changes
            .iter()
            .all(|ch| ch["ratio"] == 1.0 && ch["exceeds_mdc"] == false)
    );
    assert_eq!(c["first"]["label"], "march");
    assert_eq!(c["second"]["trials"], serde_json::json!(["BDS00001.txt"]));
    let notes = c["notes"].to_string();
    assert!(
        notes.contains("eyes closed, firm: only in march"),
        "{notes}"
    );
    assert!(
        notes.contains("eyes open, foam: only in september"),
        "{notes}"
    );
    let table = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(table.lines().count(), changes.len() + 1);
    assert!(table.starts_with(&swayfit::report::CHANGE_COLUMNS.join(",")));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("eyes open, firm") && html.contains("<svg"));
}

#[test]
fn two_peoples_visits_are_not_compared() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    put(&a, "BDS00001.txt");
    put(&b, "BDS00037.txt");
    let run = compare(&[
        "--first".as_ref(),
        a.as_os_str(),
        "--second".as_ref(),
        b.as_os_str(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("names more than one person among the visits' files (1, 4)"),
        "{stderr}"
    );
}
