//! Building a reference table from observations (one per trial), the
//! repeat study over the same observations, and the leave-one-subject-out
//! check that the stated P5–P95 ranges hold 90 % of new subjects.

use super::stats::{self, round5};
use super::{
    AgeGroup, Group, NormEntry, NormsTable, Quantity, Repeatability, Scale, Sex, SexedEntry,
    Surface, TableInfo, Vision,
};
use std::collections::BTreeMap;

/// Fewest subjects a sex-specific group needs to be tabulated on its own.
pub const MIN_SUBJECTS_PER_SEX: usize = 30;

/// One trial: who, in which condition, and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub subject: String,
    /// None: age unknown (the observation serves the repeat study only).
    pub age_group: Option<AgeGroup>,
    pub sex: Option<Sex>,
    pub vision: Vision,
    pub surface: Surface,
    pub values: BTreeMap<Quantity, f64>,
}

/// Everything a table is made of: the measures' observations (the 2-D
/// panel), the parameters' (from fits) and what the table says of them.
#[derive(Debug, Clone)]
pub struct BuildInput {
    pub info: TableInfo,
    pub measures: Vec<Observation>,
    pub parameters: Vec<Observation>,
}

impl BuildInput {
    /// The observations a quantity's entries come from.
    fn observations(&self, q: Quantity) -> &[Observation] {
        if q.is_parameter() {
            &self.parameters
        } else {
            &self.measures
        }
    }

    /// Each quantity's scale: parameters on log (positive, multiplicative
    /// errors, as their intervals are); a measure on log where that makes
    /// its per-subject means less skewed.
    pub fn scales(&self) -> BTreeMap<Quantity, Scale> {
        Quantity::ALL
            .iter()
            .map(|&q| {
                let scale = if q.is_parameter() {
                    Scale::Log
                } else {
                    let means: Vec<f64> = cells(self.observations(q), q, Scale::Linear, None)
                        .values()
                        .map(|v| stats::mean(v))
                        .collect();
                    stats::choose_scale(&means)
                };
                (q, scale)
            })
            .collect()
    }
}

/// A subject × condition cell's key.
type CellKey = (String, Vision, Surface);

/// The values of `q` on `scale`, per subject × condition, of the
/// observations in `group` (all when none); values that have no place on
/// the scale are left out.
fn cells(
    obs: &[Observation],
    q: Quantity,
    scale: Scale,
    group: Option<Group>,
) -> BTreeMap<CellKey, Vec<f64>> {
    let mut out: BTreeMap<CellKey, Vec<f64>> = BTreeMap::new();
    for o in obs {
        if let Some(g) = group
            && (o.age_group != Some(g.age_group)
                || o.vision != g.vision
                || o.surface != g.surface
                || (g.sex.is_some() && o.sex != g.sex))
        {
            continue;
        }
        if let Some(x) = o.values.get(&q).and_then(|v| scale.to_scale(*v)) {
            out.entry((o.subject.clone(), o.vision, o.surface))
                .or_default()
                .push(x);
        }
    }
    out
}

/// Every group a table has: age group × vision × surface, both sexes
/// pooled and (measures) each sex.
fn groups(with_sex: bool) -> Vec<Group> {
    let mut out = Vec::new();
    for age_group in [AgeGroup::Young, AgeGroup::Old] {
        for vision in [Vision::Open, Vision::Closed] {
            for surface in [Surface::Firm, Surface::Foam] {
                let sexes: &[Option<Sex>] = if with_sex {
                    &[None, Some(Sex::Female), Some(Sex::Male)]
                } else {
                    &[None]
                };
                for &sex in sexes {
                    out.push(Group {
                        age_group,
                        vision,
                        surface,
                        sex,
                    });
                }
            }
        }
    }
    out
}

