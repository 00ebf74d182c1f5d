//! Subcommands of the binary. Each parses its flags, calls the library and
//! prints; errors go to stderr with a non-zero exit code.

mod batch;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;
use swayfit::fit::{
    CancelToken, Engine, FitLimits, FitOptions, FitOverrides, FitRequest, FitSource, Method,
    Objective, PlanError, PlannedFit, Progress, RecordingOptions, SpectralLikelihood, Subject,
    Target, TrialUpload, parse_band_hz,
};
use swayfit::measures::{MeasureName, Protocol, ProtocolKind, compute_measures};
use swayfit::model::{Body, ParamName, ParamOverrides, Preset, SimConfig, simulate};
use swayfit::recording::{
    ReadOptions, Recording, TimeUnits, Units, read_recording_bytes, recording_protocol,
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
    /// Run the HTTP service.
    Serve(ServeArgs),
    /// Print the OpenAPI document.
    Openapi,
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Database: `sqlite://PATH` (embedded, created if missing; one
    /// process) or `postgres://USER:PASSWORD@HOST:PORT/DB` (shared by several
    /// instances behind a load balancer).
    #[arg(
        long,
        env = "SWAYFIT_DATABASE_URL",
        default_value = "sqlite://swayfit.db"
    )]
    pub database_url: String,
    /// Most threads fitting at once (replicates included); default the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// An origin (scheme://host[:port]) allowed cross-origin requests;
    /// repeatable. None by default.
    #[arg(long, env = "SWAYFIT_CORS_ORIGIN", value_delimiter = ',')]
    pub cors_origin: Vec<String>,
    /// Most queued fits before new ones get 503.
    #[arg(long, default_value_t = swayfit::api::Limits::default().max_queue)]
    pub max_queue: i64,
    /// API keys, one `LABEL TOKEN` per line: requests then need
    /// `Authorization: Bearer TOKEN` and see only their label's fits.
    /// Without it the service is open to anyone who reaches the port.
    #[arg(long, env = "SWAYFIT_API_KEY_FILE")]
    pub api_key_file: Option<std::path::PathBuf>,
    /// Serve `/metrics` without a key (counts only; for a scraper on a private network).
    #[arg(long, env = "SWAYFIT_PUBLIC_METRICS")]
    pub public_metrics: bool,
    /// Delete finished fits (their recordings, results and reports) this many
    /// days after they finished; fractions allowed. Default: keep them.
    #[arg(long, env = "SWAYFIT_RETENTION_DAYS")]
    pub retention_days: Option<f64>,
    /// Most queued fits of one lab (with API keys), so that one lab cannot
    /// fill the queue for the others.
    #[arg(long, env = "SWAYFIT_MAX_QUEUE_PER_LAB", default_value_t = swayfit::api::Limits::default().max_queue_per_lab)]
    pub max_queue_per_lab: i64,
    /// A label whose keys may read `/metrics` (which counts every lab's
    /// fits); repeatable. Other labs' keys get 403.
    #[arg(long, env = "SWAYFIT_METRICS_LAB", value_delimiter = ',')]
    pub metrics_lab: Vec<String>,
    /// Most open connections; more are closed at once (keep it under the
    /// process's descriptor limit, `ulimit -n`).
    #[arg(long, default_value_t = swayfit::api::Limits::default().max_connections as u32,
          value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub max_connections: u32,
    /// Seconds a client has to send a request's headers; a keep-alive
    /// connection idle this long is closed.
    #[arg(long, default_value_t = swayfit::api::Limits::default().header_read_timeout_s)]
    pub header_read_timeout: f64,
    /// Seconds to wait for open requests at shutdown, after running fits
    /// went back to the queue.
    #[arg(long, default_value_t = swayfit::api::Limits::default().shutdown_grace_s)]
    pub shutdown_grace: f64,
    /// Lease on a running fit, s: an instance that dies loses its fits to
    /// the others this long after its last heartbeat (one a second).
    #[arg(long, env = "SWAYFIT_LEASE_SECONDS", default_value_t = swayfit::api::Limits::default().lease_s,
          value_parser = clap::value_parser!(i64).range(3..=3600))]
    pub lease_seconds: i64,
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).multiple(false).args(["target", "recording"])))]
pub struct FitArgs {
    /// Target measures (JSON: {"protocol": ..., "measures": {...}}).
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// A recording to fit; repeat it for several trials of one condition
    /// (fitted jointly, and each on its own).
    #[arg(long)]
    pub recording: Vec<PathBuf>,
    /// spectral (default for recordings: Whittle fit of the periodogram, spec §11)
    /// or measures (match the 15 measures with simulations, spec §8; the only
    /// method for --target).
    #[arg(long)]
    pub method: Option<Method>,
    /// Measures method: analytic (expected measures from the spectrum, no
    /// seed, the default unless --replicates > 1) or simulation.
    #[arg(long)]
    pub engine: Option<Engine>,
    #[command(flatten)]
    pub spectral: SpectralArgs,
    /// Let the spectral fit free kpas or bpas (and ki with --likelihood whittle),
    /// which spontaneous sway does not determine.
    #[arg(long)]
    pub allow_unidentifiable: bool,
    #[command(flatten)]
    pub subject: SubjectArgs,
    #[command(flatten)]
    pub recording_args: RecordingArgs,
    /// Protocol for --recording.
    #[arg(long, default_value = "matched")]
    pub protocol: ProtocolKind,
    /// Segment length for --recording under matched, s (default its length).
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Low-pass for --recording under matched, Hz.
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
    /// Measures of the recording to fit, comma-separated (default all 15).
    #[arg(long, value_delimiter = ',')]
    pub measures: Option<Vec<MeasureName>>,
    /// Free parameters, comma-separated (default kp,kd,delay,kn; and ki
    /// with the debiased spectral likelihood).
    #[arg(long, value_delimiter = ',')]
    pub free: Option<Vec<ParamName>>,
    /// Start point (and values of the fixed parameters).
    #[command(flatten)]
    pub start: ParamFlags,
    /// Noise seed shared by every evaluation.
    #[arg(long, default_value_t = FitOptions::default().seed)]
    pub seed: u64,
    /// Simulated duration per evaluation, s.
    #[arg(long, default_value_t = FitOptions::default().duration_s)]
    pub duration: f64,
    /// Refits with independent seeds for uncertainty.
    #[arg(long, default_value_t = 1)]
    pub replicates: usize,
    /// Threads for replicates (default: the number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Objective: logratio, relative or zscore.
    #[arg(long, default_value = "logratio")]
    pub objective: Objective,
    /// Search K_N like the others instead of solving it in closed form.
    #[arg(long)]
    pub no_kn_profile: bool,
    /// Evaluation budget (default 200 × free parameters).
    #[arg(long)]
    pub max_evaluations: Option<usize>,
    /// Also write the report as a self-contained HTML page here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// A label for the report's title.
    #[arg(long)]
    pub label: Option<String>,
}

