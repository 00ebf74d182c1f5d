//! Names, units and K_N scaling of the 15 measures (spec §6, §9).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// One of the 15 sway measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("MV")))]
pub enum MeasureName {
    MD,
    RMS,
    MAXD,
    MV,
    RMSV,
    MFREQ,
    POWER,
    P50,
    P95,
    CFREQ,
    FREQD,
    DS,
    DL,
    TC,
    XC,
}

impl MeasureName {
    /// All 15, in the spec's order.
    pub const ALL: [MeasureName; 15] = [
        MeasureName::MD,
        MeasureName::RMS,
        MeasureName::MAXD,
        MeasureName::MV,
        MeasureName::RMSV,
        MeasureName::MFREQ,
        MeasureName::POWER,
        MeasureName::P50,
        MeasureName::P95,
        MeasureName::CFREQ,
        MeasureName::FREQD,
        MeasureName::DS,
        MeasureName::DL,
        MeasureName::TC,
        MeasureName::XC,
    ];

    /// The measures a recording fitted by measures is matched on when none
    /// are chosen: all but DL and P50, whose trial-to-trial spread on a
    /// one-minute record (CV ≈ 0.2) would weigh noise as much as sway.
    pub const RECORDING_DEFAULT: [MeasureName; 13] = [
        MeasureName::MD,
        MeasureName::RMS,
        MeasureName::MAXD,
        MeasureName::MV,
        MeasureName::RMSV,
        MeasureName::MFREQ,
        MeasureName::POWER,
        MeasureName::P95,
        MeasureName::CFREQ,
        MeasureName::FREQD,
        MeasureName::DS,
        MeasureName::TC,
        MeasureName::XC,
    ];

    /// Measures that carry nearly the same information (MD and RMS are
    /// both √(2/π)·σ-like for a Gaussian record, MV and RMSV likewise for
    /// its increments): counted once when a target's information is judged.
    pub fn information_group(self) -> MeasureName {
        match self {
            MeasureName::MD => MeasureName::RMS,
            MeasureName::MV => MeasureName::RMSV,
            other => other,
        }
    }

    /// The key used in JSON (`MD`, `RMS`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            MeasureName::MD => "MD",
            MeasureName::RMS => "RMS",
            MeasureName::MAXD => "MAXD",
            MeasureName::MV => "MV",
            MeasureName::RMSV => "RMSV",
            MeasureName::MFREQ => "MFREQ",
            MeasureName::POWER => "POWER",
            MeasureName::P50 => "P50",
            MeasureName::P95 => "P95",
            MeasureName::CFREQ => "CFREQ",
            MeasureName::FREQD => "FREQD",
            MeasureName::DS => "DS",
            MeasureName::DL => "DL",
            MeasureName::TC => "TC",
            MeasureName::XC => "XC",
        }
    }

    /// Whether the expected value from the spectrum (spec §12) is exact for
    /// the linearised model (a linear functional of S, or E|x| of a Gaussian),
    /// rather than an approximation (a ratio, a quantile, an intersection, an
    /// extreme). RMS, RMSV, MFREQ, CFREQ and FREQD carry a second-order bias
    /// correction and count as exact to the tolerance of the agreement table.
    pub fn expectation_is_exact(self) -> bool {
        use MeasureName::*;
        !matches!(self, MAXD | P50 | P95 | TC | XC)
    }

    /// Unit of the measure (spec §6).
    pub fn unit(self) -> &'static str {
        use MeasureName::*;
        match self {
            MD | RMS | MAXD => "mm",
            MV | RMSV => "mm/s",
            MFREQ | P50 | P95 | CFREQ => "Hz",
            POWER | XC => "mm^2",
            FREQD => "1",
            DS | DL => "mm^2/s",
            TC => "s",
        }
    }

    /// p in "the measure scales as K_N^p" (spec §9): 1 for displacements and
    /// velocities, 2 for powers and diffusion, 0 for frequencies and TC.
    pub fn kn_exponent(self) -> i32 {
        use MeasureName::*;
        match self {
            MD | RMS | MAXD | MV | RMSV => 1,
            POWER | DS | DL | XC => 2,
            MFREQ | P50 | P95 | CFREQ | FREQD | TC => 0,
        }
    }
}

impl fmt::Display for MeasureName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MeasureName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let up = s.trim().to_ascii_uppercase();
        MeasureName::ALL
            .iter()
            .copied()
            .find(|m| m.as_str() == up)
            .ok_or_else(|| {
                format!(
                    "unknown measure '{s}': expected one of MD, RMS, MAXD, MV, RMSV, MFREQ, POWER, P50, P95, CFREQ, FREQD, DS, DL, TC, XC"
                )
            })
    }
}

