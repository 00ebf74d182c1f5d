//! Norms: where a person stands against people like them.
//!
//! A versioned reference table ([`NormsTable`], the bundled one built by
//! `swayfit norms build` from the public Human Balance Evaluation Database,
//! Santos & Duarte 2016, CC BY 4.0) holds, per quantity and group (age
//! group × vision × surface, and sex where the group stays large), the
//! distribution of per-subject means: mean and SD on the quantity's scale
//! (log where it is skewed), the within-subject SD of single trials, and
//! P5/P50/P95. [`NormsTable::standing`] places a value from `k` trials in
//! its group: a percentile and a z-score under the group's predictive
//! distribution for a value of that many trials (a single trial varies more
//! than a mean of three, so its band is wider). The gains are compared
//! normalised by the body (K_P/mgh, K_D/mgh) so that size is not mistaken
//! for control. The table also carries the repeat study's within-subject
//! spread ([`Repeatability`]), which the reports and the session read as
//! "the repeat spread".

mod build;
mod stats;
mod subjects;

pub use build::{
    BuildInput, Coverage, Observation, ShiftedCoverage, build_table, leave_one_subject_out,
    repeatability,
};
pub use subjects::{
    COLUMNS as SUBJECT_COLUMNS, SubjectMatch, SubjectRow, SubjectsError, match_subjects,
    read_bds_panel, read_subjects, row_for,
};

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;
use thiserror::Error;

/// A quantity a reference can hold: the clinical 2-D panel (from the
/// authors' values) and the model's parameters (from swayfit's own fits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = "kp_over_mgh"))]
pub enum Quantity {
    /// Area of the 95 % prediction ellipse of the 2-D COP, mm².
    #[serde(rename = "ellipse_area_95_mm2")]
    EllipseArea95Mm2,
    /// Resultant mean COP velocity, mm/s.
    #[serde(rename = "mean_velocity_mm_s")]
    MeanVelocityMmS,
    /// Mean frequency of the 2-D COP, Hz.
    #[serde(rename = "mean_frequency_hz")]
    MeanFrequencyHz,
    /// K_P per m g h (dimensionless; must exceed 1 to stand).
    #[serde(rename = "kp_over_mgh")]
    KpOverMgh,
    /// K_D per m g h, s.
    #[serde(rename = "kd_over_mgh_s")]
    KdOverMghS,
    /// Time delay τ_d, s.
    #[serde(rename = "delay_s")]
    DelayS,
    /// K_I, N·m/deg/s (repeatability only: not identifiable from spontaneous sway).
    #[serde(rename = "ki")]
    Ki,
    /// Noise gain K_N (repeatability only: it scales with the body).
    #[serde(rename = "kn")]
    Kn,
}

impl Quantity {
    pub const ALL: [Quantity; 8] = [
        Quantity::EllipseArea95Mm2,
        Quantity::MeanVelocityMmS,
        Quantity::MeanFrequencyHz,
        Quantity::KpOverMgh,
        Quantity::KdOverMghS,
        Quantity::DelayS,
        Quantity::Ki,
        Quantity::Kn,
    ];
    /// The quantities a result is placed against (the others have a repeat
    /// spread only).
    pub const REFERENCED: [Quantity; 6] = [
        Quantity::EllipseArea95Mm2,
        Quantity::MeanVelocityMmS,
        Quantity::MeanFrequencyHz,
        Quantity::KpOverMgh,
        Quantity::KdOverMghS,
        Quantity::DelayS,
    ];

