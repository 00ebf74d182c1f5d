//! `swayfit norms build|calibrate` and `swayfit repeatability`: the
//! reference table made from the public BDS database, its
//! leave-one-subject-out check, and the repeat study of any session folder.

use super::batch::{Input, Outcome, expand, job_count, progress_bar, read_subjects_file};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use swayfit::norms::{
    AgeGroup, BuildInput, Observation, Quantity, Repeatability, Scale, SubjectRow, TableInfo,
    build_table, leave_one_subject_out, quotient_coverage, read_bds_panel, read_subjects,
    repeatability, row_for,
};
use swayfit::report::in_parallel;
use swayfit::request::fit_session_file;
use swayfit::request::{FitOverrides, RecordingOptions, Subject};

#[derive(Debug, Subcommand)]
pub enum NormsCommand {
    /// Build the reference table (JSON) from the BDS layout: the info table
    /// `BDSinfoCOP.txt` (its authors' 2-D panel of every trial) and trial
    /// files `BDSnnnnn.txt` (fitted for the parameters). The same files give
    /// the same bytes.
    Build(NormsBuildArgs),
    /// Leave one subject out: how often the stated P5–P95 ranges hold a
    /// held-out subject's values; a Markdown table on stdout.
    Calibrate(NormsSource),
}