/// All 15 measures of one record or condition, units in the field docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"MD": 2.31, "RMS": 2.9, "MAXD": 9.8, "MV": 6.1, "RMSV": 7.9,
    "MFREQ": 0.47, "POWER": 8.4, "P50": 0.08, "P95": 1.2, "CFREQ": 0.6, "FREQD": 0.86,
    "DS": 9.1, "DL": 0.9, "TC": 0.9, "XC": 14.2})))]
pub struct SwayMeasures {
    /// Mean distance, mm.
    #[serde(rename = "MD")]
    pub md: f64,
    /// Root-mean-square distance, mm.
    #[serde(rename = "RMS")]
    pub rms: f64,
    /// Maximum distance, mm.
    #[serde(rename = "MAXD")]
    pub maxd: f64,
    /// Mean velocity, mm/s.
    #[serde(rename = "MV")]
    pub mv: f64,
    /// Root-mean-square velocity, mm/s.
    #[serde(rename = "RMSV")]
    pub rmsv: f64,
    /// Mean frequency MV / (4√2 MD), Hz.
    #[serde(rename = "MFREQ")]
    pub mfreq: f64,
    /// Total power µ0, mm².
    #[serde(rename = "POWER")]
    pub power: f64,
    /// 50% power frequency, Hz.
    #[serde(rename = "P50")]
    pub p50: f64,
    /// 95% power frequency, Hz.
    #[serde(rename = "P95")]
    pub p95: f64,
    /// Centroidal frequency sqrt(µ2/µ0), Hz.
    #[serde(rename = "CFREQ")]
    pub cfreq: f64,
    /// Frequency dispersion, dimensionless.
    #[serde(rename = "FREQD")]
    pub freqd: f64,
    /// Short-term diffusion coefficient, mm²/s.
    #[serde(rename = "DS")]
    pub ds: f64,
    /// Long-term diffusion coefficient, mm²/s.
    #[serde(rename = "DL")]
    pub dl: f64,
    /// Critical time interval, s.
    #[serde(rename = "TC")]
    pub tc: f64,
    /// Critical mean square displacement, mm².
    #[serde(rename = "XC")]
    pub xc: f64,
}

impl SwayMeasures {
    /// True when every measure is a finite number (a trace without sway has
    /// no diffusion lines to intersect, for instance).
    pub fn all_finite(&self) -> bool {
        MeasureName::ALL.iter().all(|n| self.get(*n).is_finite())
    }

    /// Value of one measure.
    pub fn get(&self, name: MeasureName) -> f64 {
        use MeasureName::*;
        match name {
            MD => self.md,
            RMS => self.rms,
            MAXD => self.maxd,
            MV => self.mv,
            RMSV => self.rmsv,
            MFREQ => self.mfreq,
            POWER => self.power,
            P50 => self.p50,
            P95 => self.p95,
            CFREQ => self.cfreq,
            FREQD => self.freqd,
            DS => self.ds,
            DL => self.dl,
            TC => self.tc,
            XC => self.xc,
        }
    }

    /// Sets one measure.
    pub fn set(&mut self, name: MeasureName, v: f64) {
        use MeasureName::*;
        let slot = match name {
            MD => &mut self.md,
            RMS => &mut self.rms,
            MAXD => &mut self.maxd,
            MV => &mut self.mv,
            RMSV => &mut self.rmsv,
            MFREQ => &mut self.mfreq,
            POWER => &mut self.power,
            P50 => &mut self.p50,
            P95 => &mut self.p95,
            CFREQ => &mut self.cfreq,
            FREQD => &mut self.freqd,
            DS => &mut self.ds,
            DL => &mut self.dl,
            TC => &mut self.tc,
            XC => &mut self.xc,
        };
        *slot = v;
    }

    /// Every measure at zero (the start of an average).
    pub fn zero() -> Self {
        SwayMeasures {
            md: 0.0,
            rms: 0.0,
            maxd: 0.0,
            mv: 0.0,
            rmsv: 0.0,
            mfreq: 0.0,
            power: 0.0,
            p50: 0.0,
            p95: 0.0,
            cfreq: 0.0,
            freqd: 0.0,
            ds: 0.0,
            dl: 0.0,
            tc: 0.0,
            xc: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_serialize_as_keys() {
        for m in MeasureName::ALL {
            assert_eq!(m.as_str().parse::<MeasureName>().unwrap(), m);
        }
        assert_eq!("rmsv".parse::<MeasureName>().unwrap(), MeasureName::RMSV);
        assert!("SPEED".parse::<MeasureName>().is_err());
        let mut s = SwayMeasures::zero();
        for (i, m) in MeasureName::ALL.iter().enumerate() {
            s.set(*m, i as f64);
        }
        let v = serde_json::to_value(s).unwrap();
        let obj = v.as_object().unwrap();
        assert_eq!(obj.len(), 15);
        for (i, m) in MeasureName::ALL.iter().enumerate() {
            assert_eq!(obj[m.as_str()], serde_json::json!(i as f64));
            assert_eq!(s.get(*m), i as f64);
        }
    }
}
