//! Writes the lab-day files the tests read, made from real BDS trials
//! (`tests/common/lab_day.rs`): a Bertec export, a headerless AMTI export,
//! two plates in one file, a Wii Balance Board and a day of three trials
//! split by labels and by a trigger — to look at, or to read with other
//! software.
//!
//! `cargo run --example lab_day_files -- OUT_DIR [BDS_DIR]` (the trials of
//! `tests/data/real` by default).

#[path = "../tests/common/lab_day.rs"]
mod lab_day;

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out: PathBuf = args
        .next()
        .ok_or("usage: lab_day_files OUT_DIR [BDS_DIR]")?
        .into();
    let bds: PathBuf = args.next().map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/real"),
        PathBuf::from,
    );
    std::fs::create_dir_all(&out)?;
    let trial = |name: &str| std::fs::read_to_string(bds.join(name));
    let (a, b, c) = (
        trial("BDS00001.txt")?,
        trial("BDS00004.txt")?,
        trial("BDS00007.txt")?,
    );
    let day = [("EO", a.as_str()), ("EC", b.as_str()), ("EO", c.as_str())];
    let files = [
        ("bertec_cop.txt", lab_day::bertec_cop(&a)),
        ("bertec_forces.txt", lab_day::bertec_forces(&a)),
        ("amti_headerless.txt", lab_day::headerless_forces(&b)),
        ("two_plates_220mm.txt", lab_day::two_plates(&b, 220.0)),
        ("wii_board_tare3s.txt", lab_day::wii_board(&c, 3.0, 1.0)),
        (
            "day_labels.txt",
            lab_day::day_file(&day, 5.0, lab_day::Marked::Labels, false),
        ),
        (
            "day_trigger_forces.txt",
            lab_day::day_file(&day, 5.0, lab_day::Marked::Trigger, true),
        ),
    ];
    for (name, text) in files {
        let path = out.join(name);
        std::fs::write(&path, text)?;
        println!("{}", path.display());
    }
    Ok(())
}
