//! `swayfit batch`: a session's recordings, each fitted on its own, into one
//! table (and optionally one report per file). A file that cannot be read
//! or fitted gets its error in the table; the batch goes on.

use super::{RecordingArgs, file_name, plan, uploads};
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use swayfit::fit::{
    CancelToken, FitOverrides, FitReport, FitRequest, FitSource, Method, RecordingSummary, Trial,
};
use swayfit::measures::ProtocolKind;
use swayfit::report::{ReportInput, ResultRow, render, to_csv};

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Folders (every file in them, not hidden, sorted) and files.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Where the results table goes (CSV).
    #[arg(long)]
    pub out: PathBuf,
    /// spectral (default) or measures.
    #[arg(long)]
    pub method: Option<Method>,
    /// Write each file's report here as FILE.html.
    #[arg(long)]
    pub report_dir: Option<PathBuf>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// A label for every row and report.
    #[arg(long)]
    pub label: Option<String>,
    #[command(flatten)]
    pub spectral: super::SpectralArgs,
    #[command(flatten)]
    pub recording: RecordingArgs,
    #[command(flatten)]
    pub options: super::OptionArgs,
}

/// The files to fit: every regular, non-hidden file of each folder (sorted), and the files named.
fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut in_dir: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("cannot list {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && !file_name(f).starts_with('.'))
                .collect();
            in_dir.sort();
            out.extend(in_dir);
        } else {
            out.push(p.clone());
        }
    }
    if out.is_empty() {
        bail!("no files to fit in {:?}", inputs);
    }
    Ok(out)
}

/// One file's outcome.
struct Outcome {
    file: String,
    trial: Option<Trial>,
    recording: Option<RecordingSummary>,
    report: Option<FitReport>,
    error: Option<String>,
}

/// One file fitted on its own; its warnings, named by the file, go to `warn`.
fn fit_one(path: &Path, a: &BatchArgs, warn: &dyn Fn(&str)) -> Outcome {
    let file = file_name(path);
    let fitted = (|| -> Result<(Trial, Option<RecordingSummary>, FitReport)> {
        let (reading, overrides) = a.options.over(
            a.recording.options(ProtocolKind::Matched, None, None),
            FitOverrides {
                method: a.method,
                ..a.spectral.overrides()
            },
        )?;
        let request = FitRequest {
            source: FitSource::Recordings(uploads(std::slice::from_ref(&path.to_path_buf()))?),
            reading,
            overrides,
        };
        let planned = plan(request, &|w| warn(&format!("{file}: warning: {w}")))?;
        let report = planned.plan.run(1, &|_| {}, &CancelToken::new())?;
        let recording = planned.summary.recording;
        let trial = planned
            .plan
            .trials
            .into_iter()
            .next()
            .context("no trial read")?;
        Ok((trial, recording, report))
    })();
    match fitted {
        Ok((trial, recording, report)) => Outcome {
            file,
            trial: Some(trial),
            recording,
            report: Some(report),
            error: None,
        },
        Err(e) => Outcome {
            file,
            trial: None,
            recording: None,
            report: None,
            error: Some(format!("{e:#}")),
        },
    }
}

fn write_report(dir: &Path, o: &Outcome, label: Option<&str>) -> Result<()> {
    let (Some(report), Some(trial)) = (&o.report, &o.trial) else {
        return Ok(());
    };
    let html = render(ReportInput {
        report,
        trials: std::slice::from_ref(trial),
        label: Some(label.unwrap_or(&o.file)),
        created_at: None,
        subject: None,
        recording: o.recording.as_ref(),
    })?;
    let path = dir.join(format!("{}.html", o.file));
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))
}

pub fn run(a: BatchArgs) -> Result<()> {
    let files = expand(&a.inputs)?;
    if let Some(d) = &a.report_dir {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, files.len());
    let bar = ProgressBar::new(files.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} files, {elapsed} elapsed, ~{eta} left  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let next = AtomicUsize::new(0);
    let outcomes: Vec<Mutex<Option<Outcome>>> = files.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(path) = files.get(i) else { break };
                    let o = fit_one(path, &a, &|w| bar.println(w));
                    if let Some(d) = &a.report_dir
                        && let Err(e) = write_report(d, &o, a.label.as_deref())
                    {
                        bar.println(format!("{}: report not written: {e:#}", o.file));
                    }
                    if let Some(e) = &o.error {
                        bar.println(format!("{}: {e}", o.file));
                    }
                    bar.set_message(o.file.clone());
                    bar.inc(1);
                    if let Ok(mut slot) = outcomes[i].lock() {
                        *slot = Some(o);
                    }
                }
            });
        }
    });
    bar.finish_with_message("done");
    let outcomes: Vec<Outcome> = outcomes
        .into_iter()
        .filter_map(|m| m.into_inner().ok().flatten())
        .collect();
    let rows: Vec<ResultRow<'_>> = outcomes
        .iter()
        .map(|o| ResultRow {
            file: &o.file,
            label: a.label.as_deref(),
            status: if o.error.is_some() {
                "failed"
            } else {
                "succeeded"
            },
            duration_s: o
                .trial
                .as_ref()
                .map(|t| t.cop_ap_mm.len() as f64 / t.rate_hz),
            rate_hz: o.trial.as_ref().map(|t| t.rate_hz),
            report: o.report.as_ref(),
            recording: o.recording.as_ref(),
            error: o.error.as_deref(),
        })
        .collect();
    std::fs::write(&a.out, to_csv(&rows)?)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    eprintln!(
        "{} files: {} fitted, {failed} failed; table in {}",
        rows.len(),
        rows.len() - failed,
        a.out.display()
    );
    Ok(())
}
