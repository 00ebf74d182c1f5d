//! Subcommands of the binary. Each parses its flags, calls the library and
//! prints; errors go to stderr with a non-zero exit code.

mod batch;
mod fit;
mod model;
mod norms;
mod recording;
mod serve;

use fit::run_fit_command;
pub use fit::{FitArgs, OptionArgs, ParamFlags, SpectralArgs, SubjectArgs};
pub use model::{ExpectedArgs, SensitivityArgs, SimulateArgs};
use model::{run_expected, run_sensitivity, run_simulate};
pub use recording::{MeasuresArgs, RecordingArgs};
use recording::{print_measures, run_measures};
pub use serve::ServeArgs;
use serve::run_serve;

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
    Batch(batch::BatchArgs),
    /// The reference table: build it from the public BDS database, or check
    /// its P5–P95 ranges by leaving one subject out.
    #[command(subcommand)]
    Norms(norms::NormsCommand),
    /// The repeat study of a folder of repeated trials: within-subject SD,
    /// ICC and minimal detectable change per parameter and measure.
    Repeatability(norms::RepeatabilityArgs),
    /// Run the HTTP service.
    Serve(ServeArgs),
    /// Print the OpenAPI document.
    Openapi,
}

/// A message of the core (which names options as the API spells them:
/// `units=cm`, `pass column`) in the command line's words (`--units cm`,
/// `pass --column`).
pub fn in_flag_words(message: &str) -> String {
    let mut out = message.to_string();
    for (api, cli) in [
        ("time_units=", "--time-units "),
        ("moment_units=", "--moment-units "),
        ("axes=", "--axes "),
        ("split_baseline_s", "--split-baseline-s"),
        ("split_threshold", "--split-threshold"),
        ("split_on", "--split-on"),
        ("start_s", "--start-s"),
        ("plate_spacing_mm", "--plate-spacing-mm"),
        ("board_size_mm", "--board-size-mm"),
        ("board_tare_s", "--board-tare-s"),
        ("board_offsets", "--board-offsets"),
        ("board_gains", "--board-gains"),
        ("end_s", "--end-s"),
        ("units=", "--units "),
        ("pass time_units", "pass --time-units"),
        ("pass units", "pass --units"),
        ("pass column", "pass --column"),
        ("pass rate", "pass --rate"),
        ("pass fill_gaps", "pass --fill-gaps"),
    ] {
        let mut rebuilt = String::with_capacity(out.len());
        let mut rest = out.as_str();
        while let Some(i) = rest.find(api) {
            let prev = rest[..i].chars().last().or_else(|| rebuilt.chars().last());
            let standalone = prev.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == '-'));
            rebuilt.push_str(&rest[..i]);
            rebuilt.push_str(if standalone { cli } else { api });
            rest = &rest[i + api.len()..];
        }
        rebuilt.push_str(rest);
        out = rebuilt;
    }
    out
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => run_simulate(a),
        Command::Measures(a) => run_measures(a),
        Command::Fit(a) => run_fit_command(*a),
        Command::Expected(a) => run_expected(a),
        Command::Sensitivity(a) => run_sensitivity(a),
        Command::Batch(a) => batch::run(a),
        Command::Norms(c) => norms::run(c),
        Command::Repeatability(a) => norms::run_repeatability(a),
        Command::Serve(a) => run_serve(a),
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
    /// `--kp …`, the body is `--height --mass`).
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
        // and `body` are `--kp …` and `--height --mass`).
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
        // Names inside other words stay.
        assert_eq!(
            in_flag_words("cop_units=3, bypass rate"),
            "cop_units=3, bypass rate"
        );
    }
}
