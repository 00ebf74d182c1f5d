//! Which columns hold time and the COP of each axis (the choice of the
//! axes themselves is [`super::axis`]).

use super::error::RecordingError;
use super::units::tokens;

/// A name without its bracketed unit and non-alphanumerics, lower case.
pub(super) fn normalise(name: &str) -> String {
    // Drop a bracketed or parenthesised unit and any non-alphanumerics.
    let base = match name.find(['[', '(']) {
        Some(i) => &name[..i],
        None => name,
    };
    base.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect::<String>()
        .to_ascii_lowercase()
}

/// Common names of a time column.
pub(super) fn is_time_name(name: &str) -> bool {
    /// "time" in the languages lab software is set to.
    const WORDS: [&str; 8] = [
        "time", "zeit", "tiempo", "temps", "tempo", "tijd", "czas", "aika",
    ];
    let n = normalise(name);
    matches!(
        n.as_str(),
        "t" | "times"
            | "timesec"
            | "timems"
            | "sec"
            | "seconds"
            | "s"
            | "ms"
            | "msec"
            | "tsec"
            | "tms"
            | "timestamp"
    ) || WORDS.contains(&n.as_str())
        || tokens(name)
            .first()
            .is_some_and(|t| WORDS.contains(&t.as_str()))
}

/// `1 'time', 2 'cop_ap'…` for error messages (at most 20 shown).
pub(super) fn list_columns(names: &[String]) -> String {
    let shown: Vec<String> = names
        .iter()
        .take(20)
        .enumerate()
        .map(|(i, n)| format!("{} '{}'", i + 1, n))
        .collect();
    let mut s = shown.join(", ");
    if names.len() > 20 {
        s.push_str(&format!(", … ({} columns in all)", names.len()));
    }
    s
}

/// What a column's name says it holds when that is a force or a moment,
/// not a position: `Fz[N]`, `My[Nm]`, `Mx (N.mm)`, `force_z`, `torque`.
pub(super) fn force_or_moment(name: &str) -> Option<&'static str> {
    let unit = match (name.find(['[', '(']), name.rfind([']', ')'])) {
        (Some(a), Some(b)) if b > a => name[a + 1..b]
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase(),
        _ => String::new(),
    };
    let n = normalise(name);
    if matches!(
        unit.as_str(),
        "nm" | "nmm" | "knm" | "ftlb" | "lbft" | "lbin"
    ) || matches!(n.as_str(), "mx" | "my" | "mz" | "moment" | "torque")
        || n.starts_with("moment")
        || n.starts_with("torque")
    {
        Some("a moment")
    } else if matches!(unit.as_str(), "n" | "kn" | "lbf")
        || matches!(n.as_str(), "fx" | "fy" | "fz" | "force")
        || n.starts_with("force")
    {
        Some("a force")
    } else {
        None
    }
}

/// A column by number from 1 or by name (case-insensitive, units optional).
pub(super) fn requested_column(names: &[String], req: &str) -> Result<usize, RecordingError> {
    let not_found = || RecordingError::ColumnNotFound {
        requested: req.to_string(),
        available: list_columns(names),
    };
    let req_t = req.trim();
    if let Ok(k) = req_t.parse::<usize>() {
        return if k == 0 || k > names.len() {
            Err(not_found())
        } else {
            Ok(k - 1)
        };
    }
    names
        .iter()
        .position(|n| n.eq_ignore_ascii_case(req_t))
        .or_else(|| {
            let want = normalise(req_t);
            names.iter().position(|n| normalise(n) == want)
        })
        .ok_or_else(not_found)
}
