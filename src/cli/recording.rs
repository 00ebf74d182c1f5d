//! `swayfit measures` and how a recording file is read.

use super::*;
use swayfit::norms::{Sex, Standing, Surface, Vision};
use swayfit::recording::Axis;
use swayfit::request::MeasuresRequest;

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
    /// The axis to analyse: ap (default) or ml; --column then names its column.
    #[arg(long)]
    pub axis: Option<Axis>,
    /// Which of the plate's axes is AP: x-ap (default: AMTI, Kistler, BDS)
    /// or y-ap (Bertec).
    #[arg(long)]
    pub axes: Option<swayfit::recording::PlateAxes>,
    /// Removed from each segment before it is measured: mean (the
    /// literature's measures; default of `measures`) or line (default of a
    /// fit's comparison: the record as the spectral fit sees it).
    #[arg(long)]
    pub detrend: Option<swayfit::measures::Detrend>,
    /// Forces-and-moments files: the moments' unit (Nm, Ncm or Nmm) when
    /// neither their header nor a units row says (default N·m, assumed).
    #[arg(long)]
    pub moment_units: Option<swayfit::recording::MomentUnits>,
    /// Forces-and-moments files: how far below the plate's surface the origin
    /// of its moments lies, mm (default 0).
    #[arg(long)]
    pub plate_origin_z_mm: Option<f64>,
    /// C3D files: the force platform to read, from 1, or 0 for the net COP of
    /// all (default: the one that carries the weight, or the net COP of those
    /// that share it).
    #[arg(long)]
    pub plate: Option<usize>,
    /// Text exports of two plates side by side (Fz1…, Fz2…): the distance
    /// between their centres along ML, mm, plate 1 at the left.
    #[arg(long)]
    pub plate_spacing_mm: Option<f64>,
    /// A headerless file's column names in order, as the reader's own,
    /// e.g. time,fx,fy,fz,mx,my,mz (AMTI NetForce/BioAnalysis).
    #[arg(long, value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Four-corner boards (Wii: TL TR BL BR): sensor spacing, mm,
    /// left-right,front-back (default 433,238).
    #[arg(long, value_delimiter = ',')]
    pub board_size_mm: Option<Vec<f64>>,
    /// Four-corner boards: seconds at the start with the board empty (its tare).
    #[arg(long)]
    pub board_tare_s: Option<f64>,
    /// Four-corner boards: the empty board's readings TL,TR,BL,BR.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub board_offsets: Option<Vec<f64>>,
    /// Four-corner boards: each sensor's gain TL,TR,BL,BR.
    #[arg(long, value_delimiter = ',')]
    pub board_gains: Option<Vec<f64>>,
    /// Keep the file from this time on, s from its first sample (settling dropped).
    #[arg(long)]
    pub start_s: Option<f64>,
    /// Keep the file up to this time, s from its first sample.
    #[arg(long)]
    pub end_s: Option<f64>,
    /// Split the file into trials on this column: each run of one label is
    /// a trial (`file#1`, `file#2`…), or with --split-threshold each rising
    /// crossing of a trigger channel starts one.
    #[arg(long)]
    pub split_on: Option<String>,
    /// The trigger level of --split-on's channel.
    #[arg(long)]
    pub split_threshold: Option<f64>,
    /// Forces-and-moments files split into trials: each trial's channels
    /// less their mean over this many seconds before it, s.
    #[arg(long)]
    pub split_baseline_s: Option<f64>,
    /// Who stood and how: the result is placed against people like them.
    #[command(flatten)]
    pub reference: ReferenceArgs,
}

/// The person and condition a result is placed against the norms with
/// (docs/norms.md); none given: no percentiles.
#[derive(Debug, Args, Clone, Default)]
pub struct ReferenceArgs {
    /// The subject's age, years.
    #[arg(long, value_name = "YEARS")]
    pub age: Option<f64>,
    /// female or male (a reference of one sex where its group is large enough).
    #[arg(long)]
    pub sex: Option<Sex>,
    /// Eyes open or closed.
    #[arg(long)]
    pub vision: Option<Vision>,
    /// firm or foam.
    #[arg(long)]
    pub surface: Option<Surface>,
}

