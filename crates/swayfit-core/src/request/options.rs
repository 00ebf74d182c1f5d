//! What a request says: how to read its recordings and who stood
//! ([`RecordingOptions`]), the subject's body ([`Subject`]) and the
//! all-optional fit options ([`FitOverrides`]), resolved once into the
//! engine's `FitOptions` against the request's [`FitLimits`].

use super::error::{PlanError, invalid_option};
use super::limits::{FitLimits, MAX_LABEL_CHARS};
use crate::fit::{Engine, FitOptions, Method, Objective, SpectralLikelihood};
use crate::measures::{
    DEFAULT_LAB_FILTER_ORDER, Detrend, LabFilter, LabFilterForm, MeasureError, MeasureName,
    Protocol, ProtocolInput, ProtocolKind,
};
use crate::model::{Body, ControlParams, ParamName, ParamOverrides};
use crate::norms::{ReferenceQuery, Sex, Surface, Vision};
use crate::recording::{
    Axis, MomentUnits, PlateAxes, ReadOptions, Recording, RecordingLimits, TimeUnits, Units,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The protocol a recording's measures are computed with when none is
/// asked: the whole record, as the literature's measures are.
pub const DEFAULT_MEASURES_PROTOCOL: ProtocolKind = ProtocolKind::FullRecord;

/// The protocol of a recording's fit when none is asked: segments of the
/// recording's length, so that the model's measures and the record's are
/// of one length (spec §7).
pub const DEFAULT_FIT_PROTOCOL: ProtocolKind = ProtocolKind::Matched;

/// How to read an uploaded recording (query parameters of a `text/csv`
/// upload, or the `options` part of a multipart upload).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema, utoipa::IntoParams))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!({"column": "COPx[cm]", "protocol": "full-record"})))]
#[cfg_attr(feature = "openapi", into_params(parameter_in = Query))]
pub struct RecordingOptions {
    /// AP column: header name or number from 1 (default: auto-detected).
    pub column: Option<String>,
    /// Units of the AP column when the header does not say.
    pub units: Option<Units>,
    /// Units of the time column when its name does not say (`s`, `ms`, `us`).
    pub time_units: Option<TimeUnits>,
    /// Sampling rate, Hz, when there is no time column.
    pub rate: Option<f64>,
    /// Interpolate gaps of up to 0.1 s (skipped samples, blank or NaN
    /// cells), said in the warnings; without it a gap is refused with where it is.
    pub fill_gaps: Option<bool>,
    /// Measurement protocol (default `full-record` for measures, `matched`
    /// for fits): a name, or in JSON options an object `{"name", "segment_s",
    /// "lowpass_hz", "sdf_short_s", "sdf_long_s"}` (a query string names it).
    #[cfg_attr(feature = "openapi", param(value_type = Option<ProtocolKind>))]
    pub protocol: Option<ProtocolInput>,
    /// `matched` segment length, s (default the recording's length).
    pub segment_s: Option<f64>,
    /// `matched` first-order low-pass, Hz.
    pub lowpass_hz: Option<f64>,
    /// What each segment has removed before it is measured: `mean` (the
    /// measures as the literature computes them, the default of measures)
    /// or `line` (the default of a recording's fit: the record as the
    /// spectral fit sees it, so a drift it leaves out is left out of the
    /// comparison too).
    pub detrend: Option<Detrend>,
    /// The axis to analyse: `ap` (default) or `ml` (the same model in the
    /// frontal plane, descriptive there); `column` then names its column.
    pub axis: Option<Axis>,
    /// Which of the plate's axes is AP: `x-ap` (default: AMTI, Kistler,
    /// BDS) or `y-ap` (Bertec); text COP columns, forces and moments and
    /// C3D plates alike. A file whose ML sways clearly more than its AP is
    /// warned about.
    pub axes: Option<PlateAxes>,
    /// Forces-and-moments files: the moments' unit (`Nm`, `Ncm`, `Nmm`)
    /// when neither their header nor a units row says (default N·m, assumed
    /// and said; a refusal names the unit implausible moments look like).
    pub moment_units: Option<MomentUnits>,
    /// Forces-and-moments files: how far below the plate's top surface the
    /// origin of its moments lies, mm (default 0: moments at the surface).
    pub plate_origin_z_mm: Option<f64>,
    /// Text exports of two plates side by side (`Fz1…`, `Fz2…`, a foot on
    /// each): the distance between their centres along ML, mm, plate 1 at
    /// the left (without it only their AP net COP is read).
    pub plate_spacing_mm: Option<f64>,
    /// A headerless file's column names in order, as the reader's own
    /// (`time,fx,fy,fz,mx,my,mz` for an AMTI NetForce/BioAnalysis export).
    pub columns: Option<Vec<String>>,
    /// Four-corner boards (Wii Balance Board: columns TL TR BL BR, TL/TR
    /// at the toes): the sensors' spacing, mm, left–right,front–back
    /// (default 433,238, the Wii board's).
    pub board_size_mm: Option<Vec<f64>>,
    /// Four-corner boards: seconds at the file's start with the board
    /// empty, whose mean per sensor is its tare (the window starts after them).
    pub board_tare_s: Option<f64>,
    /// Four-corner boards: the empty board's readings TL,TR,BL,BR (instead
    /// of board_tare_s).
    pub board_offsets: Option<Vec<f64>>,
    /// Four-corner boards: each sensor's gain TL,TR,BL,BR (a per-board
    /// linear calibration, Leach et al. 2014).
    pub board_gains: Option<Vec<f64>>,
    /// Start of the window of the file kept, s from its first sample
    /// (settling dropped), checked against its length before any other step.
    pub start_s: Option<f64>,
    /// End of the window kept, s from the first sample (default its end).
    pub end_s: Option<f64>,
    /// Split one file into trials on this column (name or number): each
    /// run of one label is a trial, named `file#1`, `file#2`…; with
    /// `split_threshold`, each rising crossing of a trigger channel starts one.
    pub split_on: Option<String>,
    /// The trigger level of `split_on`'s channel: a trial starts at each
    /// rising crossing and ends where it falls if it stayed up ≥ 10 s,
    /// else at the next crossing.
    pub split_threshold: Option<f64>,
    /// Forces-and-moments files split into trials: each trial's channels
    /// less their mean over this many seconds before it (the unloaded
    /// plate's offsets), s.
    pub split_baseline_s: Option<f64>,
    /// C3D files: the force platform to read, from 1, or 0 for the net
    /// COP of all (default: the one that carries the weight, or the net COP
    /// of those that share it).
    pub plate: Option<usize>,
    /// The subject's age, years: with `vision` and `surface`, the result is
    /// placed against people like them (percentiles, z-scores; docs/norms.md).
    pub age: Option<f64>,
    /// The subject's sex (`female`, `male`): a reference of one sex where
    /// its group is large enough.
    pub sex: Option<Sex>,
    /// Eyes `open` (default for the reference) or `closed`.
    pub vision: Option<Vision>,
    /// `firm` (default for the reference) or `foam`.
    pub surface: Option<Surface>,
}

impl RecordingOptions {
    /// Who stood and how, for the reference (empty when nothing was said).
    pub fn reference(&self) -> ReferenceQuery {
        ReferenceQuery {
            age: self.age,
            sex: self.sex,
            vision: self.vision,
            surface: self.surface,
        }
    }

    /// The reader's options under `limits`.
    pub fn read_options(&self, limits: RecordingLimits) -> ReadOptions {
        ReadOptions {
            column: self.column.clone(),
            units: self.units,
            rate_hz: self.rate,
            min_duration_s: None,
            time_units: self.time_units,
            limits,
            fill_gaps: self.fill_gaps.unwrap_or(false),
            axis: self.axis.unwrap_or_default(),
            axes: self.axes,
            plate_origin_z_mm: self.plate_origin_z_mm.unwrap_or(0.0),
            plate: self.plate,
            moment_units: self.moment_units,
            plate_spacing_mm: self.plate_spacing_mm,
            column_names: self.columns.clone(),
            board: crate::recording::BoardOptions {
                size_mm: self.board_size_mm.clone(),
                tare_s: self.board_tare_s,
                offsets: self.board_offsets.clone(),
                gains: self.board_gains.clone(),
            },
            segmenting: crate::recording::Segmenting {
                start_s: self.start_s,
                end_s: self.end_s,
                split_on: self.split_on.clone(),
                split_threshold: self.split_threshold,
                baseline_s: self.split_baseline_s,
            },
        }
    }

    /// The protocol recordings are measured with (`default` when none is
    /// asked): the object's settings, with `segment_s` and `lowpass_hz` also
    /// taken from beside it — a setting given in both places is refused.
    pub fn protocol(
        &self,
        default: ProtocolKind,
        recs: &[Recording],
    ) -> Result<Protocol, MeasureError> {
        let chosen = self
            .protocol
            .unwrap_or(ProtocolInput::Name(default))
            .resolve();
        let once = |name, in_protocol: Option<f64>, beside: Option<f64>| match (in_protocol, beside)
        {
            (Some(in_protocol), Some(beside)) if in_protocol != beside => {
                Err(MeasureError::SettingTwice {
                    name,
                    in_protocol,
                    beside,
                })
            }
            (a, b) => Ok(a.or(b)),
        };
        let segment_s = once("segment_s", chosen.segment_s, self.segment_s)?;
        let lowpass_hz = once("lowpass_hz", chosen.lowpass_hz, self.lowpass_hz)?;
        let detrend = match (chosen.detrend, self.detrend) {
            (Some(a), Some(b)) if a != b => {
                return Err(MeasureError::ChoiceTwice {
                    name: "detrend",
                    in_protocol: a.as_str(),
                    beside: b.as_str(),
                });
            }
            (a, b) => a.or(b),
        };
        Ok(Protocol {
            sdf_short_s: chosen.sdf_short_s,
            sdf_long_s: chosen.sdf_long_s,
            detrend,
            ..crate::recording::recording_protocol(chosen.name, segment_s, lowpass_hz, recs)
        })
    }
}

/// A subject's height and mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!({"height_m": 1.575, "mass_kg": 54.2})))]
pub struct Subject {
    /// Height, m (1.0–2.5).
    pub height_m: f64,
    /// Mass, kg (20–250).
    pub mass_kg: f64,
}

// The one type the JSON `options`, a CSV upload's query string and the
// command line's flags become; `FitOverrides::resolve` turns it into
// `FitOptions`, whose defaults are the one home of every default. (Plain
// comments: the doc comment is the OpenAPI schema's description.)
/// Fit options, mirroring `swayfit fit`'s flags; each one left out takes its default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(as = FitOptionsInput, example = json!({"free": ["kp", "kd", "delay", "kn"], "fixed": {"ki": 0.6}, "seed": 1,
    "duration_s": 800.0, "replicates": 1, "objective": "logratio"})))]