    /// The name results and tables use (`percentile_<name>`, `z_<name>`).
    pub fn as_str(self) -> &'static str {
        match self {
            Quantity::EllipseArea95Mm2 => "ellipse_area_95_mm2",
            Quantity::MeanVelocityMmS => "mean_velocity_mm_s",
            Quantity::MeanFrequencyHz => "mean_frequency_hz",
            Quantity::KpOverMgh => "kp_over_mgh",
            Quantity::KdOverMghS => "kd_over_mgh_s",
            Quantity::DelayS => "delay_s",
            Quantity::Ki => "ki",
            Quantity::Kn => "kn",
        }
    }

    /// How a reader names it, with its unit.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::EllipseArea95Mm2 => "95 % ellipse area, mm²",
            Quantity::MeanVelocityMmS => "mean velocity, mm/s",
            Quantity::MeanFrequencyHz => "mean frequency, Hz",
            Quantity::KpOverMgh => "K_P/mgh",
            Quantity::KdOverMghS => "K_D/mgh, s",
            Quantity::DelayS => "time delay τ_d, s",
            Quantity::Ki => "K_I, N·m/deg/s",
            Quantity::Kn => "K_N",
        }
    }

    /// A figure's tick label.
    pub fn short_label(self) -> &'static str {
        match self {
            Quantity::EllipseArea95Mm2 => "area",
            Quantity::MeanVelocityMmS => "velocity",
            Quantity::MeanFrequencyHz => "mean freq.",
            Quantity::KpOverMgh => "K_P/mgh",
            Quantity::KdOverMghS => "K_D/mgh",
            Quantity::DelayS => "τ_d",
            Quantity::Ki => "K_I",
            Quantity::Kn => "K_N",
        }
    }

    /// A model parameter (from fits), not a measure of the trace.
    pub fn is_parameter(self) -> bool {
        self.parameter().is_some()
    }

    /// The parameter this quantity is (scaled by the body for the gains);
    /// none for a measure of the trace.
    pub fn parameter(self) -> Option<crate::model::ParamName> {
        use crate::model::ParamName;
        match self {
            Quantity::KpOverMgh => Some(ParamName::Kp),
            Quantity::KdOverMghS => Some(ParamName::Kd),
            Quantity::DelayS => Some(ParamName::Delay),
            Quantity::Ki => Some(ParamName::Ki),
            Quantity::Kn => Some(ParamName::Kn),
            Quantity::EllipseArea95Mm2 | Quantity::MeanVelocityMmS | Quantity::MeanFrequencyHz => {
                None
            }
        }
    }
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Defines a small named enum with its text spelling (serde, `FromStr`, `Display`).
macro_rules! named_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident = $s:literal $(| $alias:literal)*),+ $(,)? }) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        #[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
        $(#[$m])*
        #[serde(rename_all = "lowercase")]
        pub enum $name { $($(#[$vm])* $v),+ }
        impl $name {
            pub fn as_str(self) -> &'static str { match self { $($name::$v => $s),+ } }
        }
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }
        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s.trim().to_ascii_lowercase().as_str() {
                    $($s $(| $alias)* => Ok($name::$v),)+
                    other => Err(format!("'{other}' is not one of {}", [$($s),+].join(", "))),
                }
            }
        }
    };
}

named_enum!(
    /// Eyes open or closed.
    #[cfg_attr(feature = "openapi", schema(example = "open"))]
    Vision { Open = "open" | "eo" | "eyes-open", Closed = "closed" | "ec" | "eyes-closed" }
);
named_enum!(
    /// Standing on the plate (firm) or on a foam pad.
    #[cfg_attr(feature = "openapi", schema(example = "firm"))]
    Surface { Firm = "firm" | "rigid", Foam = "foam" }
);
named_enum!(
    /// Sex, as the reference table records it.
    #[cfg_attr(feature = "openapi", schema(example = "female"))]
    Sex { Female = "female" | "f" | "woman", Male = "male" | "m" | "man" }
);
named_enum!(
    /// The database's age groups: young 18–59 y, old 60 y and over.
    #[cfg_attr(feature = "openapi", schema(example = "young"))]
    AgeGroup { Young = "young", Old = "old" }
);

/// Youngest age the reference covers, years.
pub const MIN_REFERENCE_AGE: f64 = 18.0;
/// First age of the old group, years.
pub const OLD_FROM_AGE: f64 = 60.0;
/// Oldest age the reference covers, years (the database's oldest subject is 86).
pub const MAX_REFERENCE_AGE: f64 = 90.0;
/// Largest age accepted as an option, years.
pub const MAX_AGE: f64 = 120.0;

impl AgeGroup {
    /// The group of an age, or none outside the reference's 18–90 y.
    pub fn of_age(age: f64) -> Option<AgeGroup> {
        if !(MIN_REFERENCE_AGE..=MAX_REFERENCE_AGE).contains(&age) {
            None
        } else if age < OLD_FROM_AGE {
            Some(AgeGroup::Young)
        } else {
            Some(AgeGroup::Old)
        }
    }

    fn describe(self) -> &'static str {
        match self {
            AgeGroup::Young => "young adults (18–59 y)",
            AgeGroup::Old => "older adults (60 y and over)",
        }
    }
}

