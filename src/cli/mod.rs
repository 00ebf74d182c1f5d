//! Subcommands of the binary. Each parses its flags, calls the library and
//! prints; errors go to stderr with a non-zero exit code.

mod batch;
mod compare;
mod fit;
mod group;
mod model;
mod norms;
mod recording;
mod serve;
mod study;
mod worker;

use fit::run_fit_command;
pub use fit::{FitArgs, OptionArgs, ParamFlags, SpectralArgs, SubjectArgs};
pub use model::{ExpectedArgs, SensitivityArgs, SimulateArgs};
use model::{run_expected, run_sensitivity, run_simulate};
pub use recording::{MeasuresArgs, RecordingArgs};
use recording::{print_measures, run_measures};
pub use serve::ServeArgs;
use serve::run_serve;
pub use worker::WorkerArgs;
use worker::run_worker;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;
use swayfit::fit::{
    CancelToken, Engine, FitOptions, Method, Objective, Progress, SpectralLikelihood, Target,
    parse_band_hz,
};
use swayfit::measures::{MeasureName, Protocol, ProtocolKind};
use swayfit::model::{Body, ParamName, ParamOverrides, Preset, SimConfig, simulate};
use swayfit::recording::{Recording, TimeUnits, Units};
use swayfit::request::{
    FitLimits, FitOverrides, FitRequest, FitSource, PlanError, PlannedFit, RecordingOptions,
    Subject, TrialUpload,
};
use swayfit::spectral::{expected_measures, sensitivity_at};

/// Fits a model of human postural control to centre-of-pressure sway.
#[derive(Debug, Parser)]
#[command(name = "swayfit", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate the model; CSV (time_s,cop_ap_mm,com_ap_mm) on stdout.
    Simulate(SimulateArgs),
    /// Compute the 15 sway measures of a recording; JSON on stdout.
    Measures(MeasuresArgs),
    /// Estimate control parameters from a target or a recording; JSON report on stdout.
    Fit(Box<FitArgs>),
    /// Expected measures of a parameter set, from the spectrum without
    /// simulation (spec §12); JSON on stdout, shaped as `measures` prints.
    Expected(ExpectedArgs),
    /// Elasticities d ln(measure)/d ln(parameter) of the expected measures
    /// at a parameter set (the paper's sensitivity analysis, exact); JSON.
    Sensitivity(SensitivityArgs),
    /// Fit every recording of a folder (or the files given), each on its
    /// own: one CSV row per file, optional HTML reports.
    Batch(Box<batch::BatchArgs>),
    /// Two visits of one person (two folders or lists of files): per
    /// condition and parameter the change, its 95 % interval and whether
    /// it exceeds the minimal detectable change; JSON, CSV or a page.
    Compare(Box<compare::CompareArgs>),
    /// Group effects (vision, surface, sex, age) on every parameter and 2-D
    /// measure of a study: a mixed model with subject as a random effect,
    /// effects as ratios with 95 % intervals; JSON or CSV.
    Group(Box<group::GroupArgs>),
    /// The reference table: build it from the public BDS database, or check
    /// its P5–P95 ranges by leaving one subject out.
    #[command(subcommand)]
    Norms(norms::NormsCommand),
    /// The repeat study of a folder of repeated trials: within-subject SD,
    /// ICC and minimal detectable change per parameter and measure.
    Repeatability(norms::RepeatabilityArgs),
    /// Run the HTTP service.
    Serve(ServeArgs),
    /// Run queued fits without the HTTP API: a compute node's consumer of
    /// the PostgreSQL queue that `serve` instances fill.
    Worker(WorkerArgs),
    /// Print the OpenAPI document.
    Openapi,
}

