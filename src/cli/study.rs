//! What `compare` and `group` share: the flags every file of a study is
//! fitted under, the progress bar over the fits, and the answer written
//! as JSON or CSV.

use super::batch::{job_count, progress_bar, say, session_options};
use super::{RecordingArgs, in_flag_words};
use anyhow::{Context, Result};
use clap::Args;
use std::path::Path;
use swayfit::fit::Method;
use swayfit::report::FileOutcome;
use swayfit::request::{FitOverrides, RecordingOptions};

/// The flags every file of the study is fitted under.
#[derive(Debug, Args)]
pub struct StudyFitArgs {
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

impl StudyFitArgs {
    /// The options and the number of files fitted at once.
    pub fn resolve(&self) -> Result<(RecordingOptions, FitOverrides, usize)> {
        let (reading, overrides) = session_options(
            self.method,
            &self.spectral,
            &self.subject,
            &self.recording,
            &self.options,
        )?;
        Ok((reading, overrides, job_count(self.jobs)))
    }
}

/// A warning callback and a per-file step.
type Hooks<'a> = (&'a (dyn Fn(&str) + Sync), &'a (dyn Fn(&FileOutcome) + Sync));

/// Runs `work` with a progress bar over its fits (warnings above it, the
/// core's option names in flag words); its refusal in flag words too.
pub fn with_progress<T, E: std::fmt::Display>(
    work: impl FnOnce(Hooks<'_>) -> Result<T, E>,
) -> Result<T> {
    let bar = progress_bar(0);
    let warn = |w: &str| say(&bar, &in_flag_words(w));
    let done = |o: &FileOutcome| {
        bar.inc_length(1);
        bar.set_message(o.file.clone());
        bar.inc(1);
    };
    let out = work((&warn, &done));
    bar.finish_and_clear();
    out.map_err(|e| anyhow::anyhow!(in_flag_words(&e.to_string())))
}

/// Writes the answer to `out` — CSV when its name ends in `.csv`, else
/// JSON — or JSON to stdout without one; `summary` is said on stderr.
pub fn write_answer(
    out: Option<&Path>,
    json: impl FnOnce() -> Result<String>,
    csv: impl FnOnce() -> Result<String>,
    summary: &str,
) -> Result<()> {
    let is_csv = out.is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")));
    let text = if is_csv { csv()? } else { json()? + "\n" };
    match out {
        Some(p) => {
            std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))?;
            eprintln!("{summary}; written to {}", p.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}