/// One reference group: age group × vision × surface, and sex when the
/// entry is specific to one (none: both pooled).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Group {
    pub age_group: AgeGroup,
    pub vision: Vision,
    pub surface: Surface,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sex: Option<Sex>,
}

impl Group {
    /// "young adults (18–59 y), women, eyes closed, foam".
    pub fn describe(&self) -> String {
        let mut s = self.age_group.describe().to_string();
        match self.sex {
            Some(Sex::Female) => s.push_str(", women"),
            Some(Sex::Male) => s.push_str(", men"),
            None => {}
        }
        s.push_str(match self.vision {
            Vision::Open => ", eyes open",
            Vision::Closed => ", eyes closed",
        });
        s.push_str(match self.surface {
            Surface::Firm => ", firm surface",
            Surface::Foam => ", foam",
        });
        s
    }
}

/// The scale a quantity's distribution is summarised on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    Linear,
    /// Natural logarithm: mean and SD are of ln(value).
    Log,
}

impl Scale {
    /// A value on this scale (none when it has no place there: ≤ 0 on log).
    pub fn to_scale(self, v: f64) -> Option<f64> {
        match self {
            Scale::Linear if v.is_finite() => Some(v),
            Scale::Log if v.is_finite() && v > 0.0 => Some(v.ln()),
            _ => None,
        }
    }

    pub fn from_scale(self, x: f64) -> f64 {
        match self {
            Scale::Linear => x,
            Scale::Log => x.exp(),
        }
    }
}

/// The distribution of one quantity in one group: per-subject means of the
/// subjects' trials in that condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormEntry {
    pub quantity: Quantity,
    pub group: Group,
    pub scale: Scale,
    pub n_subjects: usize,
    pub n_trials: usize,
    /// Trials per subject, on average (what `sd` is for).
    pub trials_per_subject: f64,
    /// Mean of the per-subject means, on `scale`.
    pub mean: f64,
    /// SD of the per-subject means, on `scale`.
    pub sd: f64,
    /// Pooled within-subject SD of single trials, on `scale`.
    pub within_sd: f64,
    /// Predictive 5th, 50th and 95th percentiles of a new subject's mean of
    /// `trials_per_subject` trials, in the quantity's units.
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
}

/// How much one person's values move between repeated trials of one
/// condition (the repeat study, `swayfit repeatability`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Repeatability {
    pub quantity: Quantity,
    pub scale: Scale,
    pub n_subjects: usize,
    /// Subject × condition cells with at least two trials.
    pub n_cells: usize,
    pub n_trials: usize,
    /// Pooled within-cell SD of single trials, on `scale`.
    pub within_sd: f64,
    /// ICC(1) over the cells (one-way random effects).
    pub icc: f64,
    /// Minimal detectable change between two single trials, 95 %:
    /// 1.96·√2·`within_sd`, on `scale` (log: a ratio of e^mdc95).
    pub mdc95: f64,
}

/// What a table is and where it comes from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TableInfo {
    pub name: String,
    pub version: u32,
    /// Where the values come from.
    pub source: String,
    pub licence: String,
    /// The command that made it.
    pub command: String,
    /// What the measures and the parameters entries are based on.
    pub measures_basis: String,
    pub parameters_basis: String,
}

/// A versioned reference table with its source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormsTable {
    #[serde(flatten)]
    pub info: TableInfo,
    pub entries: Vec<NormEntry>,
    pub repeatability: Vec<Repeatability>,
    /// The reference subjects' quotients between conditions (quotient.rs).
    #[serde(default)]
    pub quotients: Vec<QuotientNorm>,
}

/// Why a table cannot be read.
#[derive(Debug, Error)]
pub enum NormsError {
    #[error("the norms table is not valid JSON of its shape: {0}")]
    Json(#[from] serde_json::Error),
}

/// The table swayfit ships (`crates/swayfit-core/norms/`), built by
/// `swayfit norms build`.
pub const BUNDLED_JSON: &str = include_str!("../../norms/bds-v1.json");

impl NormsTable {
    pub fn from_json(text: &str) -> Result<NormsTable, NormsError> {
        Ok(serde_json::from_str(text)?)
    }

