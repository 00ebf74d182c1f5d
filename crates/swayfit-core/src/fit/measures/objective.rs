//! The error functions of spec §8.

use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// How simulated measures s_i are compared with the target r_i.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("logratio")))]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Σ w_i ln(s_i / r_i)²: symmetric in ratio (the paper's Eq. 16 intent).
    #[default]
    Logratio,
    /// Σ w_i ((s_i − r_i) / r_i)².
    Relative,
    /// Σ w_i ((s_i − r_i) / sd_i)²: needs an SD for every measure.
    Zscore,
}

impl Objective {
    /// One measure's term (before its weight); infinite when undefined.
    pub fn term(self, simulated: f64, target: f64, sd: Option<f64>) -> f64 {
        let t = match self {
            Objective::Logratio => {
                if simulated > 0.0 && target > 0.0 {
                    (simulated / target).ln().powi(2)
                } else {
                    f64::INFINITY
                }
            }
            Objective::Relative => ((simulated - target) / target).powi(2),
            Objective::Zscore => match sd {
                Some(sd) => ((simulated - target) / sd).powi(2),
                None => f64::INFINITY,
            },
        };
        if t.is_finite() { t } else { f64::INFINITY }
    }

    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Objective::Logratio => "logratio",
            Objective::Relative => "relative",
            Objective::Zscore => "zscore",
        }
    }
}

impl FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "logratio" | "log-ratio" | "log" => Ok(Objective::Logratio),
            "relative" => Ok(Objective::Relative),
            "zscore" | "z-score" | "z" => Ok(Objective::Zscore),
            _ => Err(format!(
                "unknown objective '{s}': expected logratio, relative or zscore"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms() {
        assert!((Objective::Logratio.term(2.0, 1.0, None) - 2f64.ln().powi(2)).abs() < 1e-15);
        assert_eq!(
            Objective::Logratio.term(2.0, 1.0, None),
            Objective::Logratio.term(0.5, 1.0, None)
        );
        assert!((Objective::Relative.term(1.5, 1.0, None) - 0.25).abs() < 1e-15);
        assert!((Objective::Zscore.term(1.5, 1.0, Some(0.25)) - 4.0).abs() < 1e-15);
        assert_eq!(Objective::Logratio.term(-1.0, 1.0, None), f64::INFINITY);
    }
}
