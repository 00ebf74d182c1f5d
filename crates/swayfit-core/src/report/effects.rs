//! A study's group effects as a table: one row per quantity and effect
//! (`swayfit group --out effects.csv`).

use super::table::Cell;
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

/// One row per quantity and effect, typed, in [`EFFECT_COLUMNS`]' order:
/// what both the CSV and the spreadsheet's `effects` sheet hold.
pub fn effect_cells(g: &GroupEffects) -> Vec<Vec<Cell>> {
    let mut out = Vec::new();
    for q in &g.quantities {
        for e in &q.effects {
            let n = |v: f64| Cell::Number(Some(v).filter(|v| v.is_finite()));
            out.push(vec![
                Cell::Text(q.quantity.as_str().to_string()),
                Cell::Text(e.effect.clone()),
                n(e.ratio),
                n(e.lo),
                n(e.hi),
                n(e.df),
                n(q.n_subjects as f64),
                n(q.n_trials as f64),
                Cell::Text(q.reference.to_string()),
                n(q.between_subject_sd),
                n(q.condition_sd),
                n(q.within_subject_sd),
            ]);
        }
    }
    out
}

/// The effects as CSV.
pub fn effects_csv(g: &GroupEffects) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(EFFECT_COLUMNS)?;
    for row in effect_cells(g) {
        w.write_record(row.iter().map(Cell::to_csv))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}
