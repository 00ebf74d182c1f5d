//! Each measure of a fit beside the model's value (spec §7, §8): the
//! residual rows, which of them a trial's length makes meaningless, and the
//! measures a recording gave as ≤ 0, shown but not compared.

use super::measures::objective::Objective;
use super::target::Target;
use crate::measures::{MeasureName, SwayMeasures};
use serde::Serialize;

/// How well one measure is explained.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(from = "StoredResidual")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"measure": "MV", "unit": "mm/s", "target": 5.57, "expected": 5.61, "simulated": 5.61,
    "ratio": 1.007, "ln_ratio": 0.0072, "z": null, "weight": 1.0, "share": 0.05, "length_biased": false, "left_out": false})))]
pub struct Residual {
    pub measure: MeasureName,
    /// Unit of `target` and `expected` (not read back: the measure names it).
    #[serde(skip_deserializing)]
    pub unit: &'static str,
    /// The recording's (or the given) value, in `unit`.
    pub target: f64,
    /// The model's value at the estimate: for the spectral method and the
    /// analytic engine its expectation from the spectrum (spec §12), for the
    /// simulation engine the mean of its simulation (absent if that fell).
    pub expected: Option<f64>,
    /// `expected` under its former name, the same number: kept for one
    /// release so that clients reading it keep working; read `expected`.
    #[cfg_attr(feature = "openapi", schema(deprecated))]
    pub simulated: Option<f64>,
    /// expected / target.
    pub ratio: Option<f64>,
    /// ln(expected / target).
    pub ln_ratio: Option<f64>,
    /// (expected − target) / sd: the SD given with the target, else (for a
    /// recording) `sampling_sd`.
    pub z: Option<f64>,
    /// Weight used (0 for a measure left out).
    pub weight: f64,
    /// This measure's share of the objective (0–1).
    pub share: Option<f64>,
    /// The recording's measure with only its mean removed (the target is the
    /// line-removed record's, as the fit saw it), same unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub raw: Option<f64>,
    /// How much the recording's measure scatters from trial to trial if the
    /// fitted model is right (its trials' mean), same unit: simulated trials
    /// of the same length and protocol at the estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling_sd: Option<f64>,
    /// A true model's own trial of this length is biased on this measure
    /// (a skewed measure whose typical trial lies far from its expectation,
    /// or that comes out ≤ 0 often: the Monte Carlo of docs/methods.md,
    /// [`LENGTH_BIASED_BELOW_S`]), so the residual says nothing of the
    /// model: the report shows it as not interpretable at this length.
    pub length_biased: bool,
    /// The recording gave this measure as ≤ 0: shown, not compared (no
    /// ratio, z or weight).
    pub left_out: bool,
}

/// A residual as stored, under either name of the model's value (reports
/// stored before `expected` carry only `simulated`).
#[derive(serde::Deserialize)]
struct StoredResidual {
    measure: MeasureName,
    target: f64,
    #[serde(default)]
    expected: Option<f64>,
    #[serde(default)]
    simulated: Option<f64>,
    ratio: Option<f64>,
    ln_ratio: Option<f64>,
    z: Option<f64>,
    weight: f64,
    share: Option<f64>,
    #[serde(default)]
    raw: Option<f64>,
    #[serde(default)]
    sampling_sd: Option<f64>,
    #[serde(default)]
    length_biased: bool,
    #[serde(default)]
    left_out: bool,
}

impl From<StoredResidual> for Residual {
    fn from(s: StoredResidual) -> Self {
        let expected = s.expected.or(s.simulated);
        Residual {
            measure: s.measure,
            unit: s.measure.unit(),
            target: s.target,
            expected,
            simulated: expected,
            ratio: s.ratio,
            ln_ratio: s.ln_ratio,
            z: s.z,
            weight: s.weight,
            share: s.share,
            raw: s.raw,
            sampling_sd: s.sampling_sd,
            length_biased: s.length_biased,
            left_out: s.left_out,
        }
    }
}

/// Record lengths, s, below which one trial's measure is biased even under
/// a true model (docs/methods.md, `examples/length_bias.rs`: the median
/// trial more than 10 % from the expectation, or ≤ 0 in more than 5 % of
/// trials, at any of its parameter sets); measures not named are
/// interpretable at every length a fit accepts.
pub const LENGTH_BIASED_BELOW_S: [(MeasureName, f64); 3] = [
    // 30 s: the median 0.90× the mean (elderly, stiff).
    (MeasureName::POWER, 60.0),
    // 120 s: 0.83× (elderly); within 0.92–1.02 from 300 s.
    (MeasureName::P50, 300.0),
    // 60 s: ≤ 0 on 30 % of BDS-like trials, 300 s: the median 0.88×.
    (MeasureName::DL, 600.0),
];