/// One entry, or none when the group is too small.
fn entry(obs: &[Observation], q: Quantity, scale: Scale, group: Group) -> Option<NormEntry> {
    let per_subject: Vec<Vec<f64>> = cells(obs, q, scale, Some(group)).into_values().collect();
    let s = stats::summarise(&per_subject)?;
    if group.sex.is_some() && s.n_subjects < MIN_SUBJECTS_PER_SEX {
        return None;
    }
    let mut e = NormEntry {
        quantity: q,
        group,
        scale,
        n_subjects: s.n_subjects,
        n_trials: s.n_trials,
        trials_per_subject: round5(s.trials_per_subject),
        mean: round5(s.mean),
        sd: round5(s.sd),
        within_sd: round5(s.within_sd),
        p5: 0.0,
        p50: 0.0,
        p95: 0.0,
    };
    let k = e.trials_per_subject.round().max(1.0) as usize;
    let band = stats::place(&e, scale.from_scale(e.mean), k)?;
    e.p5 = round5(band.p5);
    e.p50 = round5(band.p50);
    e.p95 = round5(band.p95);
    Some(e)
}

fn entries(input: &BuildInput, scales: &BTreeMap<Quantity, Scale>) -> Vec<NormEntry> {
    let mut out = Vec::new();
    for q in Quantity::REFERENCED {
        let scale = scales.get(&q).copied().unwrap_or(Scale::Linear);
        for g in groups(!q.is_parameter()) {
            out.extend(entry(input.observations(q), q, scale, g));
        }
    }
    out
}

/// The repeat study: per quantity, the pooled within-cell SD of single
/// trials, the ICC(1) over subject × condition cells and the MDC95.
pub fn repeatability(
    obs: &[Observation],
    quantities: &[Quantity],
    scales: &BTreeMap<Quantity, Scale>,
) -> Vec<Repeatability> {
    let mut out = Vec::new();
    for &q in quantities {
        let scale = scales.get(&q).copied().unwrap_or(Scale::Log);
        let c = cells(obs, q, scale, None);
        let repeated: Vec<&Vec<f64>> = c.values().filter(|v| v.len() >= 2).collect();
        let (Some(within), Some(icc)) =
            (stats::pooled_within_sd(&repeated), stats::icc1(&repeated))
        else {
            continue;
        };
        let subjects: std::collections::BTreeSet<&String> = c
            .iter()
            .filter(|(_, v)| v.len() >= 2)
            .map(|((s, _, _), _)| s)
            .collect();
        out.push(Repeatability {
            quantity: q,
            scale,
            n_subjects: subjects.len(),
            n_cells: repeated.len(),
            n_trials: repeated.iter().map(|v| v.len()).sum(),
            within_sd: round5(within),
            icc: round5(icc),
            mdc95: round5(1.96 * std::f64::consts::SQRT_2 * within),
        });
    }
    out
}

/// The table of `input`: entries of every referenced quantity, and the
/// repeat study of every quantity.
pub fn build_table(input: &BuildInput) -> NormsTable {
    let scales = input.scales();
    let measures: Vec<Quantity> = Quantity::ALL
        .into_iter()
        .filter(|q| !q.is_parameter())
        .collect();
    let parameters: Vec<Quantity> = Quantity::ALL
        .into_iter()
        .filter(|q| q.is_parameter())
        .collect();
    let mut repeat = repeatability(&input.measures, &measures, &scales);
    repeat.extend(repeatability(&input.parameters, &parameters, &scales));
    let mut quotients = super::quotient_norms(&input.measures, &measures);
    quotients.extend(super::quotient_norms(
        &input.parameters,
        &[Quantity::KpOverMgh, Quantity::KdOverMghS, Quantity::DelayS],
    ));
    NormsTable {
        info: input.info.clone(),
        entries: entries(input, &scales),
        repeatability: repeat,
        quotients,
    }
}

/// How often held-out subjects fall inside the stated P5–P95 range.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Coverage {
    pub quantity: Option<Quantity>,
    /// Held-out subjects' means of their trials in a condition (the kind of
    /// value the table's P5–P95 is for).
    pub means_inside: usize,
    pub means: usize,
    /// Held-out single trials, placed in the band for one trial.
    pub trials_inside: usize,
    pub trials: usize,
    /// Held-out people of a sex their group has no entry for, placed
    /// against the other sex's entry shifted (sex_shift.rs), and how the
    /// same values fared against both sexes pooled.
    pub shifted: ShiftedCoverage,
}

