//! `swayfit._swayfit`: swayfit's scientific core for Python. Each function
//! takes what the command line's flags and the service's options carry (the
//! flat `name=value` options of `fit::FlatOptions`, the recordings' bytes)
//! and answers the same JSON the command line prints, so the Python package
//! (`swayfit/__init__.py`) and `swayfit` agree exactly. The GIL is released
//! while reading, measuring and fitting; `batch` fits its files in parallel.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;
use swayfit_core::fit::{CancelToken, FitError, Target};
use swayfit_core::measures::{MeasureError, Protocol, ProtocolKind};
use swayfit_core::model::{Body, ModelError, ParamOverrides, SimConfig, simulate};
use swayfit_core::recording::{Recording, RecordingError, RecordingLimits, read_recording_bytes};
use swayfit_core::report::{
    ColumnKind, columns, comparison_csv, effects_csv, measures_document, render_comparison, to_csv,
};
use swayfit_core::request::error::{Refusal, refusal};
use swayfit_core::request::{
    BatchError, BatchRequest, CompareError, CompareRequest, FitLimits, FitOverrides, FitRequest,
    FitSource, FlatOptions, GroupRequest, MeasuresRequest, PlanError, RecordingOptions, Shard,
    TrialUpload, run_batch, run_compare, run_group,
};
use swayfit_core::spectral::{ExpectedError, expected_measures};

create_exception!(
    _swayfit,
    SwayfitError,
    PyException,
    "A refusal of swayfit's: `code` (as the service's problem type names it), `detail`, and `line`, `column`, `field` where they apply."
);

/// A refusal, built without the GIL and raised with it.
struct Problem {
    code: String,
    detail: String,
    line: Option<usize>,
    column: Option<usize>,
    field: Option<String>,
}

impl Problem {
    /// A refusal the core's table does not hold as an error (a failure of
    /// this package's own, as its table names it).
    fn of(refusal: Refusal, detail: impl Into<String>) -> Problem {
        Problem {
            code: refusal.code.to_string(),
            detail: detail.into(),
            line: None,
            column: None,
            field: None,
        }
    }

    fn raise(self, py: Python<'_>) -> PyErr {
        let err = SwayfitError::new_err(self.detail.clone());
        let v = err.value(py);
        let set = || -> PyResult<()> {
            v.setattr("code", self.code)?;
            v.setattr("detail", self.detail)?;
            v.setattr("line", self.line)?;
            v.setattr("column", self.column)?;
            v.setattr("field", self.field)?;
            Ok(())
        };
        match set() {
            Ok(()) => err,
            Err(e) => e,
        }
    }
}

/// Every refusal of the core's, as its one table (`request::error`) says it.
impl From<PlanError> for Problem {
    fn from(e: PlanError) -> Problem {
        let (line, column) = e.location();
        Problem {
            code: e.code().to_string(),
            field: e.field(),
            detail: e.to_string(),
            line,
            column,
        }
    }
}

/// The core's errors reach Python through the request's table.
macro_rules! through_the_table {
    ($($t:ty),*) => {$(
        impl From<$t> for Problem {
            fn from(e: $t) -> Problem {
                PlanError::from(e).into()
            }
        }
    )*};
}
through_the_table!(
    RecordingError,
    MeasureError,
    FitError,
    ModelError,
    ExpectedError,
    BatchError,
    CompareError
);

/// Options' objects that are not the JSON `FitOverrides` reads.
impl From<serde_json::Error> for Problem {
    fn from(e: serde_json::Error) -> Problem {
        PlanError::Unreadable {
            field: "options",
            detail: e.to_string(),
        }
        .into()
    }
}

type Answer<T> = Result<T, Problem>;

/// Runs `f` without the GIL and raises its refusal with it.
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> Answer<T> + Send) -> PyResult<T> {
    py.detach(f).map_err(|p| p.raise(py))
}

/// The flat options (`name=value`, as the query string and `-o` spell
/// them) and the options that are objects (`start`, `fixed`, `body`:
/// FitOverrides' JSON), into the core's reading and fit options.
fn options(
    pairs: &[(String, String)],
    objects: Option<&str>,
) -> Answer<(RecordingOptions, FitOverrides)> {
    let flat =
        FlatOptions::parse(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str()))).map_err(|e| {
            Problem::from(PlanError::Option {
                field: e.name.clone(),
                detail: e.to_string(),
            })
        })?;
    let mut fit = flat.fit;
    if let Some(text) = objects {
        let o: FitOverrides = serde_json::from_str(text)?;
        fit.start = o.start.or(fit.start);
        fit.fixed = o.fixed.or(fit.fixed);
        fit.body = o.body.or(fit.body);
    }
    Ok((flat.reading, fit))
}

