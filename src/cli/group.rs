//! `swayfit group`: a study's folder fitted with its subjects table, and the
//! effects of vision, surface, sex and age on every parameter and 2-D
//! measure from a mixed model with subject as a random effect (docs/group.md).

use super::study::{StudyFitArgs, with_progress, write_answer};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use swayfit::norms::{Covariate, Effect};
use swayfit::report::{effects_csv, study_xlsx};
use swayfit::request::{GroupRequest, run_group_study};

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
    /// per quantity and effect); a spreadsheet when it ends in `.xlsx`
    /// (sheets trials, subjects, effects and columns: the study's whole
    /// table beside its effects); else JSON; without it, JSON on stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub fit: StudyFitArgs,
}

pub fn run(a: GroupArgs) -> Result<()> {
    let (reading, overrides, jobs) = a.fit.resolve()?;
    let request = GroupRequest {
        inputs: a.inputs.clone(),
        subjects: Some(a.subjects.clone()),
        effects: a.effects.clone(),
        covariates: a.covariates.clone(),
        reading,
        overrides,
        jobs,
    };
    let (effects, outcomes) = with_progress(|(warn, done)| run_group_study(&request, warn, done))?;
    if let Some(path) = a.out.as_deref().filter(|p| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("xlsx"))
    }) {
        let rows: Vec<_> = outcomes.iter().map(|o| o.row(None)).collect();
        let bytes = study_xlsx(&rows, Some(&effects))?;
        std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!(
            "effects on {} quantities and {} trials; written to {}",
            effects.quantities.len(),
            rows.len(),
            path.display()
        );
        return Ok(());
    }
    write_answer(
        a.out.as_deref(),
        || Ok(serde_json::to_string_pretty(&effects)?),
        || Ok(effects_csv(&effects)?),
        &format!("effects on {} quantities", effects.quantities.len()),
    )
}