/// How the spectral method compares a recording with the model (spec §11, §13).
#[derive(Debug, Args, Clone, Copy)]
pub struct SpectralArgs {
    /// debiased (default: the exact expected periodogram on every line from
    /// 1/T, K_I estimated) or whittle (S on 0.05–5 Hz, K_I held).
    #[arg(long, default_value_t = SpectralLikelihood::default())]
    pub likelihood: SpectralLikelihood,
    /// Band of the spectral fit, Hz: LO,HI (default 0,5 for debiased: every
    /// line from 1/T; 0.05,5 for whittle).
    #[arg(long, value_parser = parse_band_hz)]
    pub band: Option<[f64; 2]>,
    /// The low-pass the lab's software ran over the recording, Hz (the
    /// model's measures pass through it too; detected when not given).
    #[arg(long)]
    pub lab_lowpass_hz: Option<f64>,
    /// Butterworth order of --lab-lowpass-hz (twice it for a forward–backward filter).
    #[arg(long, default_value_t = swayfit::measures::DEFAULT_LAB_FILTER_ORDER, requires = "lab_lowpass_hz")]
    pub lab_lowpass_order: u32,
}

impl SpectralArgs {
    /// These flags as fit overrides (the order only with a frequency).
    pub fn overrides(&self) -> FitOverrides {
        FitOverrides {
            likelihood: Some(self.likelihood),
            band_hz: self.band,
            lab_lowpass_hz: self.lab_lowpass_hz,
            lab_lowpass_order: self.lab_lowpass_hz.map(|_| self.lab_lowpass_order),
            ..FitOverrides::default()
        }
    }
}