#[derive(Debug, Args)]
pub struct NormsSource {
    /// Folders holding `BDSinfoCOP.txt` and the trial files (repeatable:
    /// trial files are looked for in each, in order).
    #[arg(long = "from", required = true, value_name = "DIR")]
    pub from: Vec<PathBuf>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

#[derive(Debug, Args)]
pub struct NormsBuildArgs {
    #[command(flatten)]
    pub source: NormsSource,
    /// Where the table goes.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct RepeatabilityArgs {
    /// Folders (walked with their sub-folders) and files of repeated trials.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Which subject and condition each file is (as `batch --subjects`):
    /// only files with a subject, vision and surface there are fitted.
    #[arg(long, value_name = "FILE")]
    pub subjects: PathBuf,
    /// Also write the study as JSON here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// The name of the database's info table.
const BDS_INFO: &str = "BDSinfoCOP.txt";

pub fn run(c: NormsCommand) -> Result<()> {
    match c {
        NormsCommand::Build(a) => {
            let input = bds_input(&a.source)?;
            let table = build_table(&input);
            let text = serde_json::to_string_pretty(&table)? + "\n";
            std::fs::write(&a.out, text)
                .with_context(|| format!("cannot write {}", a.out.display()))?;
            eprintln!(
                "{} entries, {} repeat-study rows; table in {}",
                table.entries.len(),
                table.repeatability.len(),
                a.out.display()
            );
            Ok(())
        }
        NormsCommand::Calibrate(source) => {
            let input = bds_input(&source)?;
            print_calibration(&input);
            print_quotient_calibration(&input);
            Ok(())
        }
    }
}

/// The default fit of a file for the reference and the repeat study: the
/// batch's defaults with the subject's body.
fn default_fit(row: Option<&SubjectRow>) -> (RecordingOptions, FitOverrides) {
    let reading = RecordingOptions::default();
    let subject = row.and_then(|r| {
        Some(Subject {
            height_m: r.height_m?,
            mass_kg: r.mass_kg?,
        })
    });
    (
        reading,
        FitOverrides {
            subject,
            ..FitOverrides::default()
        },
    )
}

/// Fits `files` (each with its subjects row) on `jobs` threads with a bar.
fn fit_all(files: &[(Input, Option<SubjectRow>)], jobs: Option<usize>) -> Vec<Outcome> {
    let bar = progress_bar(files.len());
    let out = in_parallel(files, job_count(jobs), |(input, row)| {
        let (reading, overrides) = default_fit(row.as_ref());
        let o = fit_session_file(input, row.clone(), (reading, overrides), None, &|_| {});
        if let Some(e) = &o.error {
            super::batch::say(&bar, &format!("{}: {e}", o.file));
        }
        bar.inc(1);
        o
    });
    bar.finish_and_clear();
    out
}

/// A fitted file as an observation (none without its subject and condition).
fn observation(o: &Outcome) -> Option<Observation> {
    let row = o.subject.as_ref()?;
    let report = &o.report.as_ref()?.report;
    let mut values = BTreeMap::from([
        (Quantity::KpOverMgh, report.kp_over_mgh),
        (Quantity::KdOverMghS, report.kd_over_mgh),
        (Quantity::DelayS, report.params.delay),
        (Quantity::Ki, report.params.ki),
        (Quantity::Kn, report.params.kn),
    ]);
    if let Some(p) = o.recording.as_ref().and_then(|r| r.planar) {
        values.insert(Quantity::EllipseArea95Mm2, p.ellipse_area_95_mm2);
        values.insert(Quantity::MeanVelocityMmS, p.mean_velocity_mm_s);
        values.insert(Quantity::MeanFrequencyHz, p.mean_frequency_hz);
    }
    Some(Observation {
        subject: row.subject.clone()?,
        age_group: row.age.and_then(AgeGroup::of_age),
        sex: row.sex,
        vision: row.vision?,
        surface: row.surface?,
        values,
    })
}

/// The reference's observations from the BDS layout in `source`.
fn bds_input(source: &NormsSource) -> Result<BuildInput> {
    let info = source
        .from
        .iter()
        .map(|d| d.join(BDS_INFO))
        .find(|p| p.is_file())
        .with_context(|| format!("no {BDS_INFO} in {:?}", source.from))?;
    let text = std::fs::read_to_string(&info)
        .with_context(|| format!("cannot read {}", info.display()))?;
    let rows = read_subjects(&text).with_context(|| info.display().to_string())?;
    let panel: BTreeMap<String, [f64; 3]> = read_bds_panel(&text)
        .with_context(|| info.display().to_string())?
        .into_iter()
        .collect();
    let measures: Vec<Observation> = rows
        .iter()
        .filter_map(|r| {
            let [area, velo, mfreq] = *panel.get(r.trial.as_ref()?)?;
            Some(Observation {
                subject: r.subject.clone()?,
                age_group: r.age.and_then(AgeGroup::of_age),
                sex: r.sex,
                vision: r.vision?,
                surface: r.surface?,
                values: BTreeMap::from([
                    (Quantity::EllipseArea95Mm2, area),
                    (Quantity::MeanVelocityMmS, velo),
                    (Quantity::MeanFrequencyHz, mfreq),
                ]),
            })
        })
        .collect();
    let files: Vec<(Input, Option<SubjectRow>)> = rows
        .iter()
        .filter_map(|r| {
            let name = format!("{}.txt", r.trial.as_ref()?);
            let path = source
                .from
                .iter()
                .map(|d| d.join(&name))
                .find(|p| p.is_file())?;
            Some((Input { path, name }, Some(r.clone())))
        })
        .collect();
    if files.is_empty() {
        bail!("no trial file of {} in {:?}", info.display(), source.from);
    }
    let outcomes = fit_all(&files, source.jobs);
    let parameters: Vec<Observation> = outcomes
        .iter()
        .filter_map(observation)
        // A reference of young adults: the few older subjects' trials make
        // no group large enough and are left out.
        .filter(|o| o.age_group == Some(AgeGroup::Young))
        .map(|mut o| {
            // The panel of these trials comes from the authors' values above.
            o.values.retain(|q, _| q.is_parameter());
            o
        })
        .collect();
    let count = |obs: &[Observation]| {
        let s: std::collections::BTreeSet<&str> = obs.iter().map(|o| o.subject.as_str()).collect();
        (obs.len(), s.len())
    };
    let ((mt, ms), (pt, ps)) = (count(&measures), count(&parameters));
    Ok(BuildInput {
        info: TableInfo {
        name: "bds".into(),
        version: 1,
        source: "Human Balance Evaluation Database (Santos & Duarte 2016, PeerJ 4:e2648; PhysioNet, doi:10.13026/C2WW2W)".into(),
        licence: "CC BY 4.0, as the database; derived values".into(),
        command: "swayfit norms build --from DIR --out PATH".into(),
        measures_basis: format!(
            "the database authors' COParea, COPvelo and COPmfreq of {mt} trials (60 s, 100 Hz) of {ms} subjects aged 18–86 y, as swayfit's 2-D panel computes them; per-subject means of each condition's trials."
        ),
        parameters_basis: format!(
            "swayfit {} spectral fits (default options, the subject's height and mass) of {pt} trials of {ps} young adults (18–59 y; no parameter reference for older adults); per-subject means of each condition's trials.",
            env!("CARGO_PKG_VERSION")
        ),
        },
        measures,
        parameters,
    })
}

/// The quotient norms' check: each subject's quotient among the others'.
fn print_quotient_calibration(input: &BuildInput) {
    println!();
    println!("| quotient | quantity | from | held-out subjects inside P5–P95 |");
    println!("|---|---|---|---|");
    let measures: Vec<Quantity> = Quantity::REFERENCED
        .into_iter()
        .filter(|q| !q.is_parameter())
        .collect();
    let parameters: Vec<Quantity> = Quantity::REFERENCED
        .into_iter()
        .filter(|q| q.is_parameter())
        .collect();
    for (obs, quantities, from) in [
        (&input.measures, &measures, "authors' values"),
        (&input.parameters, &parameters, "swayfit fits"),
    ] {
        for c in quotient_coverage(obs, quantities) {
            println!(
                "| {} | {} | {from} | {:.1} % ({}/{}) |",
                c.quotient.words(),
                c.quantity.label(),
                100.0 * c.inside as f64 / c.subjects.max(1) as f64,
                c.inside,
                c.subjects
            );
        }
    }
}

fn print_calibration(input: &BuildInput) {
    println!(
        "| quantity | from | held-out subject means inside P5–P95 | held-out single trials inside P5–P95 |"
    );
    println!("|---|---|---|---|");
    let coverage = leave_one_subject_out(input);
    for c in &coverage {
        let Some(q) = c.quantity else { continue };
        let from = if q.is_parameter() {
            "swayfit fits"
        } else {
            "authors' values"
        };
        println!(
            "| {} | {from} | {:.1} % ({}/{}) | {:.1} % ({}/{}) |",
            q.label(),
            100.0 * c.means_share(),
            c.means_inside,
            c.means,
            100.0 * c.trials_share(),
            c.trials_inside,
            c.trials
        );
    }
    let shifted: Vec<_> = coverage
        .iter()
        .filter_map(|c| Some((c.quantity?, &c.shifted)))
        .filter(|(_, s)| s.means > 0)
        .collect();
    if shifted.is_empty() {
        return;
    }
    println!();
    println!(
        "People of a sex their group has no entry for (the other sex's, shifted by the sex difference):"
    );
    println!();
    println!(
        "| quantity | subject means inside P5–P95: shifted | pooled sexes | single trials: shifted | pooled sexes |"
    );
    println!("|---|---|---|---|---|");
    let share = |k: usize, n: usize| format!("{:.1} % ({k}/{n})", 100.0 * k as f64 / n as f64);
    for (q, s) in shifted {
        println!(
            "| {} | {} | {} | {} | {} |",
            q.label(),
            share(s.means_inside, s.means),
            share(s.pooled_means_inside, s.means),
            share(s.trials_inside, s.trials),
            share(s.pooled_trials_inside, s.trials)
        );
    }
}

pub fn run_repeatability(a: RepeatabilityArgs) -> Result<()> {
    let rows = read_subjects_file(&a.subjects)?;
    let files: Vec<(Input, Option<SubjectRow>)> = expand(&a.inputs)?
        .into_iter()
        .filter(|i| !same_file(&i.path, &a.subjects))
        .filter_map(|i| {
            let row = row_for(&rows, &i.name)
                .filter(|r| r.subject.is_some() && r.vision.is_some() && r.surface.is_some())?
                .clone();
            Some((i, Some(row)))
        })
        .collect();
    if files.is_empty() {
        bail!(
            "no file of {:?} has a subject, vision and surface in {}",
            a.inputs,
            a.subjects.display()
        );
    }
    let outcomes = fit_all(&files, a.jobs);
    let obs: Vec<Observation> = outcomes.iter().filter_map(observation).collect();
    eprintln!(
        "{} files of a subject and condition in {}: {} fitted",
        files.len(),
        a.subjects.display(),
        obs.len()
    );
    let scales = BuildInput {
        info: TableInfo::default(),
        measures: obs.clone(),
        parameters: obs.clone(),
    }
    .scales();
    let study = repeatability(&obs, &Quantity::ALL, &scales);
    print_repeatability(&study);
    if let Some(out) = &a.out {
        write_json(out, &study)?;
    }
    Ok(())
}

/// Whether two paths name one file (the subjects table inside the folder
/// it describes is not a recording).
pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

fn write_json(path: &Path, v: &impl serde::Serialize) -> Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(v)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The study as a Markdown table: SDs on the log scale also as percentages,
/// the MDC95 as the ratio two single trials must differ by.
pub fn print_repeatability(study: &[Repeatability]) {
    println!(
        "| quantity | scale | subjects | cells | trials | within-subject SD | ICC(1) | MDC95 (two single trials) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for r in study {
        let (sd, mdc) = match r.scale {
            Scale::Log => (
                format!("{:.3} (of ln)", r.within_sd),
                format!("×/÷ {:.2}", r.mdc95.exp()),
            ),
            Scale::Linear => (format!("{:.4}", r.within_sd), format!("± {:.4}", r.mdc95)),
        };
        println!(
            "| {} | {} | {} | {} | {} | {sd} | {:.2} | {mdc} |",
            r.quantity.label(),
            match r.scale {
                Scale::Log => "log",
                Scale::Linear => "linear",
            },
            r.n_subjects,
            r.n_cells,
            r.n_trials,
            r.icc
        );
    }
}