/// The coverage of shifted entries, beside that of the pooled ones they replace.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShiftedCoverage {
    pub means: usize,
    pub means_inside: usize,
    pub pooled_means_inside: usize,
    pub trials: usize,
    pub trials_inside: usize,
    pub pooled_trials_inside: usize,
}

impl Coverage {
    pub fn means_share(&self) -> f64 {
        self.means_inside as f64 / self.means.max(1) as f64
    }
    pub fn trials_share(&self) -> f64 {
        self.trials_inside as f64 / self.trials.max(1) as f64
    }
}

/// Leave one subject out: for each subject, the table built without them
/// places their values; per referenced quantity, the shares inside P5–P95.
pub fn leave_one_subject_out(input: &BuildInput) -> Vec<Coverage> {
    let scales = input.scales();
    let mut out: BTreeMap<Quantity, Coverage> = BTreeMap::new();
    let subjects: std::collections::BTreeSet<String> = input
        .measures
        .iter()
        .chain(&input.parameters)
        .map(|o| o.subject.clone())
        .collect();
    for s in &subjects {
        let without = BuildInput {
            measures: input
                .measures
                .iter()
                .filter(|o| &o.subject != s)
                .cloned()
                .collect(),
            parameters: input
                .parameters
                .iter()
                .filter(|o| &o.subject != s)
                .cloned()
                .collect(),
            ..input.clone()
        };
        let table = NormsTable {
            info: TableInfo::default(),
            entries: entries(&without, &scales),
            repeatability: Vec::new(),
            quotients: Vec::new(),
        };
        for q in Quantity::REFERENCED {
            let held: Vec<&Observation> = input
                .observations(q)
                .iter()
                .filter(|o| &o.subject == s)
                .collect();
            let cov = out.entry(q).or_insert_with(|| Coverage {
                quantity: Some(q),
                ..Coverage::default()
            });
            place_held_out(&table, q, &held, cov);
        }
    }
    out.into_values().collect()
}

/// One held-out subject's trials of `q`, per condition, against `table`.
fn place_held_out(table: &NormsTable, q: Quantity, held: &[&Observation], cov: &mut Coverage) {
    let mut by_condition: BTreeMap<(Vision, Surface), Vec<&Observation>> = BTreeMap::new();
    for o in held {
        by_condition
            .entry((o.vision, o.surface))
            .or_default()
            .push(o);
    }
    for ((vision, surface), trials) in by_condition {
        let first = trials[0];
        let Some(age_group) = first.age_group else {
            continue;
        };
        let group = Group {
            age_group,
            vision,
            surface,
            sex: first.sex,
        };
        let Some(sexed) = table.sexed_entry(q, group) else {
            continue;
        };
        let e = match &sexed {
            SexedEntry::Table(e) | SexedEntry::Pooled(e) => *e,
            SexedEntry::Shifted(e, _) => e,
        };
        let scaled: Vec<f64> = trials
            .iter()
            .filter_map(|o| o.values.get(&q).and_then(|v| e.scale.to_scale(*v)))
            .collect();
        if scaled.is_empty() {
            continue;
        }
        let (means_inside, trials_inside) = inside_band(e, &scaled);
        cov.means += 1;
        cov.means_inside += means_inside;
        cov.trials += scaled.len();
        cov.trials_inside += trials_inside;
        // The same people against both sexes pooled, as they were placed
        // before the shift.
        if let (SexedEntry::Shifted(..), Some(pooled)) =
            (&sexed, table.entry(q, Group { sex: None, ..group }))
        {
            let (pooled_means, pooled_trials) = inside_band(pooled, &scaled);
            let s = &mut cov.shifted;
            s.means += 1;
            s.trials += scaled.len();
            s.means_inside += means_inside;
            s.trials_inside += trials_inside;
            s.pooled_means_inside += pooled_means;
            s.pooled_trials_inside += pooled_trials;
        }
    }
}

