//! `swayfit batch`: a session's recordings, each fitted on its own, into one
//! table (and optionally one report per file and one session page per
//! subject). A subjects table says who and which condition each file is. A
//! file that cannot be read or fitted gets its error in the table; the
//! batch goes on.

use super::{RecordingArgs, in_flag_words};
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use swayfit::fit::Method;
use swayfit::norms::{NormsTable, SubjectRow, read_subjects};
use swayfit::report::{
    CsvStyle, PersonPage, PersonTrial, ReportInput, ResultRow, TableFormat, file_name, render,
    render_person, session_files, to_csv_styled, to_parquet, to_xlsx,
};
use swayfit::request::{BatchRequest, FitOverrides, RecordingOptions, run_batch};

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Folders (every file in them and their sub-folders, not hidden,
    /// sorted) and files. A row is named by the file's path relative to its
    /// folder (`S01/EO1.txt`), a file named on its own by its name.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Where the results table goes: CSV; Parquet when the name ends in
    /// `.parquet` (typed columns, each unit in the file's metadata
    /// `swayfit.units`); a spreadsheet when it ends in `.xlsx` (typed
    /// cells; sheets trials, subjects with a subjects table, and columns
    /// with each column's unit).
    #[arg(long)]
    pub out: PathBuf,
    /// Write the table with `;` and decimal commas, as spreadsheets set to
    /// most European locales open it.
    #[arg(long)]
    pub semicolons: bool,
    /// spectral (default) or measures.
    #[arg(long)]
    pub method: Option<Method>,
    /// Write each file's report here as its row name + .html (sub-folders
    /// kept: `S01/EO1.txt.html`, never one over another).
    #[arg(long)]
    pub report_dir: Option<PathBuf>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Fit only the I-th of N shares of the files (I from 1), for N array
    /// tasks that cover the folder exactly once: the file at place k (from
    /// 0) of the sorted list is shard k mod N + 1. With SLURM,
    /// `--array=1-N` and `--shard $SLURM_ARRAY_TASK_ID/N`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<swayfit::request::Shard>,
    /// A label for every row and report.
    #[arg(long)]
    pub label: Option<String>,
    /// Which subject and condition each file is: a CSV with the header
    /// file,subject,age,sex,height_m,mass_kg,vision,surface,trial (`file`
    /// relative to the folder, or a pattern with * ? **/; any other cell may
    /// be empty), or the BDS database's info table. Its values override the
    /// flags for the files it names.
    #[arg(long, value_name = "FILE")]
    pub subjects: Option<PathBuf>,
    /// Write one session page per subject of the subjects table here
    /// (`<subject>.html`): the conditions side by side, Romberg and foam /
    /// firm ratios against the repeat spread.
    #[arg(long, value_name = "DIR")]
    pub session_dir: Option<PathBuf>,
    #[command(flatten)]
    pub spectral: super::SpectralArgs,
    /// The subject's body for every file (K_P/mgh and K_D/mgh in the table use it).
    #[command(flatten)]
    pub subject: super::SubjectArgs,
    #[command(flatten)]
    pub recording: RecordingArgs,
    #[command(flatten)]
    pub options: super::OptionArgs,
}

/// A file to fit and the name its row and report go by.
pub(super) use swayfit::report::SessionFile as Input;

/// The files to fit (the core's walk of the folders).
pub(super) fn expand(inputs: &[PathBuf]) -> Result<Vec<Input>> {
    Ok(session_files(inputs)?)
}

/// One file's outcome.
pub(super) use swayfit::report::FileOutcome as Outcome;

/// The flags' options, every file's before the subjects table's row.
fn base_options(a: &BatchArgs) -> Result<(RecordingOptions, FitOverrides)> {
    session_options(a.method, &a.spectral, &a.subject, &a.recording, &a.options)
}

/// A session's options from its flags (`batch`, `compare`).
pub(super) fn session_options(
    method: Option<Method>,
    spectral: &super::SpectralArgs,
    subject: &super::SubjectArgs,
    recording: &RecordingArgs,
    options: &super::OptionArgs,
) -> Result<(RecordingOptions, FitOverrides)> {
    options.over(
        recording.options(None, None, None),
        FitOverrides {
            method,
            subject: subject.subject(),
            ..spectral.overrides()
        },
    )
}

