//! `swayfit compare`: two visits of one person, each a folder (or a list of
//! files) fitted alike, compared per condition and parameter against the
//! minimal detectable change (docs/compare.md).

use super::batch::{job_count, progress_bar, say, session_options};
use super::{RecordingArgs, in_flag_words};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use swayfit::fit::Method;
use swayfit::report::{FileOutcome, comparison_csv, render_comparison};
use swayfit::request::{CompareRequest, run_compare};

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The first visit's folder or files (give it more than once for a list).
    #[arg(long, required = true, value_name = "PATH")]
    pub first: Vec<PathBuf>,
    /// The second visit's folder or files; each ratio is second / first.
    #[arg(long, required = true, value_name = "PATH")]
    pub second: Vec<PathBuf>,
    /// The name the first visit goes by (default: its first path's name).
    #[arg(long)]
    pub first_label: Option<String>,
    /// The name the second visit goes by.
    #[arg(long)]
    pub second_label: Option<String>,
    /// Which condition each file is (and that both visits are one person):
    /// a subjects table as `batch --subjects` reads it, `file` relative to
    /// each visit's folder.
    #[arg(long, value_name = "FILE")]
    pub subjects: Option<PathBuf>,
    /// Write the comparison here: CSV when the name ends in `.csv` (one row
    /// per condition and quantity), else JSON; without it, JSON on stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the comparison's page here (HTML: per condition a table and a
    /// figure of the changes inside the minimal detectable change).
    #[arg(long, value_name = "FILE")]
    pub page: Option<PathBuf>,
    /// spectral (default) or measures.
    #[arg(long)]
    pub method: Option<Method>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub spectral: super::SpectralArgs,
    /// The subject's body (K_P/mgh and K_D/mgh use it).
    #[command(flatten)]
    pub subject: super::SubjectArgs,
    #[command(flatten)]
    pub recording: RecordingArgs,
    #[command(flatten)]
    pub options: super::OptionArgs,
}

pub fn run(a: CompareArgs) -> Result<()> {
    let (reading, overrides) =
        session_options(a.method, &a.spectral, &a.subject, &a.recording, &a.options)?;
    let request = CompareRequest {
        first: a.first.clone(),
        first_label: a.first_label.clone(),
        second: a.second.clone(),
        second_label: a.second_label.clone(),
        subjects: a.subjects.clone(),
        reading,
        overrides,
        jobs: job_count(a.jobs),
    };
    let bar = progress_bar(0);
    let warn = |w: &str| say(&bar, &in_flag_words(w));
    let done = |o: &FileOutcome| {
        bar.inc_length(1);
        bar.set_message(o.file.clone());
        bar.inc(1);
    };
    let comparison = run_compare(&request, &warn, &done).map_err(|e| {
        bar.finish_and_clear();
        anyhow::anyhow!(in_flag_words(&e.to_string()))
    })?;
    bar.finish_and_clear();
    if let Some(page) = &a.page {
        let html = render_comparison(&comparison, None)?;
        std::fs::write(page, html).with_context(|| format!("cannot write {}", page.display()))?;
    }
    let is_csv = a
        .out
        .as_ref()
        .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")));
    let text = if is_csv {
        comparison_csv(&comparison)?
    } else {
        serde_json::to_string_pretty(&comparison)? + "\n"
    };
    match &a.out {
        Some(p) => {
            std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))?;
            let exceeding = comparison
                .changes
                .iter()
                .filter(|c| c.exceeds_mdc == Some(true))
                .count();
            eprintln!(
                "{} changes compared, {exceeding} beyond the minimal detectable change; written to {}",
                comparison.changes.len(),
                p.display()
            );
        }
        None => print!("{text}"),
    }
    Ok(())
}
