//! A result placed in its reference group: percentile and z-score per
//! quantity, with the group, its size and the table named.

use super::{
    AgeGroup, Group, MAX_AGE, NormsTable, Quantity, Scale, Sex, SexShift, SexedEntry, Surface,
    Vision,
};
use crate::fit::{FitReport, Method};
use crate::measures::PlanarMeasures;
use crate::recording::Axis;
use serde::{Deserialize, Serialize};

/// Length of the reference's trials, s (the database records 60 s).
pub const REFERENCE_TRIAL_S: f64 = 60.0;

/// Who the person is and how they stood, as far as a reference needs it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ReferenceQuery {
    /// Age, years.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub age: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sex: Option<Sex>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vision: Option<Vision>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<Surface>,
}

impl ReferenceQuery {
    /// Nothing was said: no standing is computed.
    pub fn is_empty(&self) -> bool {
        *self == ReferenceQuery::default()
    }

    /// An age that is no age is refused (`None`: fine).
    pub fn check(&self) -> Result<(), String> {
        match self.age {
            Some(a) if !(a.is_finite() && (0.0..=MAX_AGE).contains(&a)) => {
                Err(format!("age must be in years, 0 to {MAX_AGE}; got {a}"))
            }
            _ => Ok(()),
        }
    }
}

/// Where a result stands in its reference group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({
    "group": "young adults (18–59 y), women, eyes open, firm surface", "table": "bds v1",
    "source": "Human Balance Evaluation Database (Santos & Duarte 2016)",
    "entries": [{"quantity": "kp_over_mgh", "value": 1.49, "trials": 1, "percentile": 41.0, "z": -0.2,
        "p5": 1.21, "p50": 1.52, "p95": 1.91, "n_subjects": 14,
        "group": "young adults (18–59 y), eyes open, firm surface", "basis": "swayfit spectral fits"}],
    "notes": []})))]
pub struct Standing {
    /// The group asked for.
    pub group: String,
    /// The table, `name vN`.
    pub table: String,
    pub source: String,
    /// One per quantity that has a reference for this group.
    pub entries: Vec<StandingEntry>,
    /// What was assumed, and what has no reference here and why.
    pub notes: Vec<String>,
}

/// One quantity placed in its group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"quantity": "mean_velocity_mm_s", "value": 6.2, "trials": 1,
    "percentile": 21.5, "z": -0.80, "p5": 4.83, "p50": 7.78, "p95": 12.5, "n_subjects": 56,
    "group": "young adults (18–59 y), women, eyes open, firm surface",
    "basis": "the database authors' COParea, COPvelo and COPmfreq"})))]
pub struct StandingEntry {
    pub quantity: Quantity,
    /// The person's value, in the quantity's units.
    pub value: f64,
    /// Trials the value is the mean (or joint fit) of.
    pub trials: usize,
    /// Predictive percentile in the group, 0–100.
    pub percentile: f64,
    /// (value − group mean) / group SD, on the reference's scale (log for
    /// skewed quantities), for a value of `trials` trials.
    pub z: f64,
    /// The group's predictive 5th, 50th and 95th percentiles for a value of
    /// `trials` trials, in the quantity's units.
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    /// Subjects in the reference group.
    pub n_subjects: usize,
    /// The reference group it was placed in (sexes pooled when the group
    /// of one sex is too small; young adults only for parameters).
    pub group: String,
    /// What the reference values are.
    pub basis: String,
}

/// The values a result offers for placing.
pub struct Placeable<'a> {
    pub planar: Option<&'a PlanarMeasures>,
    /// The fit, when there is one.
    pub fit: Option<&'a FitReport>,
    pub trials: usize,
    /// Mean length of the trials, s.
    pub duration_s: Option<f64>,
}

/// Values offered for placing, each with the number of trials it is the
/// mean of: the 2-D measures and, from a fit, the parameters.
#[derive(Debug, Clone, Default)]
pub struct Offered {
    pub measures: Vec<(Quantity, f64, usize)>,
    pub parameters: Option<OfferedParameters>,
    /// Mean length of the trials, s.
    pub duration_s: Option<f64>,
}