/// Whether the mean of `scaled` (1 or 0) and how many of its single
/// values fall inside `e`'s P5–P95 band for that many trials.
fn inside_band(e: &NormEntry, scaled: &[f64]) -> (usize, usize) {
    let inside = |v: f64, k: usize| {
        e.place(v, k)
            .is_some_and(|p| (5.0..=95.0).contains(&p.percentile))
    };
    let mean = usize::from(inside(
        e.scale.from_scale(stats::mean(scaled)),
        scaled.len(),
    ));
    let singles = scaled
        .iter()
        .filter(|x| inside(e.scale.from_scale(**x), 1))
        .count();
    (mean, singles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_xoshiro::Xoshiro256PlusPlus;
    use rand_xoshiro::rand_core::{Rng, SeedableRng};

    /// Standard normal by Box–Muller.
    fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
        let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let v = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// Subjects with a log-normal level (between SD 0.4) and trials around
    /// it (within SD 0.2), three per condition.
    fn synthetic(subjects: usize, seed: u64) -> BuildInput {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut measures = Vec::new();
        for s in 0..subjects {
            let level = 3.0 + 0.4 * normal(&mut rng);
            for vision in [Vision::Open, Vision::Closed] {
                for _ in 0..3 {
                    let v = (level + 0.2 * normal(&mut rng)).exp();
                    measures.push(Observation {
                        subject: format!("S{s}"),
                        age_group: Some(AgeGroup::Young),
                        sex: Some(if s % 2 == 0 { Sex::Female } else { Sex::Male }),
                        vision,
                        surface: Surface::Firm,
                        values: [(Quantity::EllipseArea95Mm2, v)].into_iter().collect(),
                    });
                }
            }
        }
        BuildInput {
            info: TableInfo::default(),
            measures,
            parameters: Vec::new(),
        }
    }

    #[test]
    fn a_lognormal_population_is_tabulated_on_the_log_scale_with_its_spreads() {
        let input = synthetic(400, 1);
        let table = build_table(&input);
        let g = Group {
            age_group: AgeGroup::Young,
            vision: Vision::Open,
            surface: Surface::Firm,
            sex: None,
        };
        let e = table.entry(Quantity::EllipseArea95Mm2, g).unwrap();
        assert_eq!(e.scale, Scale::Log);
        assert_eq!(e.n_subjects, 400);
        assert!((e.mean - 3.0).abs() < 0.06, "{}", e.mean);
        // SD of means of 3: √(0.16 + 0.04/3) = 0.416.
        assert!((e.sd - 0.416).abs() < 0.04, "{}", e.sd);
        assert!((e.within_sd - 0.2).abs() < 0.015, "{}", e.within_sd);
        // Sex groups of 200 are tabulated on their own.
        let women = table.entry(
            Quantity::EllipseArea95Mm2,
            Group {
                sex: Some(Sex::Female),
                ..g
            },
        );
        assert_eq!(women.unwrap().group.sex, Some(Sex::Female));
        let r = table.repeat(Quantity::EllipseArea95Mm2).unwrap();
        // ICC = 0.16 / (0.16 + 0.04) = 0.8.
        assert!((r.icc - 0.8).abs() < 0.05, "{}", r.icc);
    }

    #[test]
    fn held_out_subjects_fall_inside_p5_p95_nine_times_in_ten() {
        let input = synthetic(300, 2);
        let cov = leave_one_subject_out(&input);
        let c = cov
            .iter()
            .find(|c| c.quantity == Some(Quantity::EllipseArea95Mm2))
            .unwrap();
        assert_eq!(c.means, 600);
        assert!((c.means_share() - 0.9).abs() < 0.035, "{}", c.means_share());
        assert!(
            (c.trials_share() - 0.9).abs() < 0.025,
            "{}",
            c.trials_share()
        );
    }

    #[test]
    fn the_same_observations_give_the_same_table() {
        let a = serde_json::to_string(&build_table(&synthetic(50, 3))).unwrap();
        let b = serde_json::to_string(&build_table(&synthetic(50, 3))).unwrap();
        assert_eq!(a, b);
    }
}
