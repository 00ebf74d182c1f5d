//! `swayfit compare`: two visits of one person, each a folder (or a list of
//! files) fitted alike, compared per condition and parameter against the
//! minimal detectable change (docs/compare.md).

use super::study::{StudyFitArgs, with_progress, write_answer};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use swayfit::report::{comparison_csv, render_comparison};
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
    #[command(flatten)]
    pub fit: StudyFitArgs,
}

pub fn run(a: CompareArgs) -> Result<()> {
    let (reading, overrides, jobs) = a.fit.resolve()?;
    let request = CompareRequest {
        first: a.first.clone(),
        first_label: a.first_label.clone(),
        second: a.second.clone(),
        second_label: a.second_label.clone(),
        subjects: a.subjects.clone(),
        reading,
        overrides,
        jobs,
    };
    let comparison = with_progress(|(warn, done)| run_compare(&request, warn, done))?;
    if let Some(page) = &a.page {
        let html = render_comparison(&comparison, None)?;
        std::fs::write(page, html).with_context(|| format!("cannot write {}", page.display()))?;
    }
    let exceeding = comparison
        .changes
        .iter()
        .filter(|c| c.exceeds_mdc == Some(true))
        .count();
    write_answer(
        a.out.as_deref(),
        || Ok(serde_json::to_string_pretty(&comparison)?),
        || Ok(comparison_csv(&comparison)?),
        &format!(
            "{} changes compared, {exceeding} beyond the minimal detectable change",
            comparison.changes.len()
        ),
    )
}
