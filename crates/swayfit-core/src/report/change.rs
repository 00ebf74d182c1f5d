//! Two visits compared, as a table (CSV, one row per condition and
//! quantity) and a page (per condition a table and a figure of the changes
//! inside the band of the minimal detectable change). The numbers are
//! `norms::compare_visits`'; this only spells them.

use super::figures::{self, ChangeMark, FigureError};
use super::page::head;
use super::words::parameter_meaning;
use crate::norms::{Change, Quantity, VisitComparison, condition_words};
use maud::{DOCTYPE, Markup, PreEscaped, html};

/// The columns of the comparison's CSV, in order.
pub const CHANGE_COLUMNS: [&str; 13] = [
    "vision",
    "surface",
    "quantity",
    "unit",
    "first_mean",
    "first_trials",
    "second_mean",
    "second_trials",
    "ratio",
    "ratio_lo_95",
    "ratio_hi_95",
    "mdc_ratio_95",
    "exceeds_mdc",
];

/// A quantity's unit, as the table's header names it.
fn unit(q: Quantity) -> &'static str {
    match q {
        Quantity::EllipseArea95Mm2 => "mm²",
        Quantity::MeanVelocityMmS => "mm/s",
        Quantity::MeanFrequencyHz => "Hz",
        Quantity::KpOverMgh => "1",
        Quantity::KdOverMghS => "s",
        Quantity::DelayS => "s",
        Quantity::Ki => "N·m/deg/s",
        Quantity::Kn => "1",
    }
}