fn json(v: &impl serde::Serialize) -> Answer<String> {
    Ok(serde_json::to_string(v)?)
}

/// A recording's bytes read: what was read (JSON, as `swayfit measures`
/// prints it under "recording") and the COP of the axis, mm at 100 Hz.
#[pyfunction]
#[pyo3(signature = (data, options))]
fn read<'py>(
    py: Python<'py>,
    data: Vec<u8>,
    options: Vec<(String, String)>,
) -> PyResult<(String, Bound<'py, PyArray1<f64>>)> {
    let (text, cop) = detached(py, || {
        let rec = read_one(&data, &options)?;
        Ok((json(&rec)?, rec.cop_mm.clone()))
    })?;
    Ok((text, PyArray1::from_vec(py, cop)))
}

fn read_one(data: &[u8], pairs: &[(String, String)]) -> Answer<Recording> {
    let (reading, _) = options(pairs, None)?;
    reading.reference().check().map_err(|d| {
        Problem::from(PlanError::Option {
            field: "age".into(),
            detail: d,
        })
    })?;
    Ok(read_recording_bytes(
        data,
        &reading.read_options(RecordingLimits::default()),
    )?)
}

/// The 15 measures of one recording, as `swayfit measures` prints them
/// (protocol `full-record` unless the options say), with the recording and
/// its standing against the norms when age is given.
#[pyfunction]
fn measures(py: Python<'_>, data: Vec<u8>, options: Vec<(String, String)>) -> PyResult<String> {
    detached(py, || {
        let (reading, _) = self::options(&options, None)?;
        let request = MeasuresRequest {
            uploads: vec![TrialUpload {
                name: "recording".into(),
                bytes: data,
            }],
            reading,
        };
        let t = request.measure(&FitLimits::unbounded())?.single()?;
        json(&measures_document(
            &t.report,
            Some(&t.recording),
            t.standing.as_ref(),
        )?)
    })
}

/// A fit of recordings (trials of one condition, fitted jointly), as
/// `swayfit fit` prints it, and the reading's warnings.
#[pyfunction]
#[pyo3(signature = (uploads, options, objects=None, threads=1))]
fn fit(
    py: Python<'_>,
    uploads: Vec<(String, Vec<u8>)>,
    options: Vec<(String, String)>,
    objects: Option<String>,
    threads: usize,
) -> PyResult<(String, Vec<String>)> {
    detached(py, || {
        let (reading, overrides) = self::options(&options, objects.as_deref())?;
        let uploads = uploads
            .into_iter()
            .map(|(name, bytes)| TrialUpload { name, bytes })
            .collect();
        run_request(
            FitRequest {
                source: FitSource::Recordings(uploads),
                reading,
                overrides,
            },
            threads,
        )
    })
}

/// A fit of reported measures (`target`: the JSON the service takes).
#[pyfunction]
#[pyo3(signature = (target, options, objects=None, threads=1))]
fn fit_measures(
    py: Python<'_>,
    target: String,
    options: Vec<(String, String)>,
    objects: Option<String>,
    threads: usize,
) -> PyResult<(String, Vec<String>)> {
    detached(py, || {
        let (reading, overrides) = self::options(&options, objects.as_deref())?;
        let target: Target = serde_json::from_str(&target).map_err(|e| {
            Problem::from(PlanError::Unreadable {
                field: "target",
                detail: e.to_string(),
            })
        })?;
        run_request(
            FitRequest {
                source: FitSource::Measures(target),
                reading,
                overrides,
            },
            threads,
        )
    })
}

fn run_request(request: FitRequest, threads: usize) -> Answer<(String, Vec<String>)> {
    let planned = request.plan(&FitLimits::unbounded())?;
    let warnings = planned.summary.reading_warnings().cloned().collect();
    let report = planned
        .plan
        .run(threads.max(1), &|_| {}, &CancelToken::new())?;
    Ok((json(&report)?, warnings))
}

/// The model's expected measures for a parameter set (`params`: a preset
/// and parameters, the service's JSON), as `swayfit expected` prints them.
#[pyfunction]
#[pyo3(signature = (params, duration_s, protocol, segment_s=None, lowpass_hz=None, height_m=None, mass_kg=None))]
#[allow(clippy::too_many_arguments)]
fn expected(
    py: Python<'_>,
    params: String,
    duration_s: f64,
    protocol: String,
    segment_s: Option<f64>,
    lowpass_hz: Option<f64>,
    height_m: Option<f64>,
    mass_kg: Option<f64>,
) -> PyResult<String> {
    detached(py, || {
        let p: ParamOverrides = serde_json::from_str(&params)?;
        let kind: ProtocolKind = serde_json::from_value(serde_json::Value::String(protocol))?;
        let protocol = Protocol {
            segment_s,
            lowpass_hz,
            ..Protocol::new(kind)
        };
        let body = body(height_m, mass_kg)?;
        let report = expected_measures(&p.resolve(), &body, &protocol, duration_s)?;
        json(&measures_document(&report, None, None)?)
    })
}