pub struct FitOverrides {
    /// Parameters to estimate (default kp, kd, delay, kn; and ki for a
    /// recording fitted by the debiased spectral likelihood).
    pub free: Option<Vec<ParamName>>,
    /// Values of fixed parameters (overrides `start`; must not be free).
    pub fixed: Option<BTreeMap<ParamName, f64>>,
    /// Start point (default center-normal).
    pub start: Option<ParamOverrides>,
    /// Noise seed shared by every evaluation (default 1, at most 2⁵³ − 1).
    pub seed: Option<u64>,
    /// Simulated duration per evaluation, s (default 800, at most 3600).
    pub duration_s: Option<f64>,
    /// Refits with independent seeds for uncertainty (default 1, at most 64).
    pub replicates: Option<usize>,
    /// logratio (default), relative or zscore.
    pub objective: Option<Objective>,
    /// Body parameters (default the paper's adult male); or give `subject`.
    pub body: Option<Body>,
    /// The subject's height and mass: the body is derived from anthropometric
    /// tables (Winter 2009). Not together with `body`.
    pub subject: Option<Subject>,
    /// Free text kept with the fit and shown in lists (at most 200 characters).
    pub label: Option<String>,
    /// Solve K_N in closed form (default true; logratio only).
    pub profile_kn: Option<bool>,
    /// Recording uploads: which measures to fit (default all 15).
    pub measures: Option<Vec<MeasureName>>,
    /// Evaluation budget (default 200 × free parameters, at most 20000).
    pub max_evaluations: Option<usize>,
    /// `spectral` (default for recordings: Whittle fit of the periodogram,
    /// Fisher 95 % intervals) or `measures` (match the 15 measures with
    /// simulations; the only method for reported measures).
    pub method: Option<Method>,
    /// Measures method: `analytic` (expected measures from the spectrum: no
    /// seed, deterministic, milliseconds; the default unless replicates > 1)
    /// or `simulation` (one simulation per evaluation with `seed`).
    pub engine: Option<Engine>,
    /// Spectral method: `debiased` (default: the exact expected periodogram
    /// on every line from 1/T, ki estimated) or `whittle` (S(f) on
    /// 0.05–5 Hz, ki held).
    pub likelihood: Option<SpectralLikelihood>,
    /// Band of the spectral fit, Hz, `[low, high]` (default [0, 5]: every
    /// line from 1/T for `debiased`; [0.05, 5] for `whittle`).
    pub band_hz: Option<[f64; 2]>,
    /// The low-pass the lab's software ran over the recording, Hz (the
    /// model's measures pass through it too; detected when not given).
    pub lab_lowpass_hz: Option<f64>,
    /// Butterworth order of `lab_lowpass_hz`, of one pass (default 4).
    pub lab_lowpass_order: Option<u32>,
    /// How the lab ran it: `causal` (one pass, the default) or `zero-lag`
    /// (forward–backward, `filtfilt`: the same order, the gain squared).
    pub lab_lowpass_form: Option<LabFilterForm>,
    /// Let the spectral fit free kpas or bpas (and ki with `whittle`),
    /// which spontaneous sway does not determine (default false: refused with 422).
    pub allow_unidentifiable: Option<bool>,
}

