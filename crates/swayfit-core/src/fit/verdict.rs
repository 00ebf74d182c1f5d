//! A fit's verdict (spec §8, §11): good, fair or poor, and never "good"
//! for a search that did not converge or an estimate at a bound of its
//! range; the measures method's from its objective (the spectral method's
//! bands are in `spectral/adequacy.rs`).

use super::measures::objective::Objective;
use super::nelder_mead::StopReason;
use crate::model::{ControlParams, ParamName};
use serde::Serialize;

/// A plain verdict on a fit.
/// Ordered from best to worst.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("good")))]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Good,
    Fair,
    Poor,
}

/// How close to a bound an estimate may come before it counts as at it.
pub const AT_BOUND_SHARE: f64 = 0.02;

/// The free parameters at or within [`AT_BOUND_SHARE`] of a bound (a gain
/// that went to zero, a delay at its two-step minimum, anything at its maximum).
pub(crate) fn params_at_bound(
    p: &ControlParams,
    free: &[ParamName],
    step_s: f64,
) -> Vec<ParamName> {
    free.iter()
        .copied()
        .filter(|&name| {
            let v = p.get(name);
            let (lo, hi) = (name.lower_bound(step_s), name.max());
            let near_lo = if lo > 0.0 {
                v <= lo * (1.0 + AT_BOUND_SHARE)
            } else {
                v <= name.zero_floor()
            };
            near_lo || v >= hi * (1.0 - AT_BOUND_SHARE)
        })
        .collect()
}

/// A verdict that cannot be "good" for a fit that did not converge or left
/// a parameter at a bound, with the notes that say why.
pub(crate) fn honest_verdict(
    verdict: Verdict,
    converged: bool,
    stop: StopReason,
    at_bound: &[ParamName],
    step_s: f64,
    notes: &mut Vec<String>,
) -> Verdict {
    let mut capped = verdict;
    if stop == StopReason::Cancelled {
        notes.push("stopped early: the fit was cancelled, so the estimate is where the search was, not an optimum".into());
        capped = capped.max(Verdict::Fair);
    } else if !converged {
        let why = serde_json::to_value(stop)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default();
        notes.push(format!(
            "the search did not converge (it stopped: {why}); the estimate is where it stopped, not an optimum: allow more evaluations (max_evaluations) or fix a parameter"
        ));
        capped = capped.max(Verdict::Fair);
    }
    for &name in at_bound {
        let lo = name.lower_bound(step_s);
        let which = if lo > 0.0 {
            format!(
                "(or within 2 % of) its bound: valid {lo}–{} {}",
                name.max(),
                name.unit()
            )
        } else {
            format!(
                "(or within 2 % of) a bound: valid 0–{} {}",
                name.max(),
                name.unit()
            )
        };
        notes.push(format!(
            "{name} ended at {which}; the data drove it there, so the value is not an estimate: fix it, or fit with more measures or a recording"
        ));
        capped = capped.max(Verdict::Fair);
    }
    capped
}

/// The measures method's verdict from its objective (see [`FitReport::quality`]).
pub(crate) fn measures_quality(objective: f64, kind: Objective, total_weight: f64) -> Verdict {
    let typical = (objective / total_weight.max(f64::MIN_POSITIVE)).sqrt();
    let (good, fair) = match kind {
        Objective::Zscore => (1.0, 2.0),
        Objective::Logratio | Objective::Relative => (0.1, 0.3),
    };
    if !typical.is_finite() || typical > fair {
        Verdict::Poor
    } else if typical > good {
        Verdict::Fair
    } else {
        Verdict::Good
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_estimate_at_a_bound_or_unconverged_is_never_good() {
        let step = 0.01;
        let free = [
            ParamName::Kp,
            ParamName::Kd,
            ParamName::Delay,
            ParamName::Kn,
        ];
        let mut p = ControlParams::center_normal();
        assert!(params_at_bound(&p, &free, step).is_empty());
        p.delay = 0.0202; // within 2 % of the two-step minimum
        p.kd = 495.0; // within 2 % of the maximum
        assert_eq!(
            params_at_bound(&p, &free, step),
            vec![ParamName::Kd, ParamName::Delay]
        );
        // A fixed parameter at a bound is not the fit's doing.
        assert!(params_at_bound(&p, &[ParamName::Kp], step).is_empty());
        let mut notes = Vec::new();
        let v = honest_verdict(
            Verdict::Good,
            true,
            StopReason::Tolerance,
            &[ParamName::Delay],
            step,
            &mut notes,
        );
        assert_eq!(v, Verdict::Fair);
        assert!(
            notes[0].contains("delay ended at") && notes[0].contains("0.02"),
            "{notes:?}"
        );
        let mut notes = Vec::new();
        let v = honest_verdict(
            Verdict::Good,
            false,
            StopReason::MaxEvaluations,
            &[],
            step,
            &mut notes,
        );
        assert_eq!(v, Verdict::Fair);
        assert!(notes[0].contains("max-evaluations"), "{notes:?}");
        // A cancelled search stopped early: never good, and it says so.
        let mut notes = Vec::new();
        let v = honest_verdict(
            Verdict::Good,
            false,
            StopReason::Cancelled,
            &[],
            step,
            &mut notes,
        );
        assert_eq!(v, Verdict::Fair);
        assert!(notes[0].starts_with("stopped early"), "{notes:?}");
        // A poor fit stays poor; a good converged one stays good.
        let mut notes = Vec::new();
        assert_eq!(
            honest_verdict(
                Verdict::Poor,
                false,
                StopReason::MaxIterations,
                &[],
                step,
                &mut notes
            ),
            Verdict::Poor
        );
        assert_eq!(
            honest_verdict(
                Verdict::Good,
                true,
                StopReason::Tolerance,
                &[],
                step,
                &mut Vec::new()
            ),
            Verdict::Good
        );
    }
}
