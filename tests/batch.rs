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
    assert_ne!(
        records[0][col("kp_nm_per_deg")],
        records[1][col("kp_nm_per_deg")]
    );
    for name in [
        "S01/EO1.txt.html",
        "S02/EO1.txt.html",
        "S02/deep/EC1.txt.html",
    ] {
        let html = std::fs::read_to_string(reports.join(name)).unwrap();
        assert!(html.contains("1.57 m, 54.2 kg"), "{name}: no subject");
    }
}

/// Runs `swayfit batch` with `args`; the command's stderr on failure.
fn batch(args: &[&std::ffi::OsStr]) -> String {
    let run = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .arg("batch")
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(run.status.success(), "{stderr}");
    stderr
}

fn read_table(path: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut rows = csv::Reader::from_reader(text.as_bytes());
    let header = rows.headers().unwrap().clone();
    (header, rows.records().map(Result::unwrap).collect())
}

#[test]
fn a_subjects_table_names_each_file_and_gives_session_pages() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("S01/EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("S01/EC1.txt"), &real("BDS00004.txt"));
    put(&session.join("S01/foam/EO1.txt"), &real("BDS00007.txt"));
    put(&session.join("S02/EO1.txt"), &real("BDS00037.txt"));
    let subjects = dir.path().join("subjects.csv");
    std::fs::write(
        &subjects,
        "file,subject,age,sex,height_m,mass_kg,vision,surface,trial\n\
         S01/EO1.txt,S01,33,female,1.575,54.2,open,firm,1\n\
         S01/EC1.txt,S01,33,female,1.575,54.2,closed,firm,1\n\
         S01/foam/*.txt,S01,33,female,1.575,54.2,open,foam,1\n\
         S02/EO1.txt,S02,61.75,male,1.64,68.35,open,firm,1\n",
    )
    .unwrap();
    let (out, sessions) = (dir.path().join("table.csv"), dir.path().join("sessions"));
    let reports = dir.path().join("reports");
    batch(&[
        "--jobs".as_ref(),
        "2".as_ref(),
        "--subjects".as_ref(),
        subjects.as_os_str(),
        "--session-dir".as_ref(),
        sessions.as_os_str(),
        "--report-dir".as_ref(),
        reports.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    let (header, records) = read_table(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let ids: Vec<(&str, &str, &str, &str)> = records
        .iter()
        .map(|r| {
            (
                &r[col("file")],
                &r[col("subject")],
                &r[col("vision")],
                &r[col("surface")],
            )
        })
        .collect();
    assert_eq!(
        ids,
        [
            ("S01/EC1.txt", "S01", "closed", "firm"),
            ("S01/EO1.txt", "S01", "open", "firm"),
            ("S01/foam/EO1.txt", "S01", "open", "foam"),
            ("S02/EO1.txt", "S02", "open", "firm"),
        ]
    );
    for r in &records[..3] {
        assert_eq!(&r[col("status")], "succeeded");
        assert!(&r[col("norms_group")].starts_with("young adults (18–59 y), women"));
        for q in ["ellipse_area_95_mm2", "kp_over_mgh", "delay_s"] {
            let p: f64 = r[col(&format!("percentile_{q}"))].parse().unwrap();
            assert!((0.0..=100.0).contains(&p), "{q} {p}");
        }
    }
    // The older man: his 2-D panel has a reference, the parameters none.
    let old = &records[3];
    assert_eq!(&old[col("age_years")], "61.75");
    assert!(
        old[col("percentile_mean_velocity_mm_s")]
            .parse::<f64>()
            .is_ok()
    );
    assert_eq!(&old[col("percentile_kp_over_mgh")], "");
    // The body from the table: K_P/mgh of S02's own height and mass.
    let kp_mgh: f64 = old[col("kp_over_mgh")].parse().unwrap();
    assert!((1.0..4.0).contains(&kp_mgh), "{kp_mgh}");

    // Each report says what the values mean, and the condition's caveats
    // where the subjects table gives eyes closed or foam.
    let report = |name: &str| std::fs::read_to_string(reports.join(name)).unwrap();
    for (name, closed, foam) in [
        ("S01/EO1.txt.html", false, false),
        ("S01/EC1.txt.html", true, false),
        ("S01/foam/EO1.txt.html", false, true),
    ] {
        let html = report(name);
        assert!(
            html.contains("Stiffness: the corrective ankle torque"),
            "{name}"
        );
        assert_eq!(
            html.contains("Eyes closed: vision no longer"),
            closed,
            "{name}"
        );
        assert_eq!(html.contains("Foam surface: the compliant"), foam, "{name}");
    }
    let s01 = std::fs::read_to_string(sessions.join("S01.html")).unwrap();
    for text in [
        "Session of subject S01",
        "eyes open, firm",
        "eyes closed, firm",
        "eyes open, foam",
        "Romberg quotient (eyes closed / open), firm surface",
        "Foam / firm, eyes open",
    ] {
        assert!(s01.contains(text), "S01's session page lacks '{text}'");
    }
    // Foam raises the 2-D area far beyond trial-to-trial noise.
    assert!(s01.contains("<span class=\"flag\">beyond</span>"));
    // Who the subject is, each condition a section, each trial linked to
    // its report, each section with its figures.
    for text in ["33 y", "female", "1.57 m, 54.2 kg", "Which trials count"] {
        assert!(s01.contains(text), "S01's page lacks '{text}'");
    }
    assert_eq!(s01.matches("<section class=\"condition\"").count(), 3);
    for link in [
        "../reports/S01/EO1.txt.html",
        "../reports/S01/EC1.txt.html",
        "../reports/S01/foam/EO1.txt.html",
    ] {
        assert!(s01.contains(&format!("href=\"{link}\"")), "no link {link}");
        assert!(sessions.join(link).is_file(), "{link} does not resolve");
    }
    assert_eq!(s01.matches("<svg").count(), 9);
    assert!(sessions.join("S02.html").is_file());
}

#[test]
fn the_bds_info_table_is_a_subjects_table() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("firm/BDS00001.txt"), &real("BDS00001.txt"));
    put(&session.join("firm/BDS00004.txt"), &real("BDS00004.txt"));
    let info = format!(
        "{}/tests/data/real/BDSinfo_subset.tsv",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = dir.path().join("table.csv");
    batch(&[
        "--subjects".as_ref(),
        info.as_ref(),
        "--semicolons".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut rows = csv::ReaderBuilder::new()
        .delimiter(b';')
        .from_reader(text.as_bytes());
    let header = rows.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let records: Vec<csv::StringRecord> = rows.records().map(Result::unwrap).collect();
    assert_eq!(records.len(), 2);
    assert_eq!(&records[0][col("subject")], "1");
    assert_eq!(&records[0][col("trial")], "BDS00001");
    assert_eq!(&records[1][col("vision")], "closed");
    assert_eq!(&records[0][col("age_years")], "33");
    // Decimal commas in the numbers, the group's text unchanged.
    assert!(records[0][col("percentile_kp_over_mgh")].contains(','));
    assert!(records[0][col("norms_group")].contains("women, eyes open"));
}

#[test]
fn a_bad_subjects_table_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let subjects = dir.path().join("subjects.csv");
    std::fs::write(&subjects, "file,age\nEO1.txt,33\nEC1.txt,old\n").unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["batch", "--out"])
        .arg(dir.path().join("t.csv"))
        .arg("--subjects")
        .arg(&subjects)
        .arg(format!(
            "{}/tests/data/real/BDS00001.txt",
            env!("CARGO_MANIFEST_DIR")
        ))
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("line 3, column 2 ('age'): 'old' is not a number (years)"),
        "{stderr}"
    );
}

/// Runs `swayfit batch` with `args` (no terminal): exit code and stderr.
fn batch_outcome(args: &[&std::ffi::OsStr]) -> (Option<i32>, String) {
    let run = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .arg("batch")
        .args(args)
        .output()
        .unwrap();
    (
        run.status.code(),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

#[test]
fn a_subjects_table_that_names_no_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("EC1.txt"), &real("BDS00004.txt"));
    let subjects = dir.path().join("subjects.csv");
    // Paths of another layout: a folder per subject the session does not have.
    std::fs::write(
        &subjects,
        "file,subject,age,height_m,mass_kg\nS01/EO1.txt,S01,33,1.575,54.2\nS01/EC1.txt,S01,33,1.575,54.2\n",
    )
    .unwrap();
    let out = dir.path().join("t.csv");
    let (code, stderr) = batch_outcome(&[
        "--subjects".as_ref(),
        subjects.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("names none of the 2 files: the first, 'EC1.txt', matches no row (its first row's file is 'S01/EO1.txt')"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing was fitted");
}

#[test]
fn files_the_table_leaves_out_are_named_and_the_body_column_says_whose() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("S01/EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("S02/EO1.txt"), &real("BDS00037.txt"));
    let subjects = dir.path().join("subjects.csv");
    std::fs::write(
        &subjects,
        "file,subject,age,height_m,mass_kg\nS01/EO1.txt,S01,33,1.575,54.2\n",
    )
    .unwrap();
    let out = dir.path().join("t.csv");
    let (code, stderr) = batch_outcome(&[
        "--subjects".as_ref(),
        subjects.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains(
            "S02/EO1.txt: not in the subjects table: fitted with the default body and no age"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("S01/EO1.txt: not in"), "{stderr}");
    let (header, records) = read_table(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let body: Vec<(&str, &str)> = records
        .iter()
        .map(|r| (&r[col("file")], &r[col("body")]))
        .collect();
    assert_eq!(
        body,
        vec![("S01/EO1.txt", "given"), ("S02/EO1.txt", "default")]
    );
}

#[test]
fn a_batch_whose_every_file_failed_exits_non_zero_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("a.csv"), b"time_s,cop_ap_mm\n0,1\n");
    put(&session.join("b.csv"), b"not a recording\n");
    let out = dir.path().join("t.csv");
    let (code, stderr) = batch_outcome(&["--out".as_ref(), out.as_os_str(), session.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("every one of the 2 files failed"),
        "{stderr}"
    );
    // Each file's error reached stderr without a terminal, and the table.
    assert!(
        stderr.contains("a.csv: ") && stderr.contains("b.csv: "),
        "{stderr}"
    );
    let (_, records) = read_table(&out);
    assert_eq!(records.len(), 2);
}

/// One lab, one filter: the BDS trials show their lab's low-pass, a model
/// trial (no filter) does not; in one batch the filter found on most files
/// is applied to it, its row and the batch's summary say so.
#[test]
fn a_lab_filter_found_on_most_files_is_applied_to_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("day");
    for name in ["BDS00001.txt", "BDS00004.txt", "BDS00007.txt"] {
        put(&session.join(name), &real(name));
    }
    let sim = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["simulate", "--duration", "60", "--seed", "7"])
        .output()
        .unwrap();
    assert!(sim.status.success());
    put(&session.join("model.csv"), &sim.stdout);
    let out = dir.path().join("t.csv");
    let (code, stderr) = batch_outcome(&[session.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("was detected on 3 of the 4 fitted files: applied to the 1"),
        "{stderr}"
    );
    let (header, rows) = read_table(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (file, hz, source) = (
        col("file"),
        col("lab_lowpass_hz"),
        col("lab_lowpass_source"),
    );
    for r in &rows {
        let expected = if &r[file] == "model.csv" {
            "session"
        } else {
            "detected"
        };
        assert_eq!(&r[source], expected, "{r:?}");
        assert!(r[hz].parse::<f64>().is_ok_and(|f| f > 5.0), "{r:?}");
    }
}

/// `--shard I/N`: N runs cover the session exactly once, and their tables,
/// concatenated and sorted by file, are the one-run table row for row.
#[test]
fn four_shards_make_the_one_run_table() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    let files = [
        ("S01/EO1.txt", "BDS00001.txt"),
        ("S01/EC1.txt", "BDS00004.txt"),
        ("S01/foam/EO1.txt", "BDS00007.txt"),
        ("S02/EO1.txt", "BDS00037.txt"),
        ("S02/EC1.txt", "BDS00001.txt"),
        ("S03/EO1.txt", "BDS00004.txt"),
    ];
    for (name, source) in files {
        put(&session.join(name), &real(source));
    }
    put(&session.join("S03/notes.txt"), b"not a recording\n");
    let whole = dir.path().join("whole.csv");
    batch(&[
        "--jobs".as_ref(),
        "2".as_ref(),
        "--out".as_ref(),
        whole.as_os_str(),
        session.as_os_str(),
    ]);
    let (header, mut expected) = read_table(&whole);
    let mut union = Vec::new();
    let mut sizes = Vec::new();
    for i in 1..=4 {
        let out = dir.path().join(format!("shard{i}.csv"));
        let shard = format!("{i}/4");
        batch(&[
            "--shard".as_ref(),
            shard.as_ref(),
            "--jobs".as_ref(),
            "1".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
            session.as_os_str(),
        ]);
        let (h, rows) = read_table(&out);
        assert_eq!(h, header, "shard {shard}'s columns");
        sizes.push(rows.len());
        union.extend(rows);
    }
    assert_eq!(sizes, [2, 2, 2, 1], "7 files in 4 shards");
    let by_file = |a: &csv::StringRecord, b: &csv::StringRecord| a[0].cmp(&b[0]);
    union.sort_by(by_file);
    expected.sort_by(by_file);
    assert_eq!(union.len(), 7);
    assert!(
        expected
            .iter()
            .any(|r| r.iter().any(|c| c.contains("failed"))),
        "the session has a file that fails, and its row is in a shard"
    );
    for (u, e) in union.iter().zip(&expected) {
        assert_eq!(u, e, "the shard's row of {} is the one run's", &e[0]);
    }
}

/// More shards than files: a shard with none writes the header and exits 0;
/// a shard out of range or a session page of a shard is refused.
#[test]
fn a_shard_beyond_the_files_is_empty_and_bad_shards_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("a.txt"), &real("BDS00001.txt"));
    let out = dir.path().join("t.csv");
    let stderr = batch(&[
        "--shard".as_ref(),
        "3/4".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    assert!(stderr.contains("shard 3/4: no files"), "{stderr}");
    let (header, rows) = read_table(&out);
    assert_eq!(&header[0], "file");
    assert!(rows.is_empty());
    let (code, stderr) = batch_outcome(&[
        "--shard".as_ref(),
        "0/4".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("shards count from 1"), "{stderr}");
    let pages = dir.path().join("pages");
    let (code, stderr) = batch_outcome(&[
        "--shard".as_ref(),
        "1/2".as_ref(),
        "--session-dir".as_ref(),
        pages.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        session.as_os_str(),
    ]);
    assert_ne!(code, Some(0));
    assert!(
        stderr.contains("a subject's page needs all of the session's files"),
        "{stderr}"
    );
}

/// `--out x.parquet` and `--out x.xlsx`: the CSV's columns, in order,
/// typed (text as strings, numbers as doubles equal to the CSV's to the
/// last bit, empty as null or a blank cell), the units in the Parquet
/// file's metadata and the workbook's `columns` sheet, the people of the
/// subjects table on the workbook's `subjects` sheet.
#[test]
fn the_parquet_and_xlsx_tables_hold_the_csv_values() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("S01/EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("S01/EC1.txt"), &real("BDS00004.txt"));
    put(&session.join("broken.txt"), b"time,cop\n0,x\n");
    let subjects = dir.path().join("subjects.csv");
    std::fs::write(
        &subjects,
        "file,subject,age,sex,height_m,mass_kg,vision,surface,trial\n\
         S01/EO1.txt,S01,33,female,1.575,54.2,open,firm,1\n\
         S01/EC1.txt,S01,33,female,1.575,54.2,closed,firm,1\n",
    )
    .unwrap();
    let outs = ["t.csv", "t.parquet", "t.xlsx"].map(|n| dir.path().join(n));
    for out in &outs {
        batch(&[
            "--jobs".as_ref(),
            "2".as_ref(),
            "--label".as_ref(),
            "=v2".as_ref(),
            "--subjects".as_ref(),
            subjects.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            session.as_os_str(),
        ]);
    }
    let (header, rows) = read_table(&outs[0]);
    assert_eq!(rows.len(), 3);
    parquet_holds(&outs[1], &header, &rows);
    xlsx_holds(&outs[2], &header, &rows);
    for typed in &outs[1..] {
        let (code, stderr) = batch_outcome(&[
            "--semicolons".as_ref(),
            "--out".as_ref(),
            typed.as_os_str(),
            session.as_os_str(),
        ]);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains("file holds typed numbers"), "{stderr}");
    }
}

/// A CSV text cell as the typed table holds it: without the guard that
/// keeps a spreadsheet from reading it as a formula.
fn unguarded(cell: &str) -> &str {
    match cell.strip_prefix('\'') {
        Some(rest) if rest.starts_with(['=', '+', '-', '@']) => rest,
        _ => cell,
    }
}

fn parquet_holds(path: &Path, header: &csv::StringRecord, rows: &[csv::StringRecord]) {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let reader = SerializedFileReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let meta = reader.metadata().file_metadata();
    assert_eq!(meta.num_rows() as usize, rows.len());
    let units = meta
        .key_value_metadata()
        .unwrap()
        .iter()
        .find(|kv| kv.key == "swayfit.units")
        .and_then(|kv| kv.value.clone())
        .unwrap();
    let units: serde_json::Value = serde_json::from_str(&units).unwrap();
    assert_eq!(units["kp_nm_per_deg"], "Nm/deg");
    assert_eq!(units["rms_mm"], "mm");
    let mut numbers = 0;
    for (csv_row, read) in rows.iter().zip(reader.get_row_iter(None).unwrap()) {
        let read = read.unwrap();
        let fields: Vec<(&String, &Field)> = read.get_column_iter().collect();
        assert_eq!(fields.len(), header.len());
        for ((name, field), (h, cell)) in fields.iter().zip(header.iter().zip(csv_row.iter())) {
            assert_eq!(name.as_str(), h);
            match field {
                Field::Null => assert_eq!(cell, "", "{h}"),
                Field::Str(s) => assert_eq!(s, unguarded(cell), "{h}"),
                Field::Double(v) => {
                    numbers += 1;
                    assert_eq!(v.to_bits(), cell.parse::<f64>().unwrap().to_bits(), "{h}")
                }
                other => panic!("{h}: {other:?}"),
            }
        }
    }
    assert!(numbers > 60, "{numbers} numbers compared");
}

fn xlsx_holds(path: &Path, header: &csv::StringRecord, rows: &[csv::StringRecord]) {
    use calamine::{Data, Reader, Xlsx, open_workbook};
    let mut book: Xlsx<_> = open_workbook(path).unwrap();
    assert_eq!(book.sheet_names(), ["trials", "subjects", "columns"]);
    let trials = book.worksheet_range("trials").unwrap();
    let mut sheet = trials.rows();
    let head: Vec<String> = sheet
        .next()
        .unwrap()
        .iter()
        .map(|d| d.to_string())
        .collect();
    assert_eq!(head, header.iter().collect::<Vec<_>>());
    let mut numbers = 0;
    let mut count = 0;
    for (csv_row, read) in rows.iter().zip(sheet) {
        count += 1;
        for (i, (h, cell)) in header.iter().zip(csv_row.iter()).enumerate() {
            match read.get(i).unwrap_or(&Data::Empty) {
                Data::Empty => assert_eq!(cell, "", "{h}"),
                Data::String(s) => assert_eq!(s, unguarded(cell), "{h}"),
                Data::Float(v) => {
                    numbers += 1;
                    assert_eq!(v.to_bits(), cell.parse::<f64>().unwrap().to_bits(), "{h}")
                }
                other => panic!("{h}: {other:?}"),
            }
        }
    }
    assert_eq!(count, rows.len());
    assert!(numbers > 60, "{numbers} numbers compared");
    let people = book.worksheet_range("subjects").unwrap();
    let people: Vec<Vec<String>> = people
        .rows()
        .map(|r| r.iter().map(|d| d.to_string()).collect())
        .collect();
    assert_eq!(
        people,
        [
            [
                "subject",
                "age_years",
                "sex",
                "height_m",
                "mass_kg",
                "trials",
                "fitted"
            ],
            ["S01", "33", "female", "1.575", "54.2", "2", "2"],
        ]
    );
    let columns = book.worksheet_range("columns").unwrap();
    let unit_of = |name: &str| {
        columns
            .rows()
            .find(|r| r[0] == name)
            .map(|r| r[2].to_string())
    };
    assert_eq!(unit_of("kp_nm_per_deg").as_deref(), Some("Nm/deg"));
    assert_eq!(unit_of("delay_s").as_deref(), Some("s"));
    assert_eq!(unit_of("file").as_deref(), Some(""));
}

/// The interval columns hold the interval the fit says to read: K_I's
/// profile on BDS00001 (its Fisher interval cannot be trusted there), the
/// Fisher interval elsewhere, and `<name>_interval` says which.
#[test]
fn the_table_gives_the_interval_to_read_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    put(&session.join("EO1.txt"), &real("BDS00001.txt"));
    put(&session.join("EC1.txt"), &real("BDS00004.txt"));
    let out = dir.path().join("t.csv");
    batch(&["--out".as_ref(), out.as_os_str(), session.as_os_str()]);
    let (header, rows) = read_table(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let row = |file: &str| rows.iter().find(|r| &r[col("file")] == file).unwrap();
    let (eo, ec) = (row("EO1.txt"), row("EC1.txt"));
    for p in ["kp", "kd", "delay", "kn"] {
        assert_eq!(&eo[col(&format!("{p}_interval"))], "fisher", "{p}");
    }
    assert_eq!(&eo[col("ki_interval")], "profile");
    assert_eq!(&ec[col("ki_interval")], "fisher");
    assert_eq!(&eo[col("kpas_interval")], "", "kpas is held: no interval");

    let fit = Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["fit", "--recording"])
        .arg(session.join("EO1.txt"))
        .output()
        .unwrap();
    assert!(fit.status.success());
    let report: serde_json::Value = serde_json::from_slice(&fit.stdout).unwrap();
    let profile = &report["confidence"]["ki"]["profile"];
    for (end, column) in [("lo", "ki_lo_nm_per_deg_s"), ("hi", "ki_hi_nm_per_deg_s")] {
        let cell = &eo[col(column)];
        match profile[end].as_f64() {
            // the same fit by two paths: equal to rounding
            Some(v) => assert!(
                (cell.parse::<f64>().unwrap() / v - 1.0).abs() < 1e-9,
                "{end}"
            ),
            None => assert_eq!(cell, "", "an open {end} end is an empty cell"),
        }
    }
    let fisher_lo = report["confidence"]["ki"]["lo"].as_f64().unwrap();
    assert_ne!(
        eo[col("ki_lo_nm_per_deg_s")].parse::<f64>().ok(),
        Some(fisher_lo)
    );
}