fn optional(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// The comparison as CSV: one row per condition and quantity.
pub fn comparison_csv(c: &VisitComparison) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(CHANGE_COLUMNS)?;
    for ch in &c.changes {
        w.write_record([
            ch.vision
                .map(|v| v.as_str())
                .unwrap_or_default()
                .to_string(),
            ch.surface
                .map(|s| s.as_str())
                .unwrap_or_default()
                .to_string(),
            ch.quantity.as_str().to_string(),
            unit(ch.quantity).to_string(),
            ch.first.mean.to_string(),
            ch.first.trials.to_string(),
            ch.second.mean.to_string(),
            ch.second.trials.to_string(),
            ch.ratio.to_string(),
            optional(ch.lo),
            optional(ch.hi),
            optional(ch.mdc_ratio),
            ch.exceeds_mdc.map(|e| e.to_string()).unwrap_or_default(),
        ])?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// The verdict on one change, in words.
fn verdict(ch: &Change) -> Markup {
    html! {
        @match ch.exceeds_mdc {
            Some(true) => span.flag { "exceeds the MDC" },
            Some(false) => "within the MDC",
            None => "no repeat study",
        }
    }
}

fn change_table(changes: &[&Change], labels: (&str, &str)) -> Markup {
    html! {
        table.changes {
            thead { tr {
                th { "quantity" } th { (labels.0) } th { (labels.1) } th { "ratio (95 % interval)" }
                th { "MDC (95 %)" } th { "" }
            } }
            tbody {
                @for ch in changes {
                    tr {
                        td { (ch.quantity.label()) }
                        td { (format!("{:.4}", ch.first.mean)) br; small { (ch.first.trials) " trial(s)" } }
                        td { (format!("{:.4}", ch.second.mean)) br; small { (ch.second.trials) " trial(s)" } }
                        td {
                            (format!("{:.3}", ch.ratio))
                            @if let (Some(lo), Some(hi)) = (ch.lo, ch.hi) { br; small { (format!("{lo:.3} – {hi:.3}")) } }
                        }
                        td { @if let Some(m) = ch.mdc_ratio { (format!("{:.3} – {:.3}", 1.0 / m, m)) } }
                        td { (verdict(ch)) }
                    }
                }
            }
        }
    }
}

/// The parameters' meanings, once each, for the quantities compared.
fn meanings(c: &VisitComparison) -> Vec<(&'static str, &'static str)> {
    let mut seen = Vec::new();
    for ch in &c.changes {
        if let Some(p) = ch.quantity.parameter()
            && !seen.iter().any(|(l, _)| *l == ch.quantity.label())
        {
            seen.push((ch.quantity.label(), parameter_meaning(p)));
        }
    }
    seen
}

/// The comparison's page: per condition a table and a figure.
pub fn render_comparison(c: &VisitComparison, label: Option<&str>) -> Result<String, FigureError> {
    let mut conditions: Vec<(String, Vec<&Change>)> = Vec::new();
    for ch in &c.changes {
        let name = condition_words(ch.vision, ch.surface);
        match conditions.iter_mut().find(|(n, _)| *n == name) {
            Some((_, v)) => v.push(ch),
            None => conditions.push((name, vec![ch])),
        }
    }
    let mut figs = Vec::new();
    for (_, changes) in &conditions {
        let marks: Vec<ChangeMark> = changes
            .iter()
            .map(|ch| ChangeMark {
                name: ch.quantity.short_label().to_string(),
                ratio: ch.ratio,
                interval: ch.lo.zip(ch.hi),
                mdc_ratio: ch.mdc_ratio,
            })
            .collect();
        figs.push(figures::changes(&marks)?);
    }
    let labels = (c.first.label.as_str(), c.second.label.as_str());
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            (head("swayfit: two visits compared"))
            body {
                h1 { "Two visits compared" }
                @if let Some(l) = label { p { (l) } }
                p { "First visit: " strong { (labels.0) } ", " (c.first.trials.len()) " trial(s) compared; second: " strong { (labels.1) } ", " (c.second.trials.len()) ". Each ratio is the second visit's geometric mean over the first's." }
                @if c.changes.is_empty() {
                    p.flag { "No condition is in both visits: nothing is compared." }
                }
                @for ((name, changes), svg) in conditions.iter().zip(&figs) {
                    section.condition {
                        h2 { (name) }
                        (change_table(changes, labels))
                        figure {
                            (PreEscaped(svg))
                            figcaption { "Each change (second / first) with its 95 % interval; grey: the minimal detectable change for these numbers of trials. A change outside the grey band exceeds what repeats of an unchanged person give 95 % of the time." }
                        }
                    }
                }
                h2 { "How to read it" }
                p.hint { "The interval says how well these trials determine the change. The minimal detectable change (MDC) is how far the means of this many trials of an unchanged person fall apart in 95 % of cases, from the repeat study: " (c.repeat_study) "." }
                @let words = meanings(c);
                @if !words.is_empty() {
                    ul { @for (l, m) in &words { li { strong { (l) } ": " (m) } } }
                }
                @if !c.notes.is_empty() { ul { @for n in &c.notes { li { (n) } } } }
                h2 { "Trials" }
                @for v in [&c.first, &c.second] {
                    p { strong { (v.label) } ": " (v.trials.join(", "))
                        @if !v.left_out.is_empty() { br; small { "left out (rated poor): " (v.left_out.join(", ")) } } }
                }
                p { small { "swayfit " (env!("CARGO_PKG_VERSION")) "." } }
            }
        }
    };
    Ok(page.into_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{Method, Verdict};
    use crate::model::Body;
    use crate::norms::{NormsTable, Surface, TrialEstimates, Vision, compare_visits};
    use std::collections::BTreeMap;

    fn trial(kp: f64) -> TrialEstimates {
        TrialEstimates {
            name: format!("kp{kp}"),
            vision: Some(Vision::Closed),
            surface: Some(Surface::Foam),
            quality: Verdict::Good,
            body: Body::default(),
            method: Method::Spectral,
            axis: None,
            values: BTreeMap::from([(Quantity::KpOverMgh, (kp, Some(0.05)))]),
        }
    }

    #[test]
    fn the_csv_has_one_row_per_change_and_the_page_one_section_per_condition() {
        let c = compare_visits(
            ("visit 1", &[trial(1.5), trial(1.6)]),
            ("visit 2", &[trial(2.0)]),
            NormsTable::bundled(),
        );
        let csv = comparison_csv(&c).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], CHANGE_COLUMNS.join(","));
        assert_eq!(lines.len(), 2);
        assert!(lines[1].starts_with("closed,foam,kp_over_mgh,1,"));
        let page = render_comparison(&c, None).unwrap();
        assert_eq!(page.matches("<section class=\"condition\">").count(), 1);
        assert!(page.contains("eyes closed, foam"));
        assert!(page.contains("<svg"));
    }
}