impl FitOverrides {
    /// The options these overrides give: each unset one from
    /// [`FitOptions::default`] (or the default for the method and
    /// likelihood), each set one checked against its range and `limits`.
    pub fn resolve(&self, has_trials: bool, limits: &FitLimits) -> Result<FitOptions, PlanError> {
        let defaults = FitOptions::default();
        let likelihood = self.likelihood.unwrap_or(defaults.likelihood);
        let method = self.method.unwrap_or(if has_trials {
            Method::Spectral
        } else {
            Method::Measures
        });
        let free = self
            .free
            .clone()
            .unwrap_or_else(|| FitOptions::default_free(method, likelihood));
        let body = self.body()?;
        let start = self.start_point(&free, &body)?;
        let (duration_s, replicates) = self.budget(limits, &defaults)?;
        self.check_label()?;
        Ok(FitOptions {
            free,
            start,
            body,
            duration_s,
            seed: self.seed.unwrap_or(defaults.seed),
            objective: self.objective.unwrap_or(defaults.objective),
            profile_kn: self.profile_kn.unwrap_or(defaults.profile_kn),
            replicates,
            max_evaluations: self.max_evaluations,
            method: self.method,
            engine: self.engine,
            band_hz: self.band_hz.unwrap_or_else(|| likelihood.default_band_hz()),
            likelihood,
            lab_filter: self.lab_filter()?,
            allow_unidentifiable: self
                .allow_unidentifiable
                .unwrap_or(defaults.allow_unidentifiable),
            ..defaults
        })
    }

