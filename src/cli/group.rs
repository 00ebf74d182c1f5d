//! `swayfit group`: a study's folder fitted with its subjects table, and the
//! effects of vision, surface, sex and age on every parameter and 2-D
//! measure from a mixed model with subject as a random effect (docs/group.md).

use super::batch::{job_count, progress_bar, say, session_options};
use super::{RecordingArgs, in_flag_words};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use swayfit::fit::Method;
use swayfit::norms::{Covariate, Effect};
use swayfit::report::{FileOutcome, effects_csv};
use swayfit::request::{GroupRequest, run_group};

#[derive(Debug, Args)]
pub struct GroupArgs {
    /// The study's folders and files.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Who each file is and how they stood (subject, age, sex, vision,
    /// surface): a subjects table as `batch --subjects` reads it.
    #[arg(long, required = true, value_name = "FILE")]
    pub subjects: PathBuf,
    /// An effect to estimate: vision (closed / open), surface (foam / firm)
    /// or sex (male / female); repeat the flag for several.
    #[arg(long = "effect", value_name = "NAME")]
    pub effects: Vec<Effect>,
    /// A covariate: age (the ratio per 10 years).
    #[arg(long = "covariate", value_name = "NAME")]
    pub covariates: Vec<Covariate>,
    /// Write the effects here: CSV when the name ends in `.csv` (one row
    /// per quantity and effect), else JSON; without it, JSON on stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// spectral (default) or measures.
    #[arg(long)]
    pub method: Option<Method>,
    /// Files fitted at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub spectral: super::SpectralArgs,
    #[command(flatten)]
    pub subject: super::SubjectArgs,
    #[command(flatten)]
    pub recording: RecordingArgs,
    #[command(flatten)]
    pub options: super::OptionArgs,
}

pub fn run(a: GroupArgs) -> Result<()> {
    let (reading, overrides) =
        session_options(a.method, &a.spectral, &a.subject, &a.recording, &a.options)?;
    let request = GroupRequest {
        inputs: a.inputs.clone(),
        subjects: Some(a.subjects.clone()),
        effects: a.effects.clone(),
        covariates: a.covariates.clone(),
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
    let effects = run_group(&request, &warn, &done).map_err(|e| {
        bar.finish_and_clear();
        anyhow::anyhow!(in_flag_words(&e.to_string()))
    })?;
    bar.finish_and_clear();
    let is_csv = a
        .out
        .as_ref()
        .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")));
    let text = if is_csv {
        effects_csv(&effects)?
    } else {
        serde_json::to_string_pretty(&effects)? + "\n"
    };
    match &a.out {
        Some(p) => {
            std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))?;
            eprintln!(
                "effects on {} quantities written to {}",
                effects.quantities.len(),
                p.display()
            );
        }
        None => print!("{text}"),
    }
    Ok(())
}