/// Threads to use: as asked, else the machine's cores.
pub(super) fn job_count(asked: Option<usize>) -> usize {
    asked.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// A bar over `len` files.
pub(super) fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} files, {elapsed} elapsed, ~{eta} left  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The subjects table of `path`.
pub(super) fn read_subjects_file(path: &Path) -> Result<Vec<SubjectRow>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    read_subjects(&text).with_context(|| format!("{}", path.display()))
}

fn write_report(
    dir: &Path,
    o: &Outcome,
    label: Option<&str>,
    subject: &super::SubjectArgs,
) -> Result<()> {
    let (Some(report), Some(trial)) = (&o.report, &o.trial) else {
        return Ok(());
    };
    let html = render(ReportInput {
        report,
        trials: std::slice::from_ref(trial),
        label: Some(label.unwrap_or(&o.file)),
        created_at: None,
        subject: o
            .subject
            .as_ref()
            .and_then(|r| r.height_m.zip(r.mass_kg))
            .or(subject.height_m.zip(subject.mass_kg)),
        recording: o.recording.as_ref(),
        person: o.person.as_ref(),
    })?;
    let path = report_path(dir, &o.file);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))
}

/// Where a row's report goes: its name under `dir` (its sub-folders kept;
/// a name given as a path outside keeps only its normal components).
fn report_path(dir: &Path, name: &str) -> PathBuf {
    let mut path = dir.to_path_buf();
    for part in Path::new(name).components() {
        if let std::path::Component::Normal(p) = part {
            path.push(p);
        }
    }
    let file = format!("{}.html", file_name(&path));
    path.set_file_name(file);
    path
}

