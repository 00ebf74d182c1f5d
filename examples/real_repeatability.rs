//! Repeatability and agreement on real recordings of the Human Balance
//! Evaluation Database (Santos & Duarte 2016, CC BY 4.0): subjects × four
//! conditions (eyes open/closed × firm/foam) × three repeats, each trial
//! fitted by the spectral method under the debiased likelihood (the
//! default, K_I free) and the plain Whittle likelihood (K_I held at 0.6),
//! and by the measures method. Prints
//!
//! 1. per fit and parameter the within-subject SD of the log estimates over
//!    repeats, the ICC(1) over the subject × condition cells and the
//!    condition effects;
//! 2. per fit how well the fitted model reproduces the recording it came
//!    from: the model's expected RMS, MV, RMSV (for the recording as
//!    processed, through the lab filter the fit declared or detected) and
//!    its expected SDF at 2, 5 and 10 s against the recording's — median
//!    model/recording, median |ln ratio| and the share within 30 %.
//!
//! `cargo run --release --example real_repeatability -- DIR [--spectral-only]`
//!
//! DIR holds an info table (`BDSinfo_subjects_1_3_5_6_7.tsv`, or the whole
//! database's `BDSinfoCOP.txt`: Trial, Subject, Vision, Surface first) and
//! trial files `BDS000NN.txt`; rows whose trial is in neither DIR nor DIR/..
//! are left out. The files are not in the repository: they come from the
//! BMClab data sets (github.com/BMClab/datasets, BDS/data) or PhysioNet
//! (DOI 10.13026/C2WW2W).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use swayfit::fit::{CancelToken, FitInput, FitOptions, FitReport, Method, Target, Trial, run_fit};
use swayfit::measures::{MeasureName, Protocol, compute_measures, remove_mean, sdf_fast};
use swayfit::model::{ParamName, SimConfig};
use swayfit::recording::{ReadOptions, read_recording};
use swayfit::spectral::ExpectedEngine;

const INFO: [&str; 2] = ["BDSinfoCOP.txt", "BDSinfo_subjects_1_3_5_6_7.tsv"];
/// Lags at which the SDFs are compared, s.
const SDF_LAGS_S: [f64; 3] = [2.0, 5.0, 10.0];

#[path = "shared/fitters.rs"]
mod fitters;
use fitters::{FITTERS, Fitter};

struct Row {
    trial: String,
    subject: String,
    condition: String,
}

fn read_info(dir: &Path) -> Result<Vec<Row>, String> {
    let path = INFO
        .iter()
        .map(|name| dir.join(name))
        .find(|p| p.exists())
        .ok_or_else(|| format!("no {} in {}", INFO.join(" or "), dir.display()))?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split('\t').collect();
        if c.len() < 4 || trial_path(dir, c[0]).is_none() {
            continue;
        }
        rows.push(Row {
            trial: c[0].to_string(),
            subject: c[1].to_string(),
            condition: format!("{}/{}", c[2], c[3]),
        });
    }
    Ok(rows)
}

fn trial_path(dir: &Path, trial: &str) -> Option<PathBuf> {
    let name = format!("{trial}.txt");
    [dir.join(&name), dir.join("..").join(&name)]
        .into_iter()
        .find(|p| p.exists())
}

/// One-way ICC(1) of `cells` (each a group of repeats).
fn icc(cells: &[Vec<f64>]) -> f64 {
    let cells: Vec<&Vec<f64>> = cells.iter().filter(|c| c.len() >= 2).collect();
    let k = cells.iter().map(|c| c.len()).sum::<usize>() as f64 / cells.len() as f64;
    let all: Vec<f64> = cells.iter().flat_map(|c| c.iter().copied()).collect();
    let grand = all.iter().sum::<f64>() / all.len() as f64;
    let mean = |c: &Vec<f64>| c.iter().sum::<f64>() / c.len() as f64;
    let ssb: f64 = cells
        .iter()
        .map(|c| c.len() as f64 * (mean(c) - grand).powi(2))
        .sum();
    let ssw: f64 = cells
        .iter()
        .map(|c| c.iter().map(|v| (v - mean(c)).powi(2)).sum::<f64>())
        .sum();
    let msb = ssb / (cells.len() as f64 - 1.0);
    let msw = ssw / (all.len() as f64 - cells.len() as f64);
    (msb - msw) / (msb + (k - 1.0) * msw)
}

