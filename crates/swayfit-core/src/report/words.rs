//! What a parameter's value means and what a condition changes, in plain
//! words for the report and the session pages (spec §2, §9: the signs follow
//! the sensitivity table in docs/methods.md).

use crate::model::ParamName;
use crate::norms::{ReferenceQuery, Surface, Vision};

/// What a high or a low value of `p` says about the person's control.
pub fn parameter_meaning(p: ParamName) -> &'static str {
    match p {
        ParamName::Kp => {
            "Stiffness: the corrective ankle torque per degree of lean. Standing needs K_P/(m g h) above 1 (gravity's toppling torque per degree); a higher value holds the body stiffer, so it sways less and faster; a value near 1 lets it lean further and more slowly."
        }
        ParamName::Kd => {
            "Damping: the torque per degree per second of lean velocity. A higher value slows and steadies the corrections (lower sway velocity); a low one lets the sway oscillate. K_D and the time delay trade off: read them together."
        }
        ParamName::Ki => {
            "Integral gain: corrects a lean held for seconds (slow drift). Spontaneous sway determines it poorly: read its interval before its value."
        }
        ParamName::Delay => {
            "Time delay of the feedback loop (sensing, conduction, muscle activation). A longer delay makes the sway larger and faster and leaves less margin of stability."
        }
        ParamName::Kn => {
            "Noise: the level of the random torque that drives spontaneous sway, not a gain. Every amplitude measure (RMS, path length) scales in proportion to it: high values mean noisy motor or sensory signals, not weak control."
        }
        ParamName::Kpas => {
            "Passive ankle stiffness (muscles and tendons without control): held fixed, since spontaneous sway cannot tell it from K_P."
        }
        ParamName::Bpas => {
            "Passive ankle damping: held fixed, since spontaneous sway cannot tell it from K_D."
        }
        ParamName::Tau2 => {
            "Second time constant of the noise torque (muscle activation smoothing a motor-noise command): it sets how fast the sway's spectrum falls above about 1/(2π τ₂) Hz, not the control. 0 is the paper's model, a noise torque unfiltered up to 10 Hz."
        }
    }
}

/// The caveats the trial's condition calls for (eyes closed, foam), none on
/// firm ground with the eyes open or when nothing was said.
pub fn condition_caveats(person: Option<&ReferenceQuery>) -> Vec<&'static str> {
    let mut out = Vec::new();
    let Some(q) = person else {
        return out;
    };
    if q.vision == Some(Vision::Closed) {
        out.push("Eyes closed: vision no longer contributes, so the gains describe the remaining (proprioceptive and vestibular) feedback; they usually differ from the same person's eyes-open values (the Romberg effect). Compare eyes-closed trials with eyes-closed trials and norms.");
    }
    if q.surface == Some(Surface::Foam) {
        out.push("Foam surface: the compliant surface is not in the model, so the gains and the noise describe the body and the foam together (the noise level comes out much higher than on firm ground). Compare foam trials with foam trials and norms, not with firm ones. A second noise pole (tau2) is not fitted on foam: the misfit it would absorb is the surface's.");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_explained_and_only_the_conditions_that_need_it_warn() {
        for p in ParamName::ALL {
            assert!(parameter_meaning(p).len() > 40, "{p}");
        }
        assert!(condition_caveats(None).is_empty());
        let firm_open = ReferenceQuery {
            vision: Some(Vision::Open),
            surface: Some(Surface::Firm),
            ..ReferenceQuery::default()
        };
        assert!(condition_caveats(Some(&firm_open)).is_empty());
        let both = ReferenceQuery {
            vision: Some(Vision::Closed),
            surface: Some(Surface::Foam),
            ..ReferenceQuery::default()
        };
        let caveats = condition_caveats(Some(&both));
        assert_eq!(caveats.len(), 2);
        assert!(caveats[0].starts_with("Eyes closed") && caveats[1].starts_with("Foam"));
    }
}