/// The subject whose body the model takes.
#[derive(Debug, Args, Clone, Copy)]
pub struct SubjectArgs {
    /// The subject's height, m (with --mass: the body from anthropometric tables).
    #[arg(long, requires = "mass")]
    pub height: Option<f64>,
    /// The subject's mass, kg.
    #[arg(long, requires = "height")]
    pub mass: Option<f64>,
}

impl SubjectArgs {
    /// The body: from height and mass when given, else the paper's adult.
    pub fn body(&self) -> Result<Body> {
        Ok(match (self.height, self.mass) {
            (Some(h), Some(m)) => Body::from_height_mass(h, m)?,
            _ => Body::default(),
        })
    }

    /// The subject, when both height and mass are given.
    pub fn subject(&self) -> Option<Subject> {
        self.height
            .zip(self.mass)
            .map(|(height_m, mass_kg)| Subject { height_m, mass_kg })
    }
}

/// `--preset --kp …`: a preset plus the parameters that differ from it,
/// the command line's spelling of the core's [`ParamOverrides`].
#[derive(Debug, Clone, Default, Args)]
pub struct ParamFlags {
    /// Preset the unset parameters come from (default center-normal).
    #[arg(long)]
    pub preset: Option<Preset>,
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

impl ParamFlags {
    pub fn overrides(&self) -> ParamOverrides {
        ParamOverrides {
            preset: self.preset,
            kp: self.kp,
            kd: self.kd,
            ki: self.ki,
            delay: self.delay,
            kn: self.kn,
            kpas: self.kpas,
            bpas: self.bpas,
        }
    }
}

/// A parameter set, a body, a record length and a protocol: what expected
/// measures are computed for.
#[derive(Debug, Args)]
pub struct ExpectedArgs {
    #[command(flatten)]
    pub params: ParamFlags,
    #[command(flatten)]
    pub subject: SubjectArgs,
    /// Record length, s.
    #[arg(long, default_value_t = SimConfig::default().duration_s)]
    pub duration: f64,
    /// Measurement protocol.
    #[arg(long, default_value = "full-record")]
    pub protocol: ProtocolKind,
    /// Segment length, s (matched only; default the record's length).
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Optional first-order low-pass, Hz (matched only).
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
}

impl ExpectedArgs {
    fn protocol(&self) -> Protocol {
        Protocol {
            segment_s: self.segment_s,
            lowpass_hz: self.lowpass_hz,
            ..Protocol::new(self.protocol)
        }
    }
}

#[derive(Debug, Args)]
pub struct SensitivityArgs {
    #[command(flatten)]
    pub point: ExpectedArgs,
    /// Parameters to differentiate, comma-separated (default every one with a positive value).
    #[arg(long, value_delimiter = ',')]
    pub parameters: Option<Vec<ParamName>>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub params: ParamFlags,
    /// Duration, s.
    #[arg(long, default_value_t = SimConfig::default().duration_s)]
    pub duration: f64,
    /// Noise seed.
    #[arg(long, default_value_t = SimConfig::default().seed)]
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
    /// Units of the time column when its name does not say: s, ms or us.
    #[arg(long)]
    pub time_units: Option<TimeUnits>,
    /// Sampling rate, Hz, when the file has no time column.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Interpolate gaps of up to 0.1 s (skipped samples, blank or NaN
    /// cells), with a warning; without it a gap is an error.
    #[arg(long)]
    pub fill_gaps: bool,
}

/// A message of the core (which names options as the API spells them:
/// `units=cm`, `pass column`) in the command line's words (`--units cm`,
/// `pass --column`).
pub fn in_flag_words(message: &str) -> String {
    let mut out = message.to_string();
    for (api, cli) in [
        ("time_units=", "--time-units "),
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

impl RecordingArgs {
    /// These flags, and the protocol's, as the core's reading options.
    pub fn options(
        &self,
        protocol: ProtocolKind,
        segment_s: Option<f64>,
        lowpass_hz: Option<f64>,
    ) -> RecordingOptions {
        RecordingOptions {
            column: self.column.clone(),
            units: self.units,
            time_units: self.time_units,
            rate: self.rate,
            fill_gaps: Some(self.fill_gaps),
            protocol: Some(protocol),
            segment_s,
            lowpass_hz,
        }
    }

    pub fn read(&self, path: &PathBuf) -> Result<Recording> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let rec = read_recording_bytes(
            &bytes,
            &ReadOptions {
                column: self.column.clone(),
                units: self.units,
                rate_hz: self.rate,
                time_units: self.time_units,
                fill_gaps: self.fill_gaps,
                ..ReadOptions::default()
            },
        )
        .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), in_flag_words(&e.to_string())))?;
        for w in &rec.warnings {
            eprintln!("warning: {}", in_flag_words(w));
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
        Command::Fit(a) => run_fit_command(*a),
        Command::Expected(a) => run_expected(a),
        Command::Sensitivity(a) => run_sensitivity(a),
        Command::Batch(a) => batch::run(a),
        Command::Serve(a) => run_serve(a),
        Command::Openapi => {
            println!("{}", swayfit::api::openapi_json());
            Ok(())
        }
    }
}