/// A message of the core (which names options as the API spells them:
/// `units=cm`, `pass column`, `split_on`) in the command line's words
/// (`--units cm`, `pass --column`, `--split-on`). A spelling rule, not a
/// table: every flag is its option's name with `-` for `_`, so an option
/// name that is a flag of this command line becomes the flag where it
/// stands as a name — written `name=`, after `pass `, or (a name with `_`,
/// never an English word) standing alone; `options.name` stays.
pub fn in_flag_words(message: &str) -> String {
    let mut out = String::with_capacity(message.len() + 16);
    let mut rest = message;
    while let Some(start) = rest.find(|c: char| c.is_ascii_lowercase()) {
        let (before, word_on) = rest.split_at(start);
        let len = word_on
            .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'))
            .unwrap_or(word_on.len());
        let (word, after) = word_on.split_at(len);
        out.push_str(before);
        rest = after;
        match as_flag(word, &out, after) {
            Some(flag) if after.starts_with('=') => {
                out.push_str(&format!("--{flag} "));
                rest = &after[1..];
            }
            Some(flag) => out.push_str(&format!("--{flag}")),
            None => out.push_str(word),
        }
    }
    out.push_str(rest);
    out
}

/// The flag `word` names (what precedes it is `before`, what follows
/// `after`), when it stands as an option's name and the option is a flag.
fn as_flag(word: &str, before: &str, after: &str) -> Option<String> {
    let prev = before.chars().last();
    if prev.is_some_and(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | '.')) {
        return None;
    }
    let passed = before
        .strip_suffix("pass ")
        .is_some_and(|b| b.chars().last().is_none_or(|c| !c.is_alphanumeric()));
    if !(after.starts_with('=') || passed || word.contains('_')) {
        return None;
    }
    let flag = word.replace('_', "-");
    flag_names().contains(&flag).then_some(flag)
}

/// Every long flag of every command.
fn flag_names() -> &'static std::collections::BTreeSet<String> {
    static NAMES: std::sync::OnceLock<std::collections::BTreeSet<String>> =
        std::sync::OnceLock::new();
    NAMES.get_or_init(|| {
        fn walk(c: &clap::Command, out: &mut std::collections::BTreeSet<String>) {
            out.extend(
                c.get_arguments()
                    .filter_map(|a| a.get_long().map(str::to_string)),
            );
            for sub in c.get_subcommands() {
                walk(sub, out);
            }
        }
        let mut out = std::collections::BTreeSet::new();
        walk(&<Cli as clap::CommandFactory>::command(), &mut out);
        out
    })
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => run_simulate(a),
        Command::Measures(a) => run_measures(a),
        Command::Fit(a) => run_fit_command(*a),
        Command::Expected(a) => run_expected(a),
        Command::Sensitivity(a) => run_sensitivity(a),
        Command::Batch(a) => batch::run(*a),
        Command::Compare(a) => compare::run(*a),
        Command::Group(a) => group::run(*a),
        Command::Norms(c) => norms::run(c),
        Command::Repeatability(a) => norms::run_repeatability(a),
        Command::Serve(a) => run_serve(a),
        Command::Worker(a) => run_worker(a),
        Command::Openapi => {
            println!("{}", swayfit::api::openapi_json());
            Ok(())
        }
    }
}

pub(crate) use swayfit::report::file_name;

