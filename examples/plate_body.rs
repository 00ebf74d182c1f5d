//! The body measured by the plate (`measures::plate_body`): its inertia
//! per mass and height J_B/(m_B d_B) from the horizontal force against the
//! COP, on every BDS trial of a folder, beside the anthropometric body from
//! the subject's height and mass (Winter's proportions, the default).
//!
//! Prints per surface the median coherence, the median plate / anthropometric
//! ratio, the within-cell repeat SD of ln J/(m d) (subject × vision ×
//! surface, three repeats), the between-subject SD of ln(plate /
//! anthropometric), and the plate's weight against the table's mass; then,
//! on the firm trials, the between-subject and repeat SD of ln K_P/(m g d)
//! from the default fit with the anthropometric body and with that body's
//! inertia replaced by the plate's (m_B and d_B kept, so m g d is the same).
//!
//! ```sh
//! cargo run --release --example plate_body -- ../shared/data/real/bds
//! ```
//! DIR holds `BDSinfoCOP.txt` (or `BDSinfo_subset.tsv`) and the trial files
//! `BDSnnnnn.txt` (`Time[s] Fx[N] Fy[N] Fz[N] Mx[Nm] My[Nm] Mz[Nm] COPx[cm]
//! COPy[cm]`, x anterior–posterior).

use std::collections::BTreeMap;
use std::path::Path;
use swayfit::measures::plate_body;
use swayfit::model::Body;
use swayfit::request::FitOverrides;

#[path = "shared/files.rs"]
mod files;
use files::median;

/// K_P/(m g d) of the default fit of `path` with `body`.
fn kp_over_mgh(path: &Path, body: Body) -> Result<f64, String> {
    let overrides = FitOverrides {
        body: Some(body),
        ..FitOverrides::default()
    };
    Ok(files::fit_files(&[path.to_path_buf()], overrides)?.kp_over_mgh)
}

struct Row {
    trial: String,
    subject: String,
    vision: String,
    surface: String,
    height_m: f64,
    mass_kg: f64,
}

fn info(dir: &Path) -> Result<Vec<Row>, String> {
    let table = ["BDSinfoCOP.txt", "BDSinfo_subset.tsv"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.exists())
        .ok_or("no BDSinfoCOP.txt or BDSinfo_subset.tsv in DIR")?;
    let text = std::fs::read_to_string(&table).map_err(|e| e.to_string())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (h, w) = (
        col("Height").ok_or("no Height")?,
        col("Weight").ok_or("no Weight")?,
    );
    Ok(lines
        .filter_map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            Some(Row {
                trial: c.first()?.to_string(),
                subject: c.get(1)?.to_string(),
                vision: c.get(2)?.to_string(),
                surface: c.get(3)?.to_string(),
                height_m: c.get(h)?.parse::<f64>().ok()? / 100.0,
                mass_kg: c.get(w)?.parse().ok()?,
            })
        })
        .collect())
}

/// The channels a BDS file gives the body: Fx (N), COPx (mm) and Fz (N).
struct Channels {
    fx: Vec<f64>,
    cop: Vec<f64>,
    fz: Vec<f64>,
}

fn channels(path: &Path) -> Result<Channels, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let (mut fx, mut cop, mut fz) = (Vec::new(), Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().map_err(|_| format!("{}: {x}", path.display())))
            .collect::<Result<_, _>>()?;
        if v.len() < 9 {
            return Err(format!("{}: a row of {} columns", path.display(), v.len()));
        }
        fx.push(v[1]);
        fz.push(v[3]);
        cop.push(10.0 * v[7]);
    }
    for x in [&mut fx, &mut cop] {
        let m = x.iter().sum::<f64>() / x.len().max(1) as f64;
        x.iter_mut().for_each(|v| *v -= m);
    }
    Ok(Channels { fx, cop, fz })
}

fn sd(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt()
}