/// The fitted model's measures beside the recording's: (RMS, MV, RMSV,
/// SDF at each of [`SDF_LAGS_S`]) as model/recording ratios.
fn agreement(r: &FitReport, trial: &Trial) -> Option<Vec<f64>> {
    let ratio = |m: MeasureName| {
        r.residuals
            .iter()
            .find(|x| x.measure == m)
            .and_then(|x| x.ratio)
    };
    let mut out = vec![
        ratio(MeasureName::RMS)?,
        ratio(MeasureName::MV)?,
        ratio(MeasureName::RMSV)?,
    ];
    let rate = trial.rate_hz;
    let max_lag = (SDF_LAGS_S[2] * rate) as usize;
    let mut x = trial.cop_mm.clone();
    remove_mean(&mut x);
    let data = sdf_fast(&x, max_lag);
    let cfg = SimConfig {
        duration_s: x.len() as f64 / rate,
        ..SimConfig::default()
    };
    let mut engine = ExpectedEngine::new(&Protocol::full_record(), &r.body, &cfg).ok()?;
    if let Some(f) = r.lab_filter {
        engine = engine.with_output_filter(move |hz| f.power_gain(hz));
    }
    let model = engine.sdf(&r.params, max_lag).ok()?;
    for lag in SDF_LAGS_S {
        let m = (lag * rate) as usize;
        out.push(model[m] / data[m]);
    }
    Some(out)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// (subject, condition) → per parameter the log estimates of the repeats.
type Cells = BTreeMap<(String, String), Vec<Vec<f64>>>;

/// What one fitter made of every trial: the repeats' log estimates, the
/// model/recording ratios (spectral) and how many trials failed.
struct Fitted {
    cells: Cells,
    ratios: Vec<Vec<f64>>,
    failed: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (dir, rows) = folder_and_rows(&args);
    let fitters: Vec<Fitter> = if args.iter().any(|a| a == "--spectral-only") {
        FITTERS[..2].to_vec()
    } else {
        FITTERS.to_vec()
    };
    println!("{} trials from {}\n", rows.len(), dir.display());
    let mut repeat_table = vec![
        "| fit | parameter | within-subject SD | ICC | closed/open | foam/firm | failed |"
            .to_string(),
        "|---|---|---|---|---|---|---|".to_string(),
    ];
    let mut agreement_table = vec![
        "| fit | measure | median model/recording | median \\|ln ratio\\| | within 30 % |"
            .to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for fitter in fitters {
        let free = fitter.free();
        let fitted = fit_all(&fitter, &dir, &rows);
        for (k, name) in free.iter().enumerate() {
            repeat_table.push(repeat_row(
                fitter.label,
                *name,
                k,
                &fitted.cells,
                fitted.failed,
            ));
        }
        agreement_table.extend(agreement_rows(fitter.label, &fitted.ratios));
    }
    println!("{}\n", repeat_table.join("\n"));
    println!("{}", agreement_table.join("\n"));
}

/// The folder the command names and its info table's rows (exits with a
/// usage line when either is missing).
fn folder_and_rows(args: &[String]) -> (PathBuf, Vec<Row>) {
    let Some(dir) = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
    else {
        eprintln!(
            "usage: real_repeatability DIR [--spectral-only]\n\
             DIR: a folder with {} and the BDS trials it lists (see the example's doc comment for their source)",
            INFO.join(" or ")
        );
        std::process::exit(2);
    };
    match read_info(&dir) {
        Ok(rows) => (dir, rows),
        Err(e) => {
            eprintln!("error: {e}\nDIR must hold an info table and the BDS trials it lists");
            std::process::exit(2);
        }
    }
}

/// Fits every listed trial with `fitter`.
fn fit_all(fitter: &Fitter, dir: &Path, rows: &[Row]) -> Fitted {
    let free = fitter.free();
    let mut out = Fitted {
        cells: BTreeMap::new(),
        ratios: Vec::new(),
        failed: 0,
    };
    for row in rows {
        let Some(path) = trial_path(dir, &row.trial) else {
            out.failed += 1;
            continue;
        };
        let text = std::fs::read_to_string(&path).expect("readable trial");
        let rec = read_recording(&text, &ReadOptions::default()).expect("a BDS trial");
        let protocol = Protocol::matched(rec.cop_mm.len() as f64 / rec.rate_hz, None);
        let m = compute_measures(&rec.cop_mm, rec.rate_hz, &protocol).expect("measures");
        let target = Target::from_measures(protocol, &m.measures);
        let trial = Trial {
            name: row.trial.clone(),
            rate_hz: rec.rate_hz,
            cop_mm: rec.cop_mm,
            axis: rec.axis,
        };
        let opts = fitter.options(FitOptions::default());
        let input = FitInput::Recording {
            trials: std::slice::from_ref(&trial),
            measures: &target,
        };
        match input
            .checked(opts.clone())
            .and_then(|fit| run_fit(&fit, opts.threads, &|_| {}, &CancelToken::new()))
        {
            Ok(r) if r.converged => {
                if fitter.method == Method::Spectral
                    && let Some(a) = agreement(&r, &trial)
                {
                    out.ratios.push(a);
                }
                let logs = free.iter().map(|p| r.params.get(*p).ln()).collect();
                out.cells
                    .entry((row.subject.clone(), row.condition.clone()))
                    .or_default()
                    .push(logs);
            }
            Ok(_) => out.failed += 1,
            Err(e) => {
                eprintln!("{} ({}): {e}", row.trial, fitter.label);
                out.failed += 1;
            }
        }
    }
    out
}

/// The model/recording agreement rows of one fitter.
fn agreement_rows(label: &str, ratios: &[Vec<f64>]) -> Vec<String> {
    let names = [
        "RMS",
        "MV",
        "RMSV",
        "SDF at 2 s",
        "SDF at 5 s",
        "SDF at 10 s",
    ];
    if ratios.is_empty() {
        return Vec::new();
    }
    names
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let mut r: Vec<f64> = ratios.iter().map(|a| a[j]).collect();
            let mut abs_ln: Vec<f64> = r.iter().map(|v| v.ln().abs()).collect();
            let within =
                abs_ln.iter().filter(|v| **v <= 1.3f64.ln()).count() as f64 / r.len() as f64;
            format!(
                "| {label} | {name} | {:.2} | {:.2} | {:.0} % |",
                median(&mut r),
                median(&mut abs_ln),
                100.0 * within
            )
        })
        .collect()
}