fn run_simulate(a: SimulateArgs) -> Result<()> {
    let params = a.params.overrides().resolve();
    let cfg = SimConfig {
        duration_s: a.duration,
        seed: a.seed,
        ..SimConfig::default()
    };
    let sim = simulate(&params, &Body::default(), &cfg)?;
    let out = std::io::stdout();
    let mut w = BufWriter::new(out.lock());
    sim.write_csv(&mut w)?;
    w.flush()?;
    if let Some(t) = sim.fell_at_s {
        bail!("the model fell at t = {t:.2} s (lean beyond 15°); the trace stops there");
    }
    Ok(())
}

fn run_measures(a: MeasuresArgs) -> Result<()> {
    let rec = a.recording.read(&a.file)?;
    let protocol = recording_protocol(
        a.protocol,
        a.segment_s,
        a.lowpass_hz,
        std::slice::from_ref(&rec),
    );
    print_measures(&compute_measures(&rec.cop_ap_mm, rec.rate_hz, &protocol)?)
}

/// `{"protocol", "segments", "measures"}`: what `measures` and `expected` print.
fn print_measures(report: &swayfit::measures::MeasureReport) -> Result<()> {
    print_json(&serde_json::json!({
        "protocol": report.protocol.name,
        "segments": report.segments,
        "measures": report.measures,
    }))
}

fn run_expected(a: ExpectedArgs) -> Result<()> {
    print_measures(&expected_measures(
        &a.params.overrides().resolve(),
        &a.subject.body()?,
        &a.protocol(),
        a.duration,
    )?)
}

fn run_sensitivity(a: SensitivityArgs) -> Result<()> {
    let s = sensitivity_at(
        &a.point.params.overrides().resolve(),
        &a.point.subject.body()?,
        &a.point.protocol(),
        a.point.duration,
        a.parameters.as_deref(),
    )?;
    print_json(&s)
}

