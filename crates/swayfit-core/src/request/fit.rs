//! The fit door: one way in for the service, the command line and
//! `batch`. A [`FitRequest`] — all-optional [`FitOverrides`] (the JSON
//! `options`, a CSV upload's query string and the command line's flags all
//! become one), the trials' bytes and how to read them, or reported
//! measures — is checked once, against [`FitLimits`], into a [`FitPlan`]
//! `{target, trials, options}` with the reading warnings and a typed
//! [`FitSummary`]. The plan is what a queued fit stores and what runs.

use super::error::{PlanError, invalid_option};
use super::limits::FitLimits;
use super::options::{DEFAULT_FIT_PROTOCOL, FitOverrides, RecordingOptions, Subject};
use super::trials::{TrialUpload, TrialsRead, read_trials};
use crate::fit::{
    CancelToken, CheckedFit, Engine, FitError, FitOptions, FitReport, Method, Objective, Progress,
    SpectralLikelihood, Target, Trial, run_fit,
};
use crate::measures::{
    Detrend, LabFilter, MeasureName, PlanarMeasures, ProtocolKind, compute_measures_trials,
};
use crate::model::{Body, ParamName};
use crate::norms::{FitResult, NormsTable, Placeable, ReferenceQuery, Standing};
use crate::recording::{Recording, RecordingSummary};
use serde::{Deserialize, Serialize};

/// What a fit is of.
#[derive(Debug, Clone, PartialEq)]
pub enum FitSource {
    /// Reported measures (the measures method).
    Measures(Target),
    /// Recorded trials of one condition, read with the request's
    /// [`RecordingOptions`].
    Recordings(Vec<TrialUpload>),
}

/// A fit as asked for, before any check.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRequest {
    pub source: FitSource,
    /// How to read the recordings (ignored for reported measures).
    pub reading: RecordingOptions,
    pub overrides: FitOverrides,
}

/// A checked fit: everything it runs on, and who it is of. Queued fits
/// store it (`{target, trials, options, reference}`); it is built only by
/// [`FitRequest::plan`] or by loading a stored plan, each of which checks
/// the fit once.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitPlan {
    #[serde(flatten)]
    pub(super) fit: CheckedFit,
    /// Who stood and how, and the recordings' 2-D panel: the result is
    /// placed against the reference (none when nothing was said).
    pub(super) reference: Option<PlanReference>,
}

impl FitPlan {
    /// The plan with a session's lab low-pass (found on most files of its
    /// batch, [`crate::report::SessionLabFilter`]) where it has none of
    /// its own: the fit then treats it as declared and says where it came
    /// from. A changed fit is checked again.
    pub fn with_session_lab_filter(self, filter: Option<LabFilter>) -> Result<Self, FitError> {
        let Some(filter) = filter else {
            return Ok(self);
        };
        Ok(FitPlan {
            fit: self.fit.with_lab_filter(filter)?,
            reference: self.reference,
        })
    }

    /// The checked fit.
    pub fn fit(&self) -> &CheckedFit {
        &self.fit
    }

    /// The recorded trials (empty for reported measures).
    pub fn trials(&self) -> &[Trial] {
        self.fit.trials()
    }

    /// The library options the fit runs with.
    pub fn options(&self) -> &FitOptions {
        self.fit.options()
    }

    /// Who the result is placed against, when the request said.
    pub fn reference(&self) -> Option<&PlanReference> {
        self.reference.as_ref()
    }
}

/// On a declared foam surface τ₂ is not freed: the high-frequency misfit
/// there is the compliant surface, not a noise pole (docs/methods.md: τ₂
/// runs to its bound), so a foam fit stays the single-pole fit; the
/// report's foam caveat says so.
fn leave_the_second_pole_off_foam(options: &mut FitOptions, person: &ReferenceQuery) {
    if person.surface == Some(crate::norms::Surface::Foam)
        && options.free.contains(&ParamName::Tau2)
    {
        options.free.retain(|p| *p != ParamName::Tau2);
        options.start.tau2 = 0.0;
    }
}

