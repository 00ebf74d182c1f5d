//! `swayfit fit`: the flags of a fit, turned into the core's `FitRequest`.

use super::*;
use swayfit::request::{FlatOptions, RecordingOptions, split_flat_option};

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
    /// Protocol for --recording (default matched).
    #[arg(long)]
    pub protocol: Option<ProtocolKind>,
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
    #[arg(long, alias = "duration", default_value_t = FitOptions::default().duration_s)]
    pub duration_s: f64,
    /// Refits with independent seeds for uncertainty.
    #[arg(long, default_value_t = 1)]
    pub replicates: usize,
    /// Threads for replicates (default: the number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Objective: logratio, relative or zscore.
    #[arg(long, default_value = "logratio")]
    pub objective: Objective,
    /// Search K_N like the others instead of solving it in closed form
    /// (option profile_kn=false).
    #[arg(long, alias = "no-kn-profile")]
    pub no_profile_kn: bool,
    /// Evaluation budget (default 200 × free parameters).
    #[arg(long)]
    pub max_evaluations: Option<usize>,
    /// Also write the report as a self-contained HTML page here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// A label for the report's title.
    #[arg(long)]
    pub label: Option<String>,
    #[command(flatten)]
    pub options: OptionArgs,
}

/// `-o NAME=VALUE`: any reading or fit option by its JSON name (the query
/// string's spelling of `POST /v1/fits`), over the flags.
#[derive(Debug, Args, Clone, Default)]
pub struct OptionArgs {
    /// Any reading or fit option by its JSON name, e.g. -o lab_lowpass_order=8
    /// or -o band_hz=0.1,4 (repeatable; over the flags; names in
    /// `POST /v1/fits` of the API document).
    #[arg(short = 'o', long = "option", value_name = "NAME=VALUE", value_parser = parse_option)]
    pub option: Vec<(String, String)>,
}

fn parse_option(s: &str) -> Result<(String, String), String> {
    split_flat_option(s).map(|(n, v)| (n.to_string(), v.to_string()))
}

impl OptionArgs {
    /// `reading` and `fit` with these options over them.
    pub fn over(
        &self,
        reading: RecordingOptions,
        fit: FitOverrides,
    ) -> Result<(RecordingOptions, FitOverrides)> {
        if self.option.is_empty() {
            return Ok((reading, fit));
        }
        let pairs = self.option.iter().map(|(n, v)| (n.as_str(), v.as_str()));
        let o = FlatOptions::parse(pairs)
            .and_then(|o| o.over(&reading, &fit))
            .map_err(|e| anyhow::anyhow!("-o {e}"))?;
        Ok((o.reading, o.fit))
    }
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
    #[arg(long, alias = "band", value_parser = parse_band_hz)]
    pub band_hz: Option<[f64; 2]>,
    /// The low-pass the lab's software ran over the recording, Hz (the
    /// model's measures pass through it too; detected when not given).
    #[arg(long)]
    pub lab_lowpass_hz: Option<f64>,
    /// Butterworth order of --lab-lowpass-hz, of one pass.
    #[arg(long, default_value_t = swayfit::measures::DEFAULT_LAB_FILTER_ORDER, requires = "lab_lowpass_hz")]
    pub lab_lowpass_order: u32,
    /// How the lab ran it: causal (one pass, the default) or zero-lag
    /// (forward–backward, filtfilt: the same order, the power gain squared).
    #[arg(long, value_name = "FORM", requires = "lab_lowpass_hz")]
    pub lab_lowpass_form: Option<swayfit::measures::LabFilterForm>,
}

impl SpectralArgs {
    /// These flags as fit overrides (the order only with a frequency).
    pub fn overrides(&self) -> FitOverrides {
        FitOverrides {
            likelihood: Some(self.likelihood),
            band_hz: self.band_hz,
            lab_lowpass_hz: self.lab_lowpass_hz,
            lab_lowpass_order: self.lab_lowpass_hz.map(|_| self.lab_lowpass_order),
            lab_lowpass_form: self.lab_lowpass_form,
            ..FitOverrides::default()
        }
    }
}

/// The subject whose body the model takes.
#[derive(Debug, Args, Clone, Copy)]
pub struct SubjectArgs {
    /// The subject's height, m (with --mass-kg: the body from anthropometric tables).
    #[arg(long, alias = "height", requires = "mass_kg")]
    pub height_m: Option<f64>,
    /// The subject's mass, kg.
    #[arg(long, alias = "mass", requires = "height_m")]
    pub mass_kg: Option<f64>,
}

impl SubjectArgs {
    /// The body: from height and mass when given, else the paper's adult.
    pub fn body(&self) -> Result<Body> {
        Ok(match (self.height_m, self.mass_kg) {
            (Some(h), Some(m)) => Body::from_height_mass(h, m)?,
            _ => Body::default(),
        })
    }

    /// The subject, when both height and mass are given.
    pub fn subject(&self) -> Option<Subject> {
        self.height_m
            .zip(self.mass_kg)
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
    /// The noise torque's second time constant τ₂, s (0: the paper's single pole).
    #[arg(long)]
    pub tau2: Option<f64>,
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
            tau2: self.tau2,
        }
    }
}

impl FitArgs {
    /// The flags as the core's fit overrides.
    pub(super) fn overrides(&self) -> FitOverrides {
        let start = self.start.overrides();
        FitOverrides {
            free: self.free.clone(),
            start: (start != ParamOverrides::default()).then_some(start),
            seed: Some(self.seed),
            duration_s: Some(self.duration_s),
            replicates: Some(self.replicates),
            objective: Some(self.objective),
            subject: self.subject.subject(),
            label: self.label.clone(),
            profile_kn: Some(!self.no_profile_kn),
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
        let (reading, overrides) = self.options.over(
            self.recording_args
                .options(self.protocol, self.segment_s, self.lowpass_hz),
            self.overrides(),
        )?;
        Ok(FitRequest {
            source,
            reading,
            overrides,
        })
    }
}

pub(super) fn run_fit_command(a: FitArgs) -> Result<()> {
    let planned = plan(a.request()?, &|w| eprintln!("warning: {w}"))?;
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
            trials: planned.plan.trials(),
            label: a.label.as_deref(),
            created_at: None,
            subject: a.subject.height_m.zip(a.subject.mass_kg),
            recording: planned.summary.recording.as_ref(),
            person: planned.summary.person.as_ref(),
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
/// (the reader's limits only); each reading warning, in flag words, goes to
/// `warn`. A file that cannot be read is named even when it is the only one.
pub(crate) fn plan(request: FitRequest, warn: &dyn Fn(&str)) -> Result<PlannedFit> {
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
    for w in planned.summary.reading_warnings() {
        warn(&in_flag_words(w));
    }
    Ok(planned)
}
