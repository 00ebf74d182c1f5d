//! Plans as the job queue stores them: the current shape, and the flat one
//! earlier releases wrote, both read back into a [`FitPlan`].

use super::fit::{FitPlan, PlanReference};
use crate::fit::{CheckedFit, FitOptions, Objective, Target, Trial};
use crate::model::{Body, ControlParams, ParamName};
use serde::{Deserialize, Deserializer};

/// The stored shape, current or as written before trials and options were kept.
#[derive(Deserialize)]
#[serde(untagged)]
enum StoredPlan {
    Current {
        target: Target,
        #[serde(default)]
        trials: Vec<Trial>,
        options: FitOptions,
        #[serde(default)]
        reference: Option<Box<PlanReference>>,
    },
    Flat(FlatPlan),
}

/// Fits queued by earlier releases kept their options flat beside the target.
#[derive(Deserialize)]
struct FlatPlan {
    target: Target,
    free: Vec<ParamName>,
    start: ControlParams,
    body: Body,
    duration_s: f64,
    seed: u64,
    objective: Objective,
    profile_kn: bool,
    replicates: usize,
    max_evaluations: Option<usize>,
}

/// A stored plan is checked again when it loads (the release reading it
/// may check more than the one that stored it): a plan that no longer
/// holds fails to load, with why, instead of running unchecked.
impl<'de> Deserialize<'de> for FitPlan {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (target, trials, options, reference) = match StoredPlan::deserialize(d)? {
            StoredPlan::Current {
                target,
                trials,
                options,
                reference,
            } => (target, trials, options, reference.map(|r| *r)),
            StoredPlan::Flat(f) => (
                f.target,
                Vec::new(),
                FitOptions {
                    free: f.free,
                    start: f.start,
                    body: f.body,
                    duration_s: f.duration_s,
                    seed: f.seed,
                    objective: f.objective,
                    profile_kn: f.profile_kn,
                    replicates: f.replicates,
                    max_evaluations: f.max_evaluations,
                    ..FitOptions::default()
                },
                None,
            ),
        };
        let fit = CheckedFit::new(target, trials, options).map_err(serde::de::Error::custom)?;
        Ok(FitPlan { fit, reference })
    }
}

/// The trials of a stored plan, for a page that draws them: read without
/// checking the fit again (it is not run), in either stored shape.
pub fn stored_trials(stored: &str) -> Result<Vec<Trial>, serde_json::Error> {
    #[derive(Deserialize)]
    struct Trials {
        #[serde(default)]
        trials: Vec<Trial>,
    }
    Ok(serde_json::from_str::<Trials>(stored)?.trials)
}

impl super::FitSummary {
    /// A stored summary as far as it reads (one stored by an earlier
    /// release may lack fields or hold others): nothing when it does not.
    pub fn from_stored(stored: &serde_json::Value) -> super::FitSummary {
        serde_json::from_value(stored.clone()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_stored_by_an_earlier_release_still_reads() {
        let old = r#"{"target": {"protocol": {"name": "full-record"}, "measures": {"MV": 5.9, "RMS": 3.1}},
            "free": ["kp", "kn"], "start": {"kp": 16.7, "kd": 4.83, "ki": 0.6, "delay": 0.171, "kn": 462.0},
            "body": {}, "duration_s": 200.0, "seed": 3, "objective": "logratio", "profile_kn": true,
            "replicates": 2, "max_evaluations": null}"#;
        let plan: FitPlan = serde_json::from_str(old).unwrap();
        assert_eq!(plan.options().free, vec![ParamName::Kp, ParamName::Kn]);
        assert_eq!(plan.options().seed, 3);
        assert_eq!(plan.options().replicates, 2);
        assert!(plan.trials().is_empty());
        let again: FitPlan = serde_json::from_str(&serde_json::to_string(&plan).unwrap()).unwrap();
        assert_eq!(again, plan);
    }

    /// A page reads a stored plan's trials without checking its fit: the
    /// flat shape has none, and a plan that would no longer load still draws.
    #[test]
    fn a_stored_plans_trials_read_without_its_checks() {
        let flat = r#"{"target": {"protocol": {"name": "full-record"}, "measures": {"MV": 5.9}},
            "free": ["kp", "kn"], "seed": 3}"#;
        assert!(stored_trials(flat).unwrap().is_empty());
        let current = r#"{"target": {}, "options": {},
            "trials": [{"name": "a", "rate_hz": 100.0, "cop_ap_mm": [1.0, 2.0]}]}"#;
        let trials = stored_trials(current).unwrap();
        assert_eq!((trials[0].name.as_str(), trials[0].cop_mm.len()), ("a", 2));
    }

    /// A stored plan is checked when it loads: one that does not hold (here
    /// one measure for two free parameters) is refused with why.
    #[test]
    fn a_stored_plan_that_no_longer_holds_does_not_load() {
        let stored = r#"{"target": {"protocol": {"name": "full-record"}, "measures": {"MV": 5.9}},
            "free": ["kp", "kn"], "start": {"kp": 16.7, "kd": 4.83, "ki": 0.6, "delay": 0.171, "kn": 462.0},
            "body": {}, "duration_s": 200.0, "seed": 3, "objective": "logratio", "profile_kn": true,
            "replicates": 2, "max_evaluations": null}"#;
        let e = serde_json::from_str::<FitPlan>(stored)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot determine 2 free parameters"), "{e}");
    }
}