/// What a fit's result is placed against the norms with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReference {
    pub query: ReferenceQuery,
    /// The recordings' 2-D panel (mean over trials), when they had both axes.
    pub planar: Option<PlanarMeasures>,
    /// Mean length of the trials, s.
    pub duration_s: Option<f64>,
}

/// A checked request: its plan and what is shown of it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedFit {
    pub plan: FitPlan,
    pub summary: FitSummary,
}

/// What a request asked for and what was read, as lists and reports show it.
/// Stored beside the fit; every field defaults so that summaries stored by
/// earlier releases read.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitSummary {
    /// `measures` (reported measures) or `recording`.
    pub source: String,
    pub method: Option<Method>,
    pub protocol: Option<ProtocolKind>,
    pub measures: Vec<MeasureName>,
    pub free: Vec<ParamName>,
    pub seed: Option<u64>,
    pub duration_s: Option<f64>,
    pub replicates: Option<usize>,
    pub objective: Option<Objective>,
    /// The measures method's engine (null for the spectral method).
    pub engine: Option<Engine>,
    /// The spectral method's band, Hz (null for the measures method).
    pub band_hz: Option<[f64; 2]>,
    /// The spectral method's likelihood (null for the measures method).
    pub likelihood: Option<SpectralLikelihood>,
    /// The lab's filter as declared (a detected one is in the result).
    pub lab_filter: Option<LabFilter>,
    /// The trials' names, in upload order.
    pub trials: Vec<String>,
    pub body: Option<Body>,
    pub label: Option<String>,
    /// What was read (recordings only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingSummary>,
    /// Measures of the recording left out of the target, and why (recordings only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warnings: Option<Vec<String>>,
    pub subject: Option<Subject>,
    /// Who stood and how, as the request said it for the norms (age, sex,
    /// vision, surface); none when it said nothing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person: Option<ReferenceQuery>,
}

impl FitRequest {
    /// The checked fit: trials read and measured, options resolved and the
    /// whole fit, start point included, validated by the core once.
    pub fn plan(self, limits: &FitLimits) -> Result<PlannedFit, PlanError> {
        let o = self.overrides;
        let (target, trials, recording, left_out) = match self.source {
            FitSource::Measures(target) => {
                check_reported_target(&target, &o)?;
                (target, Vec::new(), None, None)
            }
            FitSource::Recordings(uploads) => {
                let TrialsRead {
                    names,
                    recordings: recs,
                    summary: read,
                } = read_trials(&uploads, &self.reading, limits)?;
                let (target, left_out) = recording_target(&recs, &self.reading, &o)?;
                let trials = names
                    .into_iter()
                    .zip(recs)
                    .map(|(name, r)| Trial {
                        name,
                        rate_hz: r.rate_hz,
                        cop_mm: r.cop_mm,
                        axis: r.axis,
                    })
                    .collect();
                (target, trials, Some(read), Some(left_out))
            }
        };
        let mut options = o.resolve(!trials.is_empty(), limits)?;
        leave_the_second_pole_off_foam(&mut options, &self.reading.reference());
        let reference = plan_reference(&self.reading, recording.as_ref())?;
        let plan = FitPlan {
            fit: CheckedFit::new(target, trials, options)?,
            reference,
        };
        let person = Some(self.reading.reference()).filter(|q| !q.is_empty());
        let summary = FitSummary {
            recording,
            warnings: left_out,
            subject: o.subject,
            person,
            ..FitSummary::of(&plan, o.label.as_deref())
        };
        Ok(PlannedFit { plan, summary })
    }
}

/// What the result will be placed against the norms with (none when
/// nothing was said of the person).
fn plan_reference(
    reading: &RecordingOptions,
    read: Option<&RecordingSummary>,
) -> Result<Option<PlanReference>, PlanError> {
    let query = reading.reference();
    query
        .check()
        .map_err(|detail| invalid_option("age", detail))?;
    Ok((!query.is_empty()).then(|| PlanReference {
        query,
        planar: read.and_then(|r| r.planar),
        duration_s: read.map(|r| r.duration_s / r.trials.max(1) as f64),
    }))
}