    /// The bundled table, parsed once.
    pub fn bundled() -> &'static NormsTable {
        static TABLE: OnceLock<NormsTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            // The bundled file is checked by a test; an unreadable one is a
            // build defect, shown as an empty table rather than a panic.
            NormsTable::from_json(BUNDLED_JSON).unwrap_or_else(|_| NormsTable {
                info: TableInfo {
                    name: "unreadable".into(),
                    ..TableInfo::default()
                },
                entries: Vec::new(),
                repeatability: Vec::new(),
                quotients: Vec::new(),
            })
        })
    }

    /// `name vN`.
    pub fn id(&self) -> String {
        format!("{} v{}", self.info.name, self.info.version)
    }

    /// The entry for `quantity` in `group` (a sex-specific one when `sex`
    /// is given and the table has it, else both sexes pooled).
    pub fn entry(&self, quantity: Quantity, group: Group) -> Option<&NormEntry> {
        let exact = |g: Group| {
            self.entries
                .iter()
                .find(|e| e.quantity == quantity && e.group == g)
        };
        group
            .sex
            .and_then(|_| exact(group))
            .or_else(|| exact(Group { sex: None, ..group }))
    }

    /// The norm of `quotient` of `quantity` among people of `age_group`.
    pub fn quotient(
        &self,
        quotient: ConditionQuotient,
        quantity: Quantity,
        age_group: AgeGroup,
    ) -> Option<&QuotientNorm> {
        self.quotients
            .iter()
            .find(|n| n.quotient == quotient && n.quantity == quantity && n.age_group == age_group)
    }

    /// The repeat study's figures for `quantity`.
    pub fn repeat(&self, quantity: Quantity) -> Option<&Repeatability> {
        self.repeatability.iter().find(|r| r.quantity == quantity)
    }
}

mod change;
mod group;
mod mixed;
mod person;
mod quotient;
mod result;
mod sex_shift;
mod standing;
pub use change::{
    Change, MAX_VISIT_TRIALS, TrialEstimates, VisitComparison, VisitMean, VisitTrials,
    compare_visits, condition_words,
};
pub use group::{
    Covariate, Effect, EffectEstimate, GroupEffects, GroupError, GroupTrial, MAX_GROUP_TRIALS,
    MIN_GROUP_SUBJECTS, QuantityEffects, group_effects,
};
pub use mixed::{MixedFit, MixedRow, fit_mixed};
pub use person::{
    CONDITIONS, ConditionMean, ConditionTrial, MAX_SESSION_FITS, PERSON_QUANTITIES,
    POOR_TRIAL_RULE, PersonCondition, PersonQuotient, PersonSession, person_session,
};
pub use quotient::{
    ConditionKey, ConditionQuotient, QuotientCoverage, QuotientNorm, QuotientPlacement,
    quotient_coverage, quotient_norms,
};
pub use result::FitResult;
pub use sex_shift::{SexShift, SexedEntry};
pub use standing::{
    Offered, OfferedParameters, Placeable, REFERENCE_TRIAL_S, ReferenceQuery, Standing,
    StandingEntry,
};

