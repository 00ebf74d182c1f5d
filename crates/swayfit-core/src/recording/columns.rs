//! Which columns hold time and the anterior–posterior COP.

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

fn choose_ap_column(names: &[String], time_col: Option<usize>) -> Result<usize, RecordingError> {
    let candidates: Vec<usize> = (0..names.len()).filter(|&i| Some(i) != time_col).collect();
    if let Some(&i) = candidates
        .iter()
        .find(|&&i| tokens(&names[i]).iter().any(|t| t == "ap"))
    {
        return Ok(i);
    }
    if let Some(&i) = candidates.iter().find(|&&i| {
        let n = normalise(&names[i]);
        n.starts_with("cop") && n.ends_with('x')
    }) {
        return Ok(i);
    }
    // Bare `x` (`t,x,y` exports): force plates put AP on x.
    if let Some(&i) = candidates.iter().find(|&&i| normalise(&names[i]) == "x") {
        return Ok(i);
    }
    if candidates.len() == 1 {
        return Ok(candidates[0]);
    }
    Err(RecordingError::AmbiguousColumn {
        available: list_columns(names),
    })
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

/// True when a column's name says medio-lateral (`ML`, `COPy`, `y`), so a
/// fit of it as AP deserves a warning.
pub(super) fn looks_medio_lateral(name: &str) -> bool {
    let n = normalise(name);
    tokens(name).iter().any(|t| t == "ml") || n == "y" || (n.starts_with("cop") && n.ends_with('y'))
}

/// The time and AP columns (indices from 0).
pub(super) struct Columns {
    pub time: Option<usize>,
    pub ap: usize,
}

/// Chooses the columns: a named time column (or the first column of a
/// headerless file without a rate), the requested or detected AP column.
pub(super) fn choose_columns(
    names: &[String],
    has_header: bool,
    requested: Option<&str>,
    rate_given: bool,
) -> Result<Columns, RecordingError> {
    let mut time = if has_header {
        names.iter().position(|n| is_time_name(n))
    } else if !rate_given && names.len() >= 2 {
        Some(0)
    } else {
        None
    };
    let ap = match requested {
        Some(req) => requested_column(names, req)?,
        None => choose_ap_column(names, time)?,
    };
    if time == Some(ap) {
        time = None;
    }
    if time.is_none() && !rate_given {
        return Err(RecordingError::RateUnknown);
    }
    Ok(Columns { time, ap })
}

/// A column by number from 1 or by name (case-insensitive, units optional).
fn requested_column(names: &[String], req: &str) -> Result<usize, RecordingError> {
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
