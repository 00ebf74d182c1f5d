//! A study's group effects as a table: one row per quantity and effect
//! (`swayfit group --out effects.csv`).

use crate::norms::GroupEffects;

/// The columns of the effects CSV, in order.
pub const EFFECT_COLUMNS: [&str; 12] = [
    "quantity",
    "effect",
    "ratio",
    "ratio_lo_95",
    "ratio_hi_95",
    "df",
    "n_subjects",
    "n_trials",
    "reference",
    "between_subject_sd_log",
    "condition_sd_log",
    "within_subject_sd_log",
];

/// The effects as CSV.
pub fn effects_csv(g: &GroupEffects) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(EFFECT_COLUMNS)?;
    for q in &g.quantities {
        for e in &q.effects {
            w.write_record([
                q.quantity.as_str().to_string(),
                e.effect.clone(),
                e.ratio.to_string(),
                e.lo.to_string(),
                e.hi.to_string(),
                e.df.to_string(),
                q.n_subjects.to_string(),
                q.n_trials.to_string(),
                q.reference.to_string(),
                q.between_subject_sd.to_string(),
                q.condition_sd.to_string(),
                q.within_subject_sd.to_string(),
            ])?;
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}