fn body(height_m: Option<f64>, mass_kg: Option<f64>) -> Answer<Body> {
    Ok(match (height_m, mass_kg) {
        (Some(h), Some(m)) => Body::from_height_mass(h, m)?,
        (None, None) => Body::default(),
        _ => {
            return Err(PlanError::Option {
                field: "subject".into(),
                detail: "give both height_m and mass_kg for the subject's body, or neither for the default".into(),
            }
            .into());
        }
    })
}

/// A simulated trace: time (s), COP and COM (mm) at 100 Hz, and when the
/// model fell (none when it stood), as `swayfit simulate` writes it.
type Trace<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Option<f64>,
);

#[pyfunction]
#[pyo3(signature = (params, duration_s, seed))]
fn simulate_trace<'py>(
    py: Python<'py>,
    params: String,
    duration_s: f64,
    seed: u64,
) -> PyResult<Trace<'py>> {
    let sim = detached(py, || {
        let p: ParamOverrides = serde_json::from_str(&params)?;
        let cfg = SimConfig {
            duration_s,
            seed,
            ..SimConfig::default()
        };
        Ok(simulate(&p.resolve(), &Body::default(), &cfg)?)
    })?;
    let time: Vec<f64> = (0..sim.cop_ap_mm.len())
        .map(|i| i as f64 / sim.rate_hz)
        .collect();
    Ok((
        PyArray1::from_vec(py, time),
        PyArray1::from_vec(py, sim.cop_ap_mm),
        PyArray1::from_vec(py, sim.com_ap_mm),
        sim.fell_at_s,
    ))
}