impl FitArgs {
    /// The flags as the core's fit overrides.
    fn overrides(&self) -> FitOverrides {
        let start = self.start.overrides();
        FitOverrides {
            free: self.free.clone(),
            start: (start != ParamOverrides::default()).then_some(start),
            seed: Some(self.seed),
            duration_s: Some(self.duration),
            replicates: Some(self.replicates),
            objective: Some(self.objective),
            subject: self.subject.subject(),
            label: self.label.clone(),
            profile_kn: Some(!self.no_kn_profile),
            max_evaluations: self.max_evaluations,
            measures: self.measures.clone(),
            method: self.method,
            engine: self.engine,
            allow_unidentifiable: Some(self.allow_unidentifiable),
            ..self.spectral.overrides()
        }
    }

    /// The fit asked for: the target file's measures or the recordings.
    fn request(&self) -> Result<FitRequest> {
        let source = match &self.target {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                FitSource::Measures(
                    Target::from_json(&text).with_context(|| format!("{}", path.display()))?,
                )
            }
            None => FitSource::Recordings(uploads(&self.recording)?),
        };
        Ok(FitRequest {
            source,
            reading: self
                .recording_args
                .options(self.protocol, self.segment_s, self.lowpass_hz),
            overrides: self.overrides(),
        })
    }
}

fn run_fit_command(a: FitArgs) -> Result<()> {
    let planned = plan(a.request()?)?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let progress = |p: Progress| {
        eprintln!(
            "replicate {} iteration {} evaluations {} best {:.6}",
            p.replicate, p.iteration, p.evaluations, p.best_objective
        );
    };
    let report = planned.plan.run(threads, &progress, &CancelToken::new())?;
    if let Some(path) = &a.report {
        let html = swayfit::report::render(swayfit::report::ReportInput {
            report: &report,
            trials: &planned.plan.trials,
            label: a.label.as_deref(),
            created_at: None,
            subject: a.subject.height.zip(a.subject.mass),
        })?;
        std::fs::write(path, html).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("report written to {}", path.display());
    }
    print_json(&report)
}

/// Recording files as uploads named by their file names.
pub(crate) fn uploads(paths: &[PathBuf]) -> Result<Vec<TrialUpload>> {
    paths
        .iter()
        .map(|p| {
            Ok(TrialUpload {
                name: file_name(p),
                bytes: std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?,
            })
        })
        .collect()
}

/// A request checked by the core's front door, on this machine's budget
/// (the reader's limits only); the reading warnings go to stderr. A file
/// that cannot be read is named even when it is the only one.
pub(crate) fn plan(request: FitRequest) -> Result<PlannedFit> {
    let only = match &request.source {
        FitSource::Recordings(u) if u.len() == 1 => Some(u[0].name.clone()),
        _ => None,
    };
    let planned = request.plan(&FitLimits::unbounded()).map_err(|e| match e {
        PlanError::Reading { trial, error } => anyhow::anyhow!(
            "{}: {}",
            trial.or(only).unwrap_or_default(),
            in_flag_words(&error.to_string())
        ),
        other => anyhow::Error::new(other),
    })?;
    let read = planned.summary.recording.iter().flat_map(|r| &r.warnings);
    for w in read.chain(planned.summary.warnings.iter().flatten()) {
        eprintln!("warning: {}", in_flag_words(w));
    }
    Ok(planned)
}

