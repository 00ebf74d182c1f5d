//! The clinical 2-D panel of every BDS trial in a folder against the
//! authors' values in its `BDSinfoCOP.txt` (COParea cm², COPvelo cm/s,
//! COPmfreq Hz), and the same from the forces and moments alone.
//!
//! ```sh
//! cargo run --release --example bds_panel -- DIR
//! ```
//! DIR holds `BDSinfoCOP.txt` and trial files `BDSnnnnn.txt` (those of the
//! table whose file is missing are skipped). Prints the largest relative
//! differences; exits non-zero when area or velocity differ by 1e-6 or more.

use std::path::{Path, PathBuf};
use swayfit::recording::{ReadOptions, read_recording_bytes};

/// One table row: the trial and the authors' three values.
struct Reference {
    trial: String,
    area_cm2: f64,
    velo_cm_s: f64,
    mfreq_hz: f64,
}

fn references(dir: &Path) -> Result<Vec<Reference>, String> {
    let path = dir.join("BDSinfoCOP.txt");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split('\t').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.trim() == name)
            .ok_or(format!("no column {name}"))
    };
    let (area, velo, mfreq) = (col("COParea")?, col("COPvelo")?, col("COPmfreq")?);
    Ok(lines
        .filter_map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            let v = |i: usize| c.get(i)?.trim().parse::<f64>().ok();
            Some(Reference {
                trial: c.first()?.to_string(),
                area_cm2: v(area)?,
                velo_cm_s: v(velo)?,
                mfreq_hz: v(mfreq)?,
            })
        })
        .collect())
}

/// The trial's file: in DIR, or in its parent (the shared layout keeps
/// three trials one level up).
fn trial_file(dir: &Path, trial: &str) -> Option<PathBuf> {
    let name = format!("{trial}.txt");
    [dir.join(&name), dir.join("..").join(&name)]
        .into_iter()
        .find(|p| p.is_file())
}

/// Largest relative differences (area, velocity, mean frequency) over the trials.
#[derive(Default)]
struct Worst {
    trials: usize,
    area: f64,
    velo: f64,
    mfreq: f64,
}

impl Worst {
    fn add(&mut self, r: &Reference, area_cm2: f64, velo_cm_s: f64, mfreq_hz: f64) {
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        self.trials += 1;
        self.area = self.area.max(rel(area_cm2, r.area_cm2));
        self.velo = self.velo.max(rel(velo_cm_s, r.velo_cm_s));
        self.mfreq = self.mfreq.max(rel(mfreq_hz, r.mfreq_hz));
    }
}

/// The file's panel from its COP columns, or from its first seven columns.
fn panel(bytes: &[u8], forces_only: bool) -> Result<swayfit::measures::PlanarMeasures, String> {
    let text;
    let bytes = if forces_only {
        text = String::from_utf8_lossy(bytes)
            .lines()
            .map(|l| l.split('\t').take(7).collect::<Vec<_>>().join("\t"))
            .collect::<Vec<_>>()
            .join("\n");
        text.as_bytes()
    } else {
        bytes
    };
    let rec = read_recording_bytes(bytes, &ReadOptions::default()).map_err(|e| e.to_string())?;
    rec.planar.ok_or_else(|| "no 2-D panel".to_string())
}

fn main() -> Result<(), String> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: bds_panel DIR (with BDSinfoCOP.txt)")?,
    );
    let refs = references(&dir)?;
    let (mut cop, mut forces) = (Worst::default(), Worst::default());
    for r in &refs {
        let Some(path) = trial_file(&dir, &r.trial) else {
            continue;
        };
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        for (worst, only) in [(&mut cop, false), (&mut forces, true)] {
            let p = panel(&bytes, only).map_err(|e| format!("{}: {e}", path.display()))?;
            worst.add(
                r,
                p.ellipse_area_95_mm2 / 100.0,
                p.mean_velocity_mm_s / 10.0,
                p.mean_frequency_hz,
            );
        }
    }
    println!("| from | trials | area | velocity | mean frequency |");
    println!("|---|---|---|---|---|");
    for (name, w) in [("COP columns", &cop), ("forces and moments", &forces)] {
        println!(
            "| {name} | {} | {:.1e} | {:.1e} | {:.1e} |",
            w.trials, w.area, w.velo, w.mfreq
        );
    }
    if cop.trials == 0 || cop.area >= 1e-6 || cop.velo >= 1e-6 {
        return Err("the COP columns' area or velocity differ by 1e-6 or more".into());
    }
    Ok(())
}