    /// The body of `body` or `subject` (not both), else the default.
    pub fn body(&self) -> Result<Body, PlanError> {
        match (self.body, self.subject) {
            (Some(_), Some(_)) => Err(invalid_option(
                "subject",
                "options.subject and options.body both give the body; give one".into(),
            )),
            (Some(b), None) => Ok(b),
            (None, Some(s)) => Body::from_height_mass(s.height_m, s.mass_kg)
                .map_err(|e| invalid_option("subject", format!("options.{e}"))),
            (None, None) => Ok(Body::default()),
        }
    }

    /// The start point with the fixed values set: without an explicit
    /// start, the preset's gains scaled to the body.
    fn start_point(&self, free: &[ParamName], body: &Body) -> Result<ControlParams, PlanError> {
        let mut start = match &self.start {
            Some(s) => s.resolve(),
            None => ParamOverrides::default().resolve().scaled_to(body),
        };
        // A free τ₂ needs a positive start (the search moves its logarithm).
        if free.contains(&ParamName::Tau2) && start.tau2 <= 0.0 {
            start.tau2 = crate::model::TAU2_START_S;
        }
        for (k, v) in self.fixed.iter().flatten() {
            if free.contains(k) {
                return Err(invalid_option(
                    &format!("fixed.{k}"),
                    format!(
                        "options.fixed.{k}: {k} is also listed in options.free; a parameter is either free or fixed"
                    ),
                ));
            }
            start.set(*k, *v);
        }
        Ok(start)
    }