/// Reported measures are checked before anything else; `measures` selects
/// measures of an upload and has no meaning beside them.
fn check_reported_target(target: &Target, o: &FitOverrides) -> Result<(), PlanError> {
    target.validate().map_err(FitError::Target)?;
    if o.measures.is_some() {
        return Err(invalid_option(
            "measures",
            "options.measures selects measures of an uploaded recording; with reported measures, list them in target.measures".into(),
        ));
    }
    Ok(())
}

/// The recordings' measures under their protocol: the measures method's
/// target and the comparison a spectral report shows (measures that cannot
/// be used are left out, with why). Unless the protocol says otherwise,
/// each segment's line is removed: the record as the spectral fit sees it,
/// so that a drift it leaves out is left out of the comparison too.
fn recording_target(
    recs: &[Recording],
    reading: &RecordingOptions,
    o: &FitOverrides,
) -> Result<(Target, Vec<String>), PlanError> {
    let mut protocol = reading.protocol(DEFAULT_FIT_PROTOCOL, recs)?;
    protocol.detrend = protocol.detrend.or(Some(Detrend::Line));
    let slices: Vec<&[f64]> = recs.iter().map(|r| r.cop_mm.as_slice()).collect();
    let m = compute_measures_trials(&slices, recs[0].rate_hz, &protocol)?;
    Ok(Target::for_recording(
        protocol,
        &m.measures,
        o.measures.as_deref(),
        o.method.unwrap_or(Method::Spectral),
    ))
}

impl FitPlan {
    /// Runs the fit on `threads` threads; its result carries the repeat
    /// spread and, when the request said who stood, the standing.
    pub fn run(
        &self,
        threads: usize,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &CancelToken,
    ) -> Result<FitResult, FitError> {
        let report = run_fit(&self.fit, threads, progress, cancel)?;
        let table = NormsTable::bundled();
        let mut result = FitResult::of(report, table);
        result.norms = self.standing(&result.report, table);
        Ok(result)
    }

    /// `report` placed against `table` in the group the request named.
    pub fn standing(&self, report: &FitReport, table: &NormsTable) -> Option<Standing> {
        let r = self.reference.as_ref()?;
        table.standing(
            &r.query,
            &Placeable {
                planar: r.planar.as_ref(),
                fit: Some(report),
                trials: self.trials().len().max(1),
                duration_s: r.duration_s,
            },
        )
    }
}

impl FitSummary {
    /// Every warning of what was read and of the measures left out of the
    /// target, in that order.
    pub fn reading_warnings(&self) -> impl Iterator<Item = &String> {
        let read = self.recording.iter().flat_map(|r| &r.warnings);
        read.chain(self.warnings.iter().flatten())
    }

    /// The summary of a plan: method, protocol, measures, free parameters,
    /// seed, duration, replicates, objective, engine, band, trials.
    pub fn of(plan: &FitPlan, label: Option<&str>) -> FitSummary {
        let o = plan.options();
        let method = plan.fit.input().method(o);
        FitSummary {
            source: if plan.trials().is_empty() {
                "measures"
            } else {
                "recording"
            }
            .into(),
            method: Some(method),
            protocol: Some(plan.fit.target().protocol.name),
            measures: plan.fit.target().measures.keys().copied().collect(),
            free: o.free.clone(),
            seed: Some(o.seed),
            duration_s: Some(o.duration_s),
            replicates: Some(o.replicates),
            objective: Some(o.objective),
            engine: (method == Method::Measures).then(|| o.resolved_engine()),
            band_hz: (method == Method::Spectral).then_some(o.band_hz),
            likelihood: (method == Method::Spectral).then_some(o.likelihood),
            lab_filter: o.lab_filter,
            trials: plan.trials().iter().map(|t| t.name.clone()).collect(),
            body: Some(o.body),
            label: label.map(str::to_string),
            recording: None,
            warnings: None,
            subject: None,
            person: None,
        }
    }