impl RecordingArgs {
    /// These flags, and the protocol's, as the core's reading options.
    pub fn options(
        &self,
        protocol: Option<ProtocolKind>,
        segment_s: Option<f64>,
        lowpass_hz: Option<f64>,
    ) -> RecordingOptions {
        RecordingOptions {
            column: self.column.clone(),
            units: self.units,
            time_units: self.time_units,
            rate: self.rate,
            fill_gaps: Some(self.fill_gaps),
            protocol: protocol.map(Into::into),
            segment_s,
            lowpass_hz,
            detrend: self.detrend,
            axis: self.axis,
            axes: self.axes,
            moment_units: self.moment_units,
            plate_origin_z_mm: self.plate_origin_z_mm,
            plate: self.plate,
            plate_spacing_mm: self.plate_spacing_mm,
            columns: self.columns.clone(),
            board_size_mm: self.board_size_mm.clone(),
            board_tare_s: self.board_tare_s,
            board_offsets: self.board_offsets.clone(),
            board_gains: self.board_gains.clone(),
            start_s: self.start_s,
            end_s: self.end_s,
            split_on: self.split_on.clone(),
            split_threshold: self.split_threshold,
            split_baseline_s: self.split_baseline_s,
            age: self.reference.age,
            sex: self.reference.sex,
            vision: self.reference.vision,
            surface: self.reference.surface,
        }
    }
}

#[derive(Debug, Args)]
pub struct MeasuresArgs {
    /// Recording file (CSV/TSV text).
    pub file: PathBuf,
    #[command(flatten)]
    pub recording: RecordingArgs,
    /// Measurement protocol (default full-record).
    #[arg(long)]
    pub protocol: Option<ProtocolKind>,
    /// Segment length, s (matched only; default the recording's length).
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Optional first-order low-pass, Hz (matched only).
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
    #[command(flatten)]
    pub options: super::fit::OptionArgs,
}

/// The measures of each trial of a file (one document; an array of them,
/// each with its trial's name, when the file is split into several).
pub(super) fn run_measures(a: MeasuresArgs) -> Result<()> {
    let flags = a.recording.options(a.protocol, a.segment_s, a.lowpass_hz);
    let (opts, fit) = a.options.over(flags, FitOverrides::default())?;
    if fit != FitOverrides::default() {
        anyhow::bail!("-o: measures take only reading options (a fit option was given)");
    }
    let upload = TrialUpload {
        name: file_name(&a.file),
        bytes: std::fs::read(&a.file)
            .with_context(|| format!("cannot read {}", a.file.display()))?,
    };
    let request = MeasuresRequest {
        uploads: vec![upload],
        reading: opts,
    };
    let answer = request
        .measure(&FitLimits::unbounded())
        .map_err(|e| match e {
            PlanError::Reading { error, .. } => anyhow::anyhow!(
                "{}: {}",
                a.file.display(),
                in_flag_words(&error.to_string())
            ),
            other => anyhow::Error::new(other),
        })?;
    for w in &answer.summary.warnings {
        eprintln!("warning: {}", in_flag_words(w));
    }
    let several = answer.trials.len() > 1;
    let mut documents = Vec::with_capacity(answer.trials.len());
    for t in &answer.trials {
        let mut doc =
            swayfit::report::measures_document(&t.report, Some(&t.recording), t.standing.as_ref())?;
        if several {
            doc["trial"] = serde_json::Value::String(t.name.clone());
        }
        documents.push(doc);
    }
    match documents.len() {
        1 => print_json(&documents[0]),
        _ => print_json(&documents),
    }
}

/// What `measures` and `expected` print: the core's measures document.
pub(super) fn print_measures(
    report: &swayfit::measures::MeasureReport,
    recording: Option<&Recording>,
    norms: Option<&Standing>,
) -> Result<()> {
    print_json(&swayfit::report::measures_document(
        report, recording, norms,
    )?)
}