/// The table as `--out` asks for it.
fn table_bytes(a: &BatchArgs, rows: &[ResultRow<'_>]) -> Result<Vec<u8>> {
    let style = if a.semicolons {
        CsvStyle::SemicolonDecimalComma
    } else {
        CsvStyle::Comma
    };
    Ok(match TableFormat::of_file(&a.out) {
        TableFormat::Csv => to_csv_styled(rows, style)?.into_bytes(),
        TableFormat::Parquet => to_parquet(rows)?,
        TableFormat::Xlsx => to_xlsx(rows)?,
    })
}

pub fn run(a: BatchArgs) -> Result<()> {
    let format = TableFormat::of_file(&a.out);
    if a.semicolons && format != TableFormat::Csv {
        bail!(
            "--semicolons with --out {}: a {} file holds typed numbers, not spelled ones; leave --semicolons out, or write a .csv",
            a.out.display(),
            format.as_str()
        );
    }
    if let (Some(shard), Some(_)) = (a.shard, &a.session_dir) {
        bail!(
            "--session-dir with --shard {shard}: a subject's page needs all of the session's files, and a shard has only its share; write the pages in a run without --shard"
        );
    }
    let (reading, overrides) = base_options(&a)?;
    if let Some(d) = &a.report_dir {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let request = BatchRequest {
        inputs: a.inputs.clone(),
        subjects: a.subjects.clone(),
        reading,
        overrides,
        jobs: job_count(a.jobs),
        shard: a.shard,
    };
    let bar = progress_bar(0);
    let warn = |w: &str| say(&bar, &in_flag_words(w));
    let done = |o: &Outcome| {
        if let Some(e) = &o.error {
            say(&bar, &format!("{}: {}", o.file, in_flag_words(e)));
        }
        bar.set_message(o.file.clone());
        bar.inc(1);
    };
    let files = request.files()?;
    if let (Some(shard), true) = (a.shard, files.is_empty()) {
        say(
            &bar,
            &format!(
                "shard {shard}: no files (fewer files than shards); the table has its header only"
            ),
        );
    }
    bar.set_length(files.len() as u64);
    let mut outcomes = run_batch(&request, &files, &warn, &done)?;
    for o in &mut outcomes {
        o.error = o.error.as_deref().map(in_flag_words);
    }
    if let Some(d) = &a.report_dir {
        for o in &outcomes {
            if let Err(e) = write_report(d, o, a.label.as_deref(), &a.subject) {
                say(&bar, &format!("{}: report not written: {e:#}", o.file));
            }
        }
    }
    bar.finish_with_message("done");
    let rows: Vec<ResultRow<'_>> = outcomes.iter().map(|o| o.row(a.label.as_deref())).collect();
    std::fs::write(&a.out, table_bytes(&a, &rows)?)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    if let Some(dir) = &a.session_dir {
        write_sessions(dir, &outcomes, a.label.as_deref(), a.report_dir.as_deref())?;
    }
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    eprintln!(
        "{} files: {} fitted, {failed} failed; table in {}",
        rows.len(),
        rows.len() - failed,
        a.out.display()
    );
    if failed > 0 && failed == rows.len() {
        bail!("every one of the {failed} files failed (each row of the table says why)");
    }
    Ok(())
}

/// A line on stderr above the progress bar — also when the bar is hidden
/// (no terminal), where `ProgressBar::println` would print nothing.
pub(super) fn say(bar: &ProgressBar, line: &str) {
    bar.suspend(|| eprintln!("{line}"));
}

/// One person's page per subject named in the subjects table, each trial
/// linked to its report when `report_dir` has it.
fn write_sessions(
    dir: &Path,
    outcomes: &[Outcome],
    label: Option<&str>,
    report_dir: Option<&Path>,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let hrefs: Vec<Option<String>> = outcomes
        .iter()
        .map(|o| {
            let report = report_path(report_dir?, &o.file);
            relative_href(dir, &report)
        })
        .collect();
    let mut by_subject: BTreeMap<&str, Vec<PersonTrial<'_>>> = BTreeMap::new();
    for (o, href) in outcomes.iter().zip(&hrefs) {
        let (Some(row), Some(result)) = (&o.subject, &o.report) else {
            continue;
        };
        let Some(subject) = row.subject.as_deref() else {
            continue;
        };
        by_subject.entry(subject).or_default().push(PersonTrial {
            name: &o.file,
            report_href: href.as_deref(),
            row,
            result,
            recorded: o.trial.as_slice(),
            planar: o.recording.as_ref().and_then(|r| r.planar.as_ref()),
        });
    }
    if by_subject.is_empty() {
        eprintln!("no session pages: the subjects table names no subject of a fitted file");
    }
    let table = NormsTable::bundled();
    for (subject, trials) in by_subject {
        let html = render_person(
            &PersonPage {
                subject,
                label,
                trials: &trials,
            },
            table,
        )?;
        let path = dir.join(format!("{}.html", file_safe(subject)));
        std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The link from a page in `from_dir` to the file `to` (both existing): a
/// relative URL between their canonical paths, each part percent-encoded
/// where a URL needs it (`../reports/S01/EO1.txt.html`).
fn relative_href(from_dir: &Path, to: &Path) -> Option<String> {
    let (from, to) = (from_dir.canonicalize().ok()?, to.canonicalize().ok()?);
    let (a, b): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let encode = |part: &std::ffi::OsStr| -> String {
        part.to_string_lossy()
            .chars()
            .map(|c| match c {
                ' ' | '#' | '?' | '%' | '"' | '<' | '>' | '\\' => {
                    let mut buf = [0u8; 4];
                    c.encode_utf8(&mut buf)
                        .bytes()
                        .map(|byte| format!("%{byte:02X}"))
                        .collect()
                }
                c => c.to_string(),
            })
            .collect()
    };
    let parts: Vec<String> = std::iter::repeat_n("..".to_string(), a.len() - common)
        .chain(b[common..].iter().map(|c| encode(c.as_os_str())))
        .collect();
    Some(parts.join("/"))
}

/// A subject's name as a file name: letters, digits, `-`, `_` and `.` kept,
/// anything else `_` (a name of `..` or `/` cannot leave the folder).
fn file_safe(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().all(|c| c == '.') {
        format!("subject_{}", s.len())
    } else {
        s
    }
}