    /// The subject's columns of the results table as the request gave
    /// them: the person (age, sex, vision, surface) and the body (height,
    /// mass); none when it gave neither.
    pub fn subject_row(&self) -> Option<crate::norms::SubjectRow> {
        if self.person.is_none() && self.subject.is_none() {
            return None;
        }
        let person = self.person.unwrap_or_default();
        Some(crate::norms::SubjectRow {
            file: self.trials.join(" + "),
            subject: None,
            age: person.age,
            sex: person.sex,
            height_m: self.subject.map(|s| s.height_m),
            mass_kg: self.subject.map(|s| s.mass_kg),
            vision: person.vision,
            surface: person.surface,
            trial: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{SimConfig, simulate};
    use std::collections::BTreeMap;

    fn csv_of(seed: u64, duration_s: f64) -> Vec<u8> {
        let sim = simulate(
            &crate::model::Preset::CenterNormal.params(),
            &Body::default(),
            &SimConfig {
                duration_s,
                seed,
                ..SimConfig::default()
            },
        )
        .unwrap();
        let mut s = String::from("time_s,cop_ap_mm\n");
        for (i, x) in sim.cop_ap_mm.iter().enumerate() {
            s.push_str(&format!("{:.2},{x:.4}\n", i as f64 / sim.rate_hz));
        }
        s.into_bytes()
    }

    fn upload(name: &str, bytes: Vec<u8>) -> TrialUpload {
        TrialUpload {
            name: name.into(),
            bytes,
        }
    }

    fn request(uploads: Vec<TrialUpload>, overrides: FitOverrides) -> FitRequest {
        FitRequest {
            source: FitSource::Recordings(uploads),
            reading: RecordingOptions::default(),
            overrides,
        }
    }

    #[test]
    fn a_second_pole_is_freed_on_firm_ground_and_not_on_foam() {
        let mut free = FitOptions::default_free(Method::Spectral, SpectralLikelihood::Debiased);
        free.push(ParamName::Tau2);
        let plan = |surface| {
            FitRequest {
                reading: RecordingOptions {
                    surface,
                    ..RecordingOptions::default()
                },
                ..request(
                    vec![upload("a.csv", csv_of(1, 30.0))],
                    FitOverrides {
                        free: Some(free.clone()),
                        ..FitOverrides::default()
                    },
                )
            }
            .plan(&FitLimits::default())
            .unwrap()
        };
        let firm = plan(Some(crate::norms::Surface::Firm));
        assert_eq!(firm.plan.options().free, free);
        assert!(firm.plan.options().start.tau2 > 0.0);
        let foam = plan(Some(crate::norms::Surface::Foam));
        assert!(!foam.plan.options().free.contains(&ParamName::Tau2));
        assert_eq!(foam.plan.options().start.tau2, 0.0);
    }

    #[test]
    fn a_recording_request_becomes_a_spectral_plan_with_the_defaults() {
        let planned = request(
            vec![upload("a.csv", csv_of(1, 30.0))],
            FitOverrides::default(),
        )
        .plan(&FitLimits::default())
        .unwrap();
        let o = planned.plan.options();
        assert_eq!(
            o.free,
            FitOptions::default_free(Method::Spectral, SpectralLikelihood::Debiased)
        );
        assert_eq!(o.band_hz, SpectralLikelihood::Debiased.default_band_hz());
        assert_eq!(planned.plan.trials().len(), 1);
        assert_eq!(planned.summary.source, "recording");
        assert_eq!(planned.summary.method, Some(Method::Spectral));
        assert_eq!(planned.summary.trials, vec!["a.csv".to_string()]);
        let read = planned.summary.recording.as_ref().unwrap();
        assert_eq!(read.samples, 3000);
        assert_eq!(read.rate_hz, 100.0);
    }

    #[test]
    fn each_budget_is_checked_before_the_work() {
        let limits = FitLimits {
            max_trials: 1,
            ..FitLimits::default()
        };
        let two = vec![upload("a", csv_of(1, 20.0)), upload("b", csv_of(2, 20.0))];
        let e = request(two.clone(), FitOverrides::default())
            .plan(&limits)
            .unwrap_err();
        assert!(matches!(e, PlanError::TooManyTrials { max: 1 }), "{e}");
        assert_eq!(e.limit(), Some("max_trials"));

        let limits = FitLimits {
            max_total_duration_s: 30.0,
            ..FitLimits::default()
        };
        let e = request(two, FitOverrides::default())
            .plan(&limits)
            .unwrap_err();
        assert!(
            matches!(&e, PlanError::TooLong { reached_at, .. } if reached_at == "b"),
            "{e}"
        );

        let same = vec![upload("a", csv_of(1, 20.0)), upload("b", csv_of(1, 20.0))];
        let e = request(same, FitOverrides::default())
            .plan(&FitLimits::default())
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("'b' holds the same samples as 'a'"),
            "{e}"
        );

        let e = request(
            vec![upload("a", csv_of(1, 20.0))],
            FitOverrides {
                replicates: Some(65),
                ..FitOverrides::default()
            },
        )
        .plan(&FitLimits::default())
        .unwrap_err();
        assert_eq!(e.to_string(), "options.replicates: 65 is outside 1–64");
        assert_eq!(e.limit(), Some("max_replicates"));
    }

    #[test]
    fn a_reading_error_names_the_trial_when_there_are_several() {
        let bad = b"time_s,cop_ap_mm\n0.00,1.0\n0.01,oops\n".to_vec();
        let e = request(
            vec![upload("good.csv", csv_of(1, 20.0)), upload("bad.csv", bad)],
            FitOverrides::default(),
        )
        .plan(&FitLimits::default())
        .unwrap_err();
        assert!(e.to_string().starts_with("bad.csv: line 3"), "{e}");
    }

    #[test]
    fn conflicting_options_name_their_field() {
        let cases = [
            (
                FitOverrides {
                    free: Some(vec![ParamName::Kp, ParamName::Kn]),
                    fixed: Some(BTreeMap::from([(ParamName::Kp, 15.0)])),
                    ..FitOverrides::default()
                },
                "fixed.kp",
            ),
            (
                FitOverrides {
                    body: Some(Body::default()),
                    subject: Some(Subject {
                        height_m: 1.7,
                        mass_kg: 70.0,
                    }),
                    ..FitOverrides::default()
                },
                "subject",
            ),
            (
                FitOverrides {
                    lab_lowpass_order: Some(2),
                    ..FitOverrides::default()
                },
                "lab_lowpass_order",
            ),
            (
                FitOverrides {
                    label: Some("a\u{0}b".into()),
                    ..FitOverrides::default()
                },
                "label",
            ),
        ];
        for (o, field) in cases {
            match o.resolve(true, &FitLimits::default()) {
                Err(PlanError::Option { field: f, detail }) => {
                    assert_eq!(f, field);
                    assert!(detail.starts_with(&format!("options.{field}")), "{detail}");
                }
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    #[test]
    fn reported_measures_refuse_a_measure_selection() {
        let target = Target::from_json(
            r#"{"protocol": "full-record", "measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}}"#,
        )
        .unwrap();
        let e = FitRequest {
            source: FitSource::Measures(target),
            reading: RecordingOptions::default(),
            overrides: FitOverrides {
                measures: Some(vec![MeasureName::MD]),
                ..FitOverrides::default()
            },
        }
        .plan(&FitLimits::default())
        .unwrap_err();
        assert!(
            matches!(&e, PlanError::Option { field, .. } if field == "measures"),
            "{e}"
        );
    }
}