/// NumPy samples as the text a lab exports (`time_s,cop_ap_mm[,cop_ml_mm]`,
/// shortest round-trip decimals), so arrays pass through the same reader,
/// checks and resampling as files.
#[pyfunction]
#[pyo3(signature = (cop_mm, rate_hz, ml_mm=None))]
fn samples_text(
    cop_mm: PyReadonlyArray1<'_, f64>,
    rate_hz: f64,
    ml_mm: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<Vec<u8>> {
    let ap = cop_mm.as_slice()?;
    let ml = match &ml_mm {
        Some(m) => Some(m.as_slice()?),
        None => None,
    };
    let mut out = String::with_capacity(ap.len() * 24);
    out.push_str(if ml.is_some() {
        "time_s,cop_ap_mm,cop_ml_mm\n"
    } else {
        "time_s,cop_ap_mm\n"
    });
    for (i, x) in ap.iter().enumerate() {
        let t = i as f64 / rate_hz;
        match ml.and_then(|m| m.get(i)) {
            Some(y) => out.push_str(&format!("{t},{x},{y}\n")),
            None => out.push_str(&format!("{t},{x}\n")),
        }
    }
    Ok(out.into_bytes())
}

/// The warnings of a batch's threads, collected for Python.
#[derive(Default)]
struct Warnings(Mutex<Vec<String>>);

impl Warnings {
    fn push(&self, w: &str) {
        if let Ok(mut all) = self.0.lock() {
            all.push(w.to_string());
        }
    }

    fn into_vec(self) -> Vec<String> {
        self.0.into_inner().unwrap_or_default()
    }
}

/// `swayfit batch`: every file of the folders (and sub-folders) and the
/// files given, each fitted on its own on `jobs` threads; the table as CSV
/// text (the CLI's columns) and the per-file warnings.
#[pyfunction]
#[pyo3(signature = (paths, options, objects=None, subjects=None, label=None, jobs=1, shard=None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `swayfit.batch`
fn batch(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    options: Vec<(String, String)>,
    objects: Option<String>,
    subjects: Option<PathBuf>,
    label: Option<String>,
    jobs: usize,
    shard: Option<String>,
) -> PyResult<(String, Vec<String>)> {
    detached(py, || {
        let (reading, overrides) = self::options(&options, objects.as_deref())?;
        let shard = shard
            .map(|s| s.parse::<Shard>())
            .transpose()
            .map_err(|e| Problem::of(refusal::INVALID_OPTIONS, e.to_string()))?;
        let request = BatchRequest {
            inputs: paths,
            subjects,
            reading,
            overrides,
            jobs,
            shard,
        };
        let warnings = Warnings::default();
        let warn = |w: &str| warnings.push(w);
        let files = request.files()?;
        let outcomes = run_batch(&request, &files, &warn, &|_| {})?;
        let table: Vec<_> = outcomes.iter().map(|o| o.row(label.as_deref())).collect();
        let csv = to_csv(&table).map_err(|e| Problem::of(refusal::INTERNAL, e.to_string()))?;
        Ok((csv, warnings.into_vec()))
    })
}

/// `swayfit compare`: two visits' folders or files, each fitted as a batch
/// under the same options and compared; (JSON, CSV, the page, warnings).
#[pyfunction]
#[pyo3(signature = (first, second, options, objects=None, subjects=None, first_label=None, second_label=None, jobs=1))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `swayfit.compare`
fn compare(
    py: Python<'_>,
    first: Vec<PathBuf>,
    second: Vec<PathBuf>,
    options: Vec<(String, String)>,
    objects: Option<String>,
    subjects: Option<PathBuf>,
    first_label: Option<String>,
    second_label: Option<String>,
    jobs: usize,
) -> PyResult<(String, String, String, Vec<String>)> {
    detached(py, || {
        let (reading, overrides) = self::options(&options, objects.as_deref())?;
        let request = CompareRequest {
            first,
            first_label,
            second,
            second_label,
            subjects,
            reading,
            overrides,
            jobs,
        };
        let warnings = Warnings::default();
        let warn = |w: &str| warnings.push(w);
        let c = run_compare(&request, &warn, &|_| {})?;
        let internal = |e: String| Problem::of(refusal::INTERNAL, e);
        let json = serde_json::to_string(&c).map_err(|e| internal(e.to_string()))?;
        let csv = comparison_csv(&c).map_err(|e| internal(e.to_string()))?;
        let page = render_comparison(&c, None).map_err(|e| internal(e.to_string()))?;
        Ok((json, csv, page, warnings.into_vec()))
    })
}

/// `swayfit group`: a study's folders fitted with its subjects table and
/// the effects asked for estimated; (JSON, CSV, warnings).
#[pyfunction]
#[pyo3(signature = (paths, options, subjects, effects, covariates, objects=None, jobs=1))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `swayfit.group`
fn group(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    options: Vec<(String, String)>,
    subjects: PathBuf,
    effects: Vec<String>,
    covariates: Vec<String>,
    objects: Option<String>,
    jobs: usize,
) -> PyResult<(String, String, Vec<String>)> {
    detached(py, || {
        let (reading, overrides) = self::options(&options, objects.as_deref())?;
        let named = |field: &'static str, detail: String| PlanError::Option {
            field: field.into(),
            detail,
        };
        let request = GroupRequest {
            inputs: paths,
            subjects: Some(subjects),
            effects: effects
                .iter()
                .map(|e| e.parse().map_err(|d| named("effect", d)))
                .collect::<Result<_, _>>()?,
            covariates: covariates
                .iter()
                .map(|c| c.parse().map_err(|d| named("covariate", d)))
                .collect::<Result<_, _>>()?,
            reading,
            overrides,
            jobs,
        };
        let warnings = Warnings::default();
        let warn = |w: &str| warnings.push(w);
        let g = run_group(&request, &warn, &|_| {})?;
        let internal = |e: String| Problem::of(refusal::INTERNAL, e);
        let json = serde_json::to_string(&g).map_err(|e| internal(e.to_string()))?;
        let csv = effects_csv(&g).map_err(|e| internal(e.to_string()))?;
        Ok((json, csv, warnings.into_vec()))
    })
}

/// The batch table's columns: (name, "text" or "number", unit or None), so
/// that its DataFrame is typed as the command line's Parquet file is.
#[pyfunction]
fn table_columns() -> Vec<(String, &'static str, Option<&'static str>)> {
    columns()
        .into_iter()
        .map(|c| {
            let kind = match c.kind {
                ColumnKind::Text => "text",
                ColumnKind::Number => "number",
            };
            (c.name, kind, c.unit)
        })
        .collect()
}

/// The names of every flat option (the keyword arguments `fit` takes).
#[pyfunction]
fn option_names() -> Vec<&'static str> {
    FlatOptions::names()
}

#[pymodule]
fn _swayfit(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SwayfitError", m.py().get_type::<SwayfitError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(table_columns, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(group, m)?)?;
    m.add_function(wrap_pyfunction!(measures, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit_measures, m)?)?;
    m.add_function(wrap_pyfunction!(expected, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_trace, m)?)?;
    m.add_function(wrap_pyfunction!(samples_text, m)?)?;
    m.add_function(wrap_pyfunction!(batch, m)?)?;
    m.add_function(wrap_pyfunction!(option_names, m)?)?;
    Ok(())
}