/// A fit's parameters offered for placing, with what decides whether the
/// reference's (AP spectral fits) compare.
#[derive(Debug, Clone)]
pub struct OfferedParameters {
    pub values: Vec<(Quantity, f64, usize)>,
    pub axis: Option<Axis>,
    pub method: Method,
}

fn panel_values(p: &PlanarMeasures) -> [(Quantity, f64); 3] {
    [
        (Quantity::EllipseArea95Mm2, p.ellipse_area_95_mm2),
        (Quantity::MeanVelocityMmS, p.mean_velocity_mm_s),
        (Quantity::MeanFrequencyHz, p.mean_frequency_hz),
    ]
}

fn parameter_values(r: &FitReport) -> [(Quantity, f64); 3] {
    [
        (Quantity::KpOverMgh, r.kp_over_mgh),
        (Quantity::KdOverMghS, r.kd_over_mgh),
        (Quantity::DelayS, r.params.delay),
    ]
}

/// The group every entry comes from, or each distinct one (`; `-joined) when
/// some entries come from a wider group: never a sex over pooled rows.
fn groups_label(entries: &[StandingEntry], asked: String) -> String {
    let mut distinct: Vec<&str> = Vec::new();
    for e in entries {
        if !distinct.contains(&e.group.as_str()) {
            distinct.push(&e.group);
        }
    }
    match distinct.as_slice() {
        [] => asked,
        _ => distinct.join("; "),
    }
}

impl NormsTable {
    /// `what` placed in the group `query` names; none when nothing was said
    /// of the person.
    pub fn standing(&self, query: &ReferenceQuery, what: &Placeable<'_>) -> Option<Standing> {
        let one = |(q, v): (Quantity, f64)| (q, v, what.trials);
        self.standing_of(
            query,
            &Offered {
                measures: what
                    .planar
                    .map_or_else(Vec::new, |p| panel_values(p).into_iter().map(one).collect()),
                parameters: what.fit.map(|r| OfferedParameters {
                    values: parameter_values(r).into_iter().map(one).collect(),
                    axis: r.axis,
                    method: r.method,
                }),
                duration_s: what.duration_s,
            },
        )
    }

    /// `what`'s values, each of its own number of trials, placed in the
    /// group `query` names (a person's condition means: person.rs).
    pub fn standing_of(&self, query: &ReferenceQuery, what: &Offered) -> Option<Standing> {
        if query.is_empty() {
            return None;
        }
        let mut notes = Vec::new();
        let vision = query.vision.unwrap_or_else(|| {
            notes.push(
                "vision not given: eyes open assumed (pass vision=closed for eyes closed)".into(),
            );
            Vision::Open
        });
        let surface = query.surface.unwrap_or_else(|| {
            notes.push("surface not given: firm assumed (pass surface=foam for a foam pad)".into());
            Surface::Firm
        });
        let Some(age) = query.age else {
            notes.push(
                "age not given: pass age (years) to be placed against people of that age".into(),
            );
            return Some(self.empty_standing("no group (age not given)".into(), notes));
        };
        let Some(age_group) = AgeGroup::of_age(age) else {
            notes.push(format!(
                "no reference for age {age} y: the reference covers {}–{} y",
                super::MIN_REFERENCE_AGE,
                super::MAX_REFERENCE_AGE
            ));
            return Some(self.empty_standing(format!("age {age} y"), notes));
        };
        let group = Group {
            age_group,
            vision,
            surface,
            sex: query.sex,
        };
        let mut values = what.measures.clone();
        if !values.is_empty()
            && let Some(d) = what.duration_s
            && (d - REFERENCE_TRIAL_S).abs() > 0.2 * REFERENCE_TRIAL_S
        {
            notes.push(format!(
                "the reference trials last {REFERENCE_TRIAL_S} s; area and velocity depend on the record's length, so a {d:.0}-s recording compares only roughly"
            ));
        }
        if let Some(p) = &what.parameters {
            self.parameters_placeable(p, group, &mut values, &mut notes);
        }
        let entries: Vec<StandingEntry> = values
            .into_iter()
            .filter_map(|(q, v, k)| self.place(q, v, group, k, &mut notes))
            .collect();
        let asked = group.describe();
        let pooled: Vec<String> = entries
            .iter()
            .filter(|e| e.group != asked)
            .map(|e| e.quantity.to_string())
            .collect();
        if !pooled.is_empty() {
            notes.push(format!(
                "{} placed in a wider group than asked ({asked}): too few of that group in the reference; each entry names its own group",
                pooled.join(", ")
            ));
        }
        let unshifted: Vec<String> = entries
            .iter()
            .filter(|e| {
                group.sex.is_some() && e.group != asked && self.sex_shift(e.quantity).is_none()
            })
            .map(|e| e.quantity.to_string())
            .collect();
        if !unshifted.is_empty() {
            notes.push(format!(
                "{}: no sex difference can be estimated (no group of the reference has both sexes' entries), so both sexes are pooled",
                unshifted.join(", ")
            ));
        }
        Some(Standing {
            group: groups_label(&entries, asked),
            table: self.id(),
            source: self.info.source.clone(),
            entries,
            notes,
        })
    }