/// A path's file name (or the whole path when it has none).
pub(crate) fn file_name(path: &std::path::Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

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

fn run_serve(a: ServeArgs) -> Result<()> {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in log files.
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let workers = a
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if workers == 0 {
        bail!("--workers must be at least 1");
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    let keys = a
        .api_key_file
        .as_deref()
        .map(swayfit::api::ApiKeys::load)
        .transpose()?;
    let retention = a
        .retention_days
        .map(swayfit::jobs::RetentionPolicy::from_days)
        .transpose()
        .context("--retention-days")?;
    let database = swayfit::jobs::redact_database_url(&a.database_url);
    // Checked before anything starts: a bad origin is a start-up error, not a panic later.
    let cors_origins = a
        .cors_origin
        .iter()
        .map(|o| {
            swayfit::api::parse_cors_origin(o).map_err(|e| anyhow::anyhow!("--cors-origin: {e}"))
        })
        .collect::<Result<Vec<_>>>()?;
    for (flag, v) in [
        ("--header-read-timeout", a.header_read_timeout),
        ("--shutdown-grace", a.shutdown_grace),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            bail!("{flag} {v}: give seconds in (0, 3600]");
        }
    }
    rt.block_on(async move {
        match &keys {
            Some(k) => tracing::info!(labs = ?k.labs(), "API keys required"),
            None => tracing::warn!(
                "no --api-key-file: the service is open, anyone who reaches the port reads every fit"
            ),
        }
        if let Some(r) = &retention {
            tracing::info!(days = r.keep().as_secs_f64() / 86_400.0, "finished fits are deleted after their retention");
        }
        let cfg = swayfit::api::ServeConfig {
            database_url: a.database_url.clone(),
            workers,
            limits: swayfit::api::Limits {
                max_queue: a.max_queue,
                max_queue_per_lab: a.max_queue_per_lab,
                max_connections: a.max_connections as usize,
                header_read_timeout_s: a.header_read_timeout,
                shutdown_grace_s: a.shutdown_grace,
                lease_s: a.lease_seconds,
                ..swayfit::api::Limits::default()
            },
            access: swayfit::api::AccessControl {
                keys,
                public_metrics: a.public_metrics,
                metrics_labs: a.metrics_lab.clone(),
            },
            retention,
            cors_origins,
        };
        let (state, _dispatcher) = swayfit::api::start(&cfg)
            .await
            .with_context(|| format!("cannot open the database {database}"))?;
        reload_keys_on_hangup(Arc::clone(&state.access), a.api_key_file.clone())?;
        let listener = tokio::net::TcpListener::bind(&a.addr)
            .await
            .with_context(|| format!("cannot listen on {}", a.addr))?;
        let local = listener.local_addr()?;
        tracing::info!(addr = %local, workers, database = %database, "swayfit listening");
        // Scripts (and tests) read the bound address from stdout.
        println!("listening on http://{local}");
        swayfit::api::serve(listener, state, shutdown_signal()).await?;
        tracing::info!("stopped");
        Ok(())
    })
}

/// Re-reads the key file on SIGHUP (tokens added work at once, tokens
/// removed are refused); a file that does not read keeps the keys in force.
/// The handler is in place before the service listens, so a SIGHUP never
/// ends the process.
fn reload_keys_on_hangup(
    access: Arc<swayfit::api::LiveAccess>,
    key_file: Option<std::path::PathBuf>,
) -> Result<()> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut hangups = signal(SignalKind::hangup()).context("cannot handle SIGHUP")?;
        tokio::spawn(async move {
            while hangups.recv().await.is_some() {
                let Some(path) = &key_file else {
                    tracing::info!(
                        "SIGHUP: the service runs without --api-key-file; nothing to reload"
                    );
                    continue;
                };
                match swayfit::api::ApiKeys::load(path).map(|k| access.replace_keys(k)) {
                    Ok(swayfit::api::Reload::Replaced { labs }) => {
                        tracing::info!(?labs, "SIGHUP: API keys reloaded")
                    }
                    Ok(swayfit::api::Reload::Open) => {
                        tracing::warn!(
                            "SIGHUP: the service started open; restart it to require keys"
                        )
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "SIGHUP: API keys not reloaded; the previous keys stay in force")
                    }
                }
            }
        });
    }
    #[cfg(not(unix))]
    let _ = (access, key_file);
    Ok(())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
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
        assert_eq!(unset, ["fixed", "body"]);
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