/// Pretty JSON on stdout; a closed pipe (`| head`) is not an error.
fn print_json(v: &impl serde::Serialize) -> Result<()> {
    let mut out = std::io::stdout().lock();
    let r = serde_json::to_writer_pretty(&mut out, v)
        .map_err(std::io::Error::from)
        .and_then(|_| writeln!(out));
    match r {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

#[cfg(test)]
mod tests {
    use super::{Cli, Command, in_flag_words};
    use clap::Parser;

    /// Every fit option has a flag: a `fit` with every flag leaves only the
    /// options the flags spell otherwise (the start's and fixed values are
    /// `--kp …`, the body is `--height-m --mass-kg`).
    #[test]
    fn every_fit_option_has_a_flag() {
        let cli = Cli::try_parse_from([
            "swayfit",
            "fit",
            "--recording",
            "a.csv",
            "--method",
            "measures",
            "--engine",
            "simulation",
            "--likelihood",
            "whittle",
            "--band",
            "0.1,4",
            "--lab-lowpass-hz",
            "10",
            "--lab-lowpass-order",
            "2",
            "--lab-lowpass-form",
            "zero-lag",
            "--allow-unidentifiable",
            "--height",
            "1.7",
            "--mass",
            "70",
            "--measures",
            "RMS,MV",
            "--free",
            "kp,kn",
            "--kp",
            "15",
            "--seed",
            "3",
            "--duration",
            "100",
            "--replicates",
            "2",
            "--objective",
            "relative",
            "--no-kn-profile",
            "--max-evaluations",
            "50",
            "--label",
            "x",
        ])
        .unwrap();
        let Command::Fit(a) = cli.command else {
            panic!("not a fit")
        };
        let unset: Vec<String> = serde_json::to_value(a.overrides())
            .unwrap()
            .as_object()
            .unwrap()
            .iter()
            .filter(|(_, v)| v.is_null())
            .map(|(k, _)| k.clone())
            .collect();
        // What no flag spells, `-o NAME=VALUE` does (the objects `fixed`
        // and `body` are `--kp …` and `--height-m --mass-kg`).
        let flat = swayfit::request::FlatOptions::names();
        for k in &unset {
            assert!(
                ["fixed", "body"].contains(&k.as_str()) || flat.contains(&k.as_str()),
                "fit option {k} cannot be given on the command line"
            );
        }
        assert!(
            unset.len() <= 2,
            "{unset:?}: the flags no longer spell these"
        );
    }

    /// `-o` sets any option by its JSON name, over the flags.
    #[test]
    fn dash_o_reaches_the_options() {
        let cli = Cli::try_parse_from([
            "swayfit",
            "fit",
            "--recording",
            "a.csv",
            "--seed",
            "3",
            "-o",
            "seed=5",
            "-o",
            "lab_lowpass_order=8",
            "--option",
            "column=COPy[cm]",
        ])
        .unwrap();
        let Command::Fit(a) = cli.command else {
            panic!("not a fit")
        };
        let (reading, fit) = a
            .options
            .over(
                a.recording_args.options(a.protocol, None, None),
                a.overrides(),
            )
            .unwrap();
        assert_eq!(fit.seed, Some(5));
        assert_eq!(fit.lab_lowpass_order, Some(8));
        assert_eq!(reading.column.as_deref(), Some("COPy[cm]"));
        assert!(Cli::try_parse_from(["swayfit", "fit", "--recording", "a", "-o", "seed"]).is_err());
    }

    /// A flag is its option's name with `-` for `_`, or `--no-` and it for
    /// a switch whose default is on (the old spellings, `--duration`,
    /// `--band`, `--height`, `--mass`, `--no-kn-profile`, are hidden aliases).
    #[test]
    fn every_flag_of_an_option_is_spelled_as_its_name() {
        let missing: Vec<&str> = swayfit::request::FlatOptions::names()
            .into_iter()
            .filter(|n| {
                let flag = n.replace('_', "-");
                let names = super::flag_names();
                !(names.contains(&flag) || names.contains(&format!("no-{flag}")))
            })
            .collect();
        assert_eq!(
            missing,
            Vec::<&str>::new(),
            "options without a flag of their name"
        );
    }

    #[test]
    fn messages_name_the_flags() {
        assert_eq!(
            in_flag_words("its sway is plausible either way; pass units=mm or units=cm"),
            "its sway is plausible either way; pass --units mm or --units cm"
        );
        assert_eq!(
            in_flag_words("if the time column is in ms or µs, pass time_units=ms or time_units=us"),
            "if the time column is in ms or µs, pass --time-units ms or --time-units us"
        );
        assert_eq!(
            in_flag_words("pass column (a name or a number from 1); pass fill_gaps to interpolate"),
            "pass --column (a name or a number from 1); pass --fill-gaps to interpolate"
        );
        assert_eq!(
            in_flag_words("split_on and start_s; options.duration_s stays; the units stay"),
            "--split-on and --start-s; options.duration_s stays; the units stay"
        );
        // Names inside other words stay.
        assert_eq!(
            in_flag_words("cop_units=3, bypass rate"),
            "cop_units=3, bypass rate"
        );
    }
}