    /// The fit's parameters, when they are comparable with the reference's
    /// (AP, with a reference for this age), with notes where not.
    fn parameters_placeable(
        &self,
        p: &OfferedParameters,
        group: Group,
        values: &mut Vec<(Quantity, f64, usize)>,
        notes: &mut Vec<String>,
    ) {
        if p.axis == Some(Axis::Ml) {
            notes.push("the parameter reference is of anterior–posterior fits: an ML fit's parameters are not placed".into());
            return;
        }
        if self.entry(Quantity::KpOverMgh, group).is_none() {
            notes.push(format!(
                "no model-parameter reference for {}: {}",
                group.describe(),
                self.info.parameters_basis
            ));
            return;
        }
        if p.method != Method::Spectral {
            notes.push("the parameter reference comes from spectral fits: a measures-method estimate compares only roughly".into());
        }
        values.extend(p.values.iter().copied());
    }

    /// `value` placed in `group`'s entry for `q` — for a sex the group
    /// lacks, the other sex's shifted, said in `notes` (sex_shift.rs).
    fn place(
        &self,
        q: Quantity,
        value: f64,
        group: Group,
        trials: usize,
        notes: &mut Vec<String>,
    ) -> Option<StandingEntry> {
        let sexed = self.sexed_entry(q, group)?;
        let e = match &sexed {
            SexedEntry::Table(e) | SexedEntry::Pooled(e) => *e,
            SexedEntry::Shifted(e, _) => e,
        };
        if let SexedEntry::Shifted(_, shift) = &sexed {
            notes.push(shifted_note(q, group, e.scale, shift));
        }
        let p = e.place(value, trials.max(1))?;
        Some(StandingEntry {
            quantity: q,
            value,
            trials: trials.max(1),
            percentile: p.percentile,
            z: p.z,
            p5: p.p5,
            p50: p.p50,
            p95: p.p95,
            n_subjects: e.n_subjects,
            group: e.group.describe(),
            basis: if q.is_parameter() {
                self.info.parameters_basis.clone()
            } else {
                self.info.measures_basis.clone()
            },
        })
    }

    fn empty_standing(&self, group: String, notes: Vec<String>) -> Standing {
        Standing {
            group,
            table: self.id(),
            source: self.info.source.clone(),
            entries: Vec::new(),
            notes,
        }
    }
}

/// What a shifted entry is, in words.
fn shifted_note(q: Quantity, group: Group, scale: Scale, shift: &SexShift) -> String {
    let (toward, from) = match group.sex {
        Some(Sex::Female) => (-shift.men_minus_women, "men's"),
        _ => (shift.men_minus_women, "women's"),
    };
    let size = match scale {
        Scale::Log => format!(
            "×{:.3} (95 % ×/÷ {:.3})",
            toward.exp(),
            (1.96 * shift.se).exp()
        ),
        Scale::Linear => format!("{toward:+.4} ± {:.4}", 1.96 * shift.se),
    };
    format!(
        "{q}: the reference has no {} entry of its own, so it is the {from} of that group shifted by the sex difference of the {} groups that have both sexes ({size}), assumed the same here",
        group.describe(),
        shift.groups
    )
}

impl Standing {
    /// The entry of `q`, if placed.
    pub fn get(&self, q: Quantity) -> Option<&StandingEntry> {
        self.entries.iter().find(|e| e.quantity == q)
    }
}