impl NormEntry {
    /// The predictive band and the standing of a value that is the mean of
    /// `trials` trials (spec: per-subject means, widened or narrowed by the
    /// within-subject spread for a different number of trials).
    pub fn place(&self, value: f64, trials: usize) -> Option<stats::Placement> {
        stats::place(self, value, trials)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measures::PlanarMeasures;

    fn panel(area: f64) -> PlanarMeasures {
        PlanarMeasures {
            ellipse_area_95_mm2: area,
            mean_velocity_mm_s: 8.0,
            path_length_mm: 480.0,
            rms_ap_mm: 4.0,
            rms_ml_mm: 2.0,
            range_ap_mm: 20.0,
            range_ml_mm: 10.0,
            mean_frequency_hz: 0.22,
        }
    }

    #[test]
    fn the_bundled_table_covers_every_group_and_reads_in_order() {
        let t = NormsTable::from_json(BUNDLED_JSON).unwrap();
        assert_eq!(t.id(), "bds v1");
        assert_eq!(NormsTable::bundled().entries.len(), t.entries.len());
        for q in Quantity::REFERENCED {
            for vision in [Vision::Open, Vision::Closed] {
                for surface in [Surface::Firm, Surface::Foam] {
                    let g = Group {
                        age_group: AgeGroup::Young,
                        vision,
                        surface,
                        sex: None,
                    };
                    let e = t.entry(q, g).unwrap_or_else(|| panic!("{q} {g:?}"));
                    assert!(e.p5 < e.p50 && e.p50 < e.p95, "{q}");
                    assert!(e.n_subjects >= 10 && e.sd > 0.0 && e.within_sd > 0.0);
                }
            }
        }
        for q in Quantity::ALL {
            assert!(t.repeat(q).is_some(), "{q}: no repeat study");
        }
        // Older adults: the 2-D panel only.
        let old = Group {
            age_group: AgeGroup::Old,
            vision: Vision::Open,
            surface: Surface::Firm,
            sex: Some(Sex::Male),
        };
        assert!(t.entry(Quantity::MeanVelocityMmS, old).is_some());
        assert!(t.entry(Quantity::KpOverMgh, old).is_none());
        // Old men are too few for their own group: the pooled one answers.
        assert_eq!(
            t.entry(Quantity::MeanVelocityMmS, old).unwrap().group.sex,
            None
        );
    }

    #[test]
    fn a_value_at_the_groups_median_is_at_the_50th_percentile() {
        let t = NormsTable::bundled();
        let g = Group {
            age_group: AgeGroup::Young,
            vision: Vision::Open,
            surface: Surface::Firm,
            sex: None,
        };
        let e = t.entry(Quantity::EllipseArea95Mm2, g).unwrap();
        let query = ReferenceQuery {
            age: Some(30.0),
            ..ReferenceQuery::default()
        };
        let p = panel(e.p50);
        let s = t
            .standing(
                &query,
                &Placeable {
                    planar: Some(&p),
                    fit: None,
                    trials: 3,
                    duration_s: Some(60.0),
                },
            )
            .unwrap();
        let area = s.get(Quantity::EllipseArea95Mm2).unwrap();
        assert!((area.percentile - 50.0).abs() < 0.1, "{}", area.percentile);
        // With three trials, the stated P5–P95 is the table's.
        assert!((area.p95 / e.p95 - 1.0).abs() < 1e-3);
        assert!(s.notes.iter().any(|n| n.contains("eyes open assumed")));
        assert!(s.group.contains("young adults"));
    }

    #[test]
    fn an_old_man_is_placed_against_the_shifted_womens_group_and_says_so() {
        let t = NormsTable::bundled();
        let p = panel(200.0);
        let what = Placeable {
            planar: Some(&p),
            fit: None,
            trials: 1,
            duration_s: Some(60.0),
        };
        // Old men are too few for their own group: each entry is the old
        // women's, shifted by the young groups' sex difference.
        let old = |sex| ReferenceQuery {
            age: Some(75.0),
            sex,
            ..ReferenceQuery::default()
        };
        let man = t.standing(&old(Some(Sex::Male)), &what).unwrap();
        let pooled = t.standing(&old(None), &what).unwrap();
        assert_eq!(man.entries.len(), 3);
        for e in &man.entries {
            assert!(e.group.contains("men"), "{}", e.group);
            let shifted = man.notes.iter().any(|n| {
                n.starts_with(e.quantity.as_str()) && n.contains("women's of that group shifted")
            });
            assert!(shifted, "{:?}", man.notes);
            let other = pooled.get(e.quantity).unwrap();
            assert!(e.percentile != other.percentile);
        }
        assert!(
            !man.notes.iter().any(|n| n.contains("wider group")),
            "{:?}",
            man.notes
        );
    }

    #[test]
    fn no_age_or_an_age_outside_the_reference_places_nothing_and_says_why() {
        let t = NormsTable::bundled();
        let p = panel(200.0);
        let what = Placeable {
            planar: Some(&p),
            fit: None,
            trials: 1,
            duration_s: Some(30.0),
        };
        assert!(t.standing(&ReferenceQuery::default(), &what).is_none());
        let child = ReferenceQuery {
            age: Some(9.0),
            vision: Some(Vision::Open),
            surface: Some(Surface::Firm),
            sex: None,
        };
        let s = t.standing(&child, &what).unwrap();
        assert!(s.entries.is_empty());
        assert!(s.notes[0].contains("covers 18–90 y"), "{:?}", s.notes);
        let adult = ReferenceQuery {
            age: Some(40.0),
            ..child
        };
        let s = t.standing(&adult, &what).unwrap();
        assert!(
            s.notes.iter().any(|n| n.contains("30-s recording")),
            "{:?}",
            s.notes
        );
        assert!(
            ReferenceQuery {
                age: Some(-1.0),
                ..adult
            }
            .check()
            .is_err()
        );
        assert!(
            ReferenceQuery {
                age: Some(f64::NAN),
                ..adult
            }
            .check()
            .is_err()
        );
    }
}