/// Whether `measure` on a record of `duration_s` is biased under a true
/// model ([`LENGTH_BIASED_BELOW_S`]).
pub fn length_biased(measure: MeasureName, duration_s: f64) -> bool {
    LENGTH_BIASED_BELOW_S
        .iter()
        .any(|(m, below_s)| *m == measure && duration_s < *below_s)
}

/// Per measure: the target beside the model's value at the estimate, and
/// (when an objective was fitted) each term's share of it; the measures the
/// recording gave as ≤ 0 (left out of the target) shown beside them, not
/// compared.
pub(crate) fn residual_rows(
    target: &Target,
    model: Option<&SwayMeasures>,
    objective_kind: Option<Objective>,
    objective: f64,
) -> Vec<Residual> {
    let expected = |name: MeasureName| model.map(|m| m.get(name)).filter(|v| v.is_finite());
    let compared = target.measures.iter().map(|(name, t)| {
        let s = expected(*name);
        let term = s
            .zip(objective_kind)
            .map(|(s, kind)| t.weight * kind.term(s, t.value, t.sd));
        Residual {
            measure: *name,
            unit: name.unit(),
            target: t.value,
            expected: s,
            simulated: s,
            ratio: s.map(|s| s / t.value),
            ln_ratio: s.filter(|s| *s > 0.0).map(|s| (s / t.value).ln()),
            z: s.zip(t.sd).map(|(s, sd)| (s - t.value) / sd),
            weight: t.weight,
            share: term
                .filter(|_| objective > 0.0 && objective.is_finite())
                .map(|v| v / objective),
            raw: None,
            sampling_sd: None,
            length_biased: false,
            left_out: false,
        }
    });
    let left_out = target.left_out.iter().map(|(name, value)| Residual {
        measure: *name,
        unit: name.unit(),
        target: *value,
        expected: expected(*name),
        simulated: expected(*name),
        ratio: None,
        ln_ratio: None,
        z: None,
        weight: 0.0,
        share: None,
        raw: None,
        sampling_sd: None,
        length_biased: false,
        left_out: true,
    });
    let mut rows: Vec<Residual> = compared.chain(left_out).collect();
    rows.sort_by_key(|r| r.measure);
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::Method;
    use crate::measures::Protocol;

    #[test]
    fn a_measure_is_length_biased_only_below_its_length() {
        assert!(length_biased(MeasureName::DL, 60.0));
        assert!(!length_biased(MeasureName::DL, 600.0));
        assert!(length_biased(MeasureName::P50, 120.0));
        assert!(!length_biased(MeasureName::P50, 300.0));
        assert!(!length_biased(MeasureName::MD, 10.0));
        assert!(!length_biased(MeasureName::TC, 30.0));
    }

    #[test]
    fn a_stored_residual_under_the_former_name_reads_as_expected() {
        let stored = r#"{"measure": "MV", "unit": "mm/s", "target": 5.57, "simulated": 5.61,
            "ratio": 1.007, "ln_ratio": 0.0072, "z": null, "weight": 1.0, "share": 0.05}"#;
        let r: Residual = serde_json::from_str(stored).unwrap();
        assert_eq!((r.expected, r.simulated), (Some(5.61), Some(5.61)));
        assert_eq!(r.unit, "mm/s");
        assert!(!r.length_biased && !r.left_out);
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(
            (json["expected"].as_f64(), json["simulated"].as_f64()),
            (Some(5.61), Some(5.61))
        );
        assert_eq!(serde_json::from_value::<Residual>(json).unwrap(), r);
    }

    #[test]
    fn a_measure_the_recording_gives_as_non_positive_is_shown_not_compared() {
        let mut recorded = SwayMeasures::zero();
        let mut model = SwayMeasures::zero();
        for name in MeasureName::ALL {
            recorded.set(name, 1.0);
            model.set(name, 2.0);
        }
        recorded.set(MeasureName::DL, -0.1);
        let (target, warnings) =
            Target::for_recording(Protocol::full_record(), &recorded, None, Method::Spectral);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        let rows = residual_rows(&target, Some(&model), None, f64::NAN);
        assert_eq!(
            rows.iter().map(|r| r.measure).collect::<Vec<_>>(),
            MeasureName::ALL.to_vec(),
            "every measure, in order"
        );
        let dl = rows.iter().find(|r| r.measure == MeasureName::DL).unwrap();
        assert!(dl.left_out && dl.ratio.is_none() && dl.z.is_none() && dl.weight == 0.0);
        assert_eq!((dl.target, dl.expected), (-0.1, Some(2.0)));
        assert!(
            rows.iter()
                .filter(|r| !r.left_out)
                .all(|r| r.ratio == Some(2.0))
        );
    }
}
