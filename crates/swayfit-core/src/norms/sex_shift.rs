//! A man or a woman in a group the table keeps only for the other sex (old
//! men in the bundled table: 16 of 76): the other sex's entry shifted by the
//! sex difference, estimated across the groups that have both sexes'
//! entries (docs/norms.md). Where no group has both (the parameters), no
//! shift is estimated and the person is placed against both sexes pooled,
//! which the standing says.

use super::{Group, NormEntry, NormsTable, Quantity, Sex, stats};

/// The difference men − women of a quantity's group means, on its scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SexShift {
    /// Men's mean − women's, inverse-variance weighted over the groups.
    pub men_minus_women: f64,
    /// Its standard error (from the groups' own SEs of the difference).
    pub se: f64,
    /// Groups that have both sexes' entries.
    pub groups: usize,
}

/// What placing a person of a given sex took.
#[derive(Debug, Clone, PartialEq)]
pub enum SexedEntry<'a> {
    /// The table's own entry (the sex's, or pooled when none was asked).
    Table(&'a NormEntry),
    /// The other sex's entry of the group, shifted.
    Shifted(NormEntry, SexShift),
    /// Both sexes pooled: no shift can be estimated for the quantity.
    Pooled(&'a NormEntry),
}

impl NormsTable {
    /// The sex difference of `quantity` across the groups that have both
    /// sexes' entries (none when no group has).
    pub fn sex_shift(&self, quantity: Quantity) -> Option<SexShift> {
        let (mut sum_w, mut sum_wd, mut groups) = (0.0, 0.0, 0usize);
        for men in self
            .entries
            .iter()
            .filter(|e| e.quantity == quantity && e.group.sex == Some(Sex::Male))
        {
            let women_group = Group {
                sex: Some(Sex::Female),
                ..men.group
            };
            let Some(women) = self
                .entries
                .iter()
                .find(|e| e.quantity == quantity && e.group == women_group)
            else {
                continue;
            };
            let var =
                men.sd.powi(2) / men.n_subjects as f64 + women.sd.powi(2) / women.n_subjects as f64;
            if !(var.is_finite() && var > 0.0) {
                continue;
            }
            sum_w += 1.0 / var;
            sum_wd += (men.mean - women.mean) / var;
            groups += 1;
        }
        (groups > 0).then(|| SexShift {
            men_minus_women: sum_wd / sum_w,
            se: sum_w.recip().sqrt(),
            groups,
        })
    }

    /// The entry a person of `group.sex` is placed against: the table's
    /// own, the other sex's shifted, or both sexes pooled.
    pub fn sexed_entry(&self, quantity: Quantity, group: Group) -> Option<SexedEntry<'_>> {
        let exact = |g: Group| {
            self.entries
                .iter()
                .find(|e| e.quantity == quantity && e.group == g)
        };
        let Some(sex) = group.sex else {
            return exact(group).map(SexedEntry::Table);
        };
        if let Some(e) = exact(group) {
            return Some(SexedEntry::Table(e));
        }
        let other = match sex {
            Sex::Female => Sex::Male,
            Sex::Male => Sex::Female,
        };
        let shifted = exact(Group {
            sex: Some(other),
            ..group
        })
        .zip(self.sex_shift(quantity))
        .map(|(e, shift)| {
            let toward = match sex {
                Sex::Male => shift.men_minus_women,
                Sex::Female => -shift.men_minus_women,
            };
            // The shift's own uncertainty widens the spread a new person
            // is placed in.
            let sd = (e.sd.powi(2) + shift.se.powi(2)).sqrt();
            let mean = e.mean + toward;
            let mut entry = NormEntry {
                group,
                mean,
                sd,
                p50: e.scale.from_scale(mean),
                ..e.clone()
            };
            // The entry's band as the table's are: for a mean of its trials per subject.
            let k = entry.trials_per_subject.round().max(1.0) as usize;
            if let Some(p) = stats::place(&entry, entry.p50, k) {
                (entry.p5, entry.p95) = (p.p5, p.p95);
            }
            SexedEntry::Shifted(entry, shift)
        });
        shifted.or_else(|| exact(Group { sex: None, ..group }).map(SexedEntry::Pooled))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::norms::{AgeGroup, Surface, Vision};

    fn group(age_group: AgeGroup, sex: Option<Sex>) -> Group {
        Group {
            age_group,
            vision: Vision::Open,
            surface: Surface::Firm,
            sex,
        }
    }

    #[test]
    fn an_old_man_is_placed_against_old_women_shifted_by_the_young_groups_sex_difference() {
        let t = NormsTable::bundled();
        let q = Quantity::MeanVelocityMmS;
        // By hand: the four young conditions' men − women, inverse-variance weighted.
        let (mut w, mut wd) = (0.0, 0.0);
        for (v, s) in [
            (Vision::Open, Surface::Firm),
            (Vision::Closed, Surface::Firm),
            (Vision::Open, Surface::Foam),
            (Vision::Closed, Surface::Foam),
        ] {
            let get = |sex| {
                t.entry(
                    q,
                    Group {
                        age_group: AgeGroup::Young,
                        vision: v,
                        surface: s,
                        sex: Some(sex),
                    },
                )
                .unwrap()
            };
            let (m, f) = (get(Sex::Male), get(Sex::Female));
            let var = m.sd.powi(2) / m.n_subjects as f64 + f.sd.powi(2) / f.n_subjects as f64;
            w += 1.0 / var;
            wd += (m.mean - f.mean) / var;
        }
        let shift = t.sex_shift(q).unwrap();
        assert_eq!(shift.groups, 4);
        assert!((shift.men_minus_women - wd / w).abs() < 1e-12);
        assert!(
            shift.men_minus_women > 0.0,
            "men sway faster in this database"
        );
        let women = t.entry(q, group(AgeGroup::Old, Some(Sex::Female))).unwrap();
        let Some(SexedEntry::Shifted(men, _)) =
            t.sexed_entry(q, group(AgeGroup::Old, Some(Sex::Male)))
        else {
            panic!("old men: no shifted entry")
        };
        assert!((men.mean - women.mean - shift.men_minus_women).abs() < 1e-12);
        assert!(men.sd > women.sd && men.p50 > women.p50);
        assert_eq!(
            men.group.describe(),
            "older adults (60 y and over), men, eyes open, firm surface"
        );
    }

    #[test]
    fn a_table_entry_is_used_as_it_is_and_parameters_stay_pooled() {
        let t = NormsTable::bundled();
        let young_man = group(AgeGroup::Young, Some(Sex::Male));
        assert!(matches!(
            t.sexed_entry(Quantity::EllipseArea95Mm2, young_man),
            Some(SexedEntry::Table(e)) if e.group == young_man
        ));
        assert_eq!(t.sex_shift(Quantity::KpOverMgh), None);
        assert!(matches!(
            t.sexed_entry(Quantity::KpOverMgh, young_man),
            Some(SexedEntry::Pooled(e)) if e.group.sex.is_none()
        ));
    }
}