fn main() -> Result<(), String> {
    const USAGE: &str = "usage: plate_body DIR (BDS trial files and BDSinfoCOP.txt)";
    let dir = std::env::args().nth(1).ok_or(USAGE)?;
    if dir == "--help" {
        println!("{USAGE}");
        return Ok(());
    }
    let dir = Path::new(&dir);
    // surface → (cell → ln J/(md)), subject → ln(plate/anthropometric), …
    let mut cells: BTreeMap<String, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    let mut ratios: BTreeMap<String, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    let mut coherence: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut mass_ratio: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut refused = 0;
    // Firm trials: (subject, vision, path, body, plate J/(m d)).
    let mut firm = Vec::new();
    for row in info(dir)? {
        let path = dir.join(format!("{}.txt", row.trial));
        if !path.exists() {
            continue;
        }
        let Channels { fx, cop, fz } = channels(&path)?;
        let body = Body::from_height_mass(row.height_m, row.mass_kg).map_err(|e| e.to_string())?;
        let weight_kg = fz.iter().sum::<f64>() / fz.len() as f64 / 9.81;
        let b = match plate_body(&cop, &fx, 100.0, weight_kg, body.ankle_height_m) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("{}: {e}", row.trial);
                refused += 1;
                continue;
            }
        };
        let anthropometric = body.inertia_kg_m2 / (body.mass_kg * body.com_height_m);
        if row.surface.eq_ignore_ascii_case("firm") {
            firm.push((
                row.subject.clone(),
                row.vision.clone(),
                path.clone(),
                body,
                b.inertia_per_mass_height_m,
            ));
        }
        let surface = row.surface.clone();
        cells
            .entry(surface.clone())
            .or_default()
            .entry(format!("{}|{}", row.subject, row.vision))
            .or_default()
            .push(b.inertia_per_mass_height_m.ln());
        ratios
            .entry(surface.clone())
            .or_default()
            .entry(row.subject.clone())
            .or_default()
            .push((b.inertia_per_mass_height_m / anthropometric).ln());
        coherence
            .entry(surface.clone())
            .or_default()
            .push(b.coherence);
        mass_ratio
            .entry(surface)
            .or_default()
            .push(weight_kg / row.mass_kg);
    }
    println!("refused: {refused}\n");
    println!(
        "| surface | trials | median coherence | median plate / anthropometric J/(m d) | repeat SD of ln J/(m d) | between-subject SD of ln(plate / anthropometric) | median plate weight / table mass |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (surface, by_cell) in &cells {
        let (mut ss, mut df) = (0.0, 0.0);
        for v in by_cell.values().filter(|v| v.len() > 1) {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            ss += v.iter().map(|x| (x - m).powi(2)).sum::<f64>();
            df += v.len() as f64 - 1.0;
        }
        let subject_means: Vec<f64> = ratios[surface]
            .values()
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            .collect();
        let all: Vec<f64> = ratios[surface].values().flatten().copied().collect();
        println!(
            "| {surface} | {} | {:.3} | {:.3} | {:.1} % | {:.1} % | {:.3} |",
            all.len(),
            median(coherence[surface].clone()),
            median(all.iter().map(|x| x.exp()).collect()),
            100.0 * (ss / df.max(1.0)).sqrt(),
            100.0 * sd(&subject_means),
            median(mass_ratio[surface].clone()),
        );
    }
    // The plate's body per trial, and per subject (the geometric mean of
    // the subject's firm trials: a session's measurement).
    let mut per_subject: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for (subject, _, _, _, j) in &firm {
        per_subject.entry(subject).or_default().push(j.ln());
    }
    // subject|vision → ln K_P/mgh with (anthropometric, per trial, per subject).
    let mut normalised: BTreeMap<String, Vec<[f64; 3]>> = BTreeMap::new();
    for (subject, vision, path, body, j) in &firm {
        let logs = &per_subject[subject.as_str()];
        let session = (logs.iter().sum::<f64>() / logs.len() as f64).exp();
        let with = |j: f64| Body {
            inertia_kg_m2: j * body.mass_kg * body.com_height_m,
            ..*body
        };
        normalised
            .entry(format!("{subject}|{vision}"))
            .or_default()
            .push([
                kp_over_mgh(path, *body)?.ln(),
                kp_over_mgh(path, with(*j))?.ln(),
                kp_over_mgh(path, with(session))?.ln(),
            ]);
    }
    println!(
        "\n| firm trials, K_P/(m g d) | between-subject SD of ln (subject means) | repeat SD of ln |"
    );
    println!("|---|---|---|");
    for (label, pick) in [
        ("anthropometric body", 0),
        ("plate's inertia, per trial", 1),
        ("plate's inertia, per subject", 2),
    ] {
        let value = |x: &[f64; 3]| x[pick];
        let mut subjects: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        let (mut ss, mut df) = (0.0f64, 0.0f64);
        for (cell, v) in &normalised {
            let subject = cell.split('|').next().unwrap_or_default();
            subjects
                .entry(subject)
                .or_default()
                .extend(v.iter().map(value));
            let m = v.iter().map(value).sum::<f64>() / v.len() as f64;
            ss += v.iter().map(|x| (value(x) - m).powi(2)).sum::<f64>();
            df += v.len() as f64 - 1.0;
        }
        let means: Vec<f64> = subjects
            .values()
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            .collect();
        println!(
            "| {label} | {:.1} % | {:.1} % |",
            100.0 * sd(&means),
            100.0 * (ss / df.max(1.0)).sqrt()
        );
    }
    Ok(())
}