    /// Simulated duration and replicates within the budget, and the
    /// evaluation budget's range.
    fn budget(&self, limits: &FitLimits, defaults: &FitOptions) -> Result<(f64, usize), PlanError> {
        let duration_s = self.duration_s.unwrap_or(defaults.duration_s);
        if !(duration_s.is_finite() && duration_s <= limits.max_duration_s) {
            return Err(invalid_option(
                "duration_s",
                format!(
                    "options.duration_s: {duration_s} s is over the {} s a fit may simulate per evaluation",
                    limits.max_duration_s
                ),
            ));
        }
        if let Some(seed) = self.seed.filter(|&s| s > crate::model::MAX_SEED) {
            return Err(invalid_option(
                "seed",
                format!(
                    "options.seed: {seed} is outside 0–{} (the integers every JSON client carries exactly)",
                    crate::model::MAX_SEED
                ),
            ));
        }
        let replicates = self.replicates.unwrap_or(defaults.replicates);
        if replicates == 0 || replicates > limits.max_replicates {
            return Err(invalid_option(
                "replicates",
                format!(
                    "options.replicates: {replicates} is outside 1–{}",
                    limits.max_replicates
                ),
            ));
        }
        if let Some(m) = self.max_evaluations
            && (m == 0 || m > limits.max_evaluations)
        {
            return Err(invalid_option(
                "max_evaluations",
                format!(
                    "options.max_evaluations: {m} is outside 1–{}",
                    limits.max_evaluations
                ),
            ));
        }
        Ok((duration_s, replicates))
    }

    /// The lab's declared filter (the order alone is no filter).
    fn lab_filter(&self) -> Result<Option<LabFilter>, PlanError> {
        let Some(hz) = self.lab_lowpass_hz else {
            let alone = [
                ("lab_lowpass_order", self.lab_lowpass_order.is_some()),
                ("lab_lowpass_form", self.lab_lowpass_form.is_some()),
            ];
            return match alone.iter().find(|(_, given)| *given) {
                Some((name, _)) => Err(invalid_option(
                    name,
                    format!(
                        "options.{name}: give lab_lowpass_hz too (an order or a form alone is no filter)"
                    ),
                )),
                None => Ok(None),
            };
        };
        LabFilter::declared(
            hz,
            self.lab_lowpass_order.unwrap_or(DEFAULT_LAB_FILTER_ORDER),
            self.lab_lowpass_form.unwrap_or_default(),
        )
        .map(Some)
        .map_err(|e| invalid_option("lab_lowpass_hz", format!("options.{e}")))
    }

    /// A label both stores keep as given: printable, at most
    /// [`MAX_LABEL_CHARS`] characters (PostgreSQL refuses NUL).
    fn check_label(&self) -> Result<(), PlanError> {
        let Some(l) = &self.label else {
            return Ok(());
        };
        if l.chars().count() > MAX_LABEL_CHARS {
            return Err(invalid_option(
                "label",
                format!("options.label: at most {MAX_LABEL_CHARS} characters"),
            ));
        }
        if let Some((i, c)) = l.chars().enumerate().find(|(_, c)| c.is_control()) {
            return Err(invalid_option(
                "label",
                format!(
                    "options.label: character {} is a control character (U+{:04X}); use printable text",
                    i + 1,
                    c as u32
                ),
            ));
        }
        Ok(())
    }
}