/// One parameter's within-subject SD, ICC and condition effects.
fn repeat_row(
    label: &str,
    name: ParamName,
    k: usize,
    cells: &BTreeMap<(String, String), Vec<Vec<f64>>>,
    failed: usize,
) -> String {
    let groups: Vec<Vec<f64>> = cells
        .values()
        .map(|c| c.iter().map(|v| v[k]).collect())
        .collect();
    let within = {
        let (mut ss, mut df) = (0.0, 0.0);
        for g in groups.iter().filter(|g| g.len() >= 2) {
            let m = g.iter().sum::<f64>() / g.len() as f64;
            ss += g.iter().map(|v| (v - m).powi(2)).sum::<f64>();
            df += g.len() as f64 - 1.0;
        }
        (ss / df).sqrt()
    };
    // Condition effects: mean log ratio over subjects, paired within subject.
    let effect = |pick: &dyn Fn(&str) -> bool| {
        let mut diffs = Vec::new();
        let subjects: std::collections::BTreeSet<&String> = cells.keys().map(|(s, _)| s).collect();
        for s in subjects {
            let side = |want: bool| {
                let v: Vec<f64> = cells
                    .iter()
                    .filter(|((subj, cond), _)| subj == s && pick(cond) == want)
                    .flat_map(|(_, reps)| reps.iter().map(|r| r[k]))
                    .collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            };
            if let (Some(a), Some(b)) = (side(true), side(false)) {
                diffs.push(a - b);
            }
        }
        (diffs.iter().sum::<f64>() / diffs.len().max(1) as f64).exp()
    };
    let closed = effect(&|c: &str| c.starts_with("Closed"));
    let foam = effect(&|c: &str| c.ends_with("Foam"));
    format!(
        "| {label} | {name} | {:.1} % | {:.2} | ×{closed:.2} | ×{foam:.2} | {failed} |",
        100.0 * within,
        icc(&groups)
    )
}
