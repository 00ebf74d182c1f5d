//! Subcommands of the binary. Each parses its flags, calls the library and
//! prints; errors go to stderr with a non-zero exit code.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use swayfit::measures::{Protocol, ProtocolKind, compute_measures};
use swayfit::model::{Body, ControlParams, Preset, SimConfig, simulate};
use swayfit::recording::{ReadOptions, Recording, Units, read_recording};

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
}

/// Model parameters; unset ones come from the preset.
#[derive(Debug, Args, Clone)]
pub struct ParamArgs {
    /// Preset the unset parameters come from.
    #[arg(long, default_value = "center-normal")]
    pub preset: Preset,
    /// K_P, Nm/deg.
    #[arg(long)]
    pub kp: Option<f64>,
    /// K_D, Nm s/deg.
    #[arg(long)]
    pub kd: Option<f64>,
    /// K_I, Nm/(s deg).
    #[arg(long)]
    pub ki: Option<f64>,
    /// Time delay τ_d, s.
    #[arg(long)]
    pub delay: Option<f64>,
    /// Noise gain K_N, Nm.
    #[arg(long)]
    pub kn: Option<f64>,
    /// Passive stiffness K_pas, Nm/deg.
    #[arg(long)]
    pub kpas: Option<f64>,
    /// Passive damping B_pas, Nm s/deg.
    #[arg(long)]
    pub bpas: Option<f64>,
}

impl ParamArgs {
    pub fn params(&self) -> ControlParams {
        let mut p = self.preset.params();
        let set = |slot: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(&mut p.kp, self.kp);
        set(&mut p.kd, self.kd);
        set(&mut p.ki, self.ki);
        set(&mut p.delay, self.delay);
        set(&mut p.kn, self.kn);
        set(&mut p.kpas, self.kpas);
        set(&mut p.bpas, self.bpas);
        p
    }
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Duration, s.
    #[arg(long, default_value_t = 800.0)]
    pub duration: f64,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// How to read a recording file.
#[derive(Debug, Args, Clone)]
pub struct RecordingArgs {
    /// AP column: header name or number (from 1). Default: auto-detected.
    #[arg(long)]
    pub column: Option<String>,
    /// Units of the AP column when the header does not say.
    #[arg(long)]
    pub units: Option<Units>,
    /// Sampling rate, Hz, when the file has no time column.
    #[arg(long)]
    pub rate: Option<f64>,
}

impl RecordingArgs {
    pub fn read(&self, path: &PathBuf) -> Result<Recording> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let rec = read_recording(
            &text,
            &ReadOptions {
                column: self.column.clone(),
                units: self.units,
                rate_hz: self.rate,
                min_duration_s: None,
            },
        )
        .with_context(|| format!("{}", path.display()))?;
        for w in &rec.warnings {
            eprintln!("warning: {w}");
        }
        Ok(rec)
    }
}

#[derive(Debug, Args)]
pub struct MeasuresArgs {
    /// Recording file (CSV/TSV text).
    pub file: PathBuf,
    #[command(flatten)]
    pub recording: RecordingArgs,
    /// Measurement protocol.
    #[arg(long, default_value = "full-record")]
    pub protocol: ProtocolKind,
    /// Segment length, s (matched only; default the recording's length).
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Optional first-order low-pass, Hz (matched only).
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => run_simulate(a),
        Command::Measures(a) => run_measures(a),
    }
}

fn run_simulate(a: SimulateArgs) -> Result<()> {
    let params = a.params.params();
    let cfg = SimConfig {
        duration_s: a.duration,
        seed: a.seed,
        ..SimConfig::default()
    };
    let sim = simulate(&params, &Body::default(), &cfg)?;
    let out = std::io::stdout();
    let mut w = BufWriter::new(out.lock());
    writeln!(w, "time_s,cop_ap_mm,com_ap_mm")?;
    for (i, (cop, com)) in sim.cop_ap_mm.iter().zip(&sim.com_ap_mm).enumerate() {
        writeln!(w, "{:.2},{:.6},{:.6}", i as f64 / sim.rate_hz, cop, com)?;
    }
    w.flush()?;
    if let Some(t) = sim.fell_at_s {
        bail!("the model fell at t = {t:.2} s (lean beyond 15°); the trace stops there");
    }
    Ok(())
}

/// The protocol a recording is measured with.
pub fn recording_protocol(
    kind: ProtocolKind,
    segment_s: Option<f64>,
    lowpass_hz: Option<f64>,
    rec: &Recording,
) -> Protocol {
    match kind {
        ProtocolKind::Matched => Protocol {
            segment_s: Some(segment_s.unwrap_or(rec.cop_ap_mm.len() as f64 / rec.rate_hz)),
            lowpass_hz,
            ..Protocol::new(kind)
        },
        _ => Protocol {
            segment_s,
            lowpass_hz,
            ..Protocol::new(kind)
        },
    }
}

fn run_measures(a: MeasuresArgs) -> Result<()> {
    let rec = a.recording.read(&a.file)?;
    let protocol = recording_protocol(a.protocol, a.segment_s, a.lowpass_hz, &rec);
    let report = compute_measures(&rec.cop_ap_mm, rec.rate_hz, &protocol)?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "protocol": report.protocol.name,
            "segments": report.segments,
            "measures": report.measures,
        }))?
    );
    Ok(())
}
