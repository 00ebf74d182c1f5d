//! First-order Butterworth low-pass (bilinear transform, causal), the filter
//! of the prieto1996 protocol and the optional filter of `matched` (spec §7).

/// y_n = b (x_n + x_{n−1}) − a1 y_{n−1}: the bilinear transform of 1/(1 + s/ω_c)
/// with the cut-off pre-warped, so the −3 dB point is exact.
fn coefficients(cutoff_hz: f64, rate_hz: f64) -> (f64, f64) {
    let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    (k / (1.0 + k), (k - 1.0) / (k + 1.0))
}

/// |H(e^{i2πf/f_s})|², the filter's power gain at `freq_hz`: what it does to a
/// spectrum (spec §12).
pub fn lowpass_power_gain(freq_hz: f64, cutoff_hz: f64, rate_hz: f64) -> f64 {
    let (b, a1) = coefficients(cutoff_hz, rate_hz);
    let c = (2.0 * std::f64::consts::PI * freq_hz / rate_hz).cos();
    b * b * (2.0 + 2.0 * c) / (1.0 + a1 * a1 + 2.0 * a1 * c)
}

/// Filters `x` in place with cut-off `cutoff_hz` at `rate_hz`, started in steady
/// state at the first sample (so a constant input passes unchanged).
pub fn lowpass_first_order(x: &mut [f64], cutoff_hz: f64, rate_hz: f64) {
    if x.is_empty() {
        return;
    }
    let (b, a1) = coefficients(cutoff_hz, rate_hz);
    let mut x_prev = x[0];
    let mut y_prev = x[0];
    for v in x.iter_mut() {
        let xn = *v;
        let y = b * (xn + x_prev) - a1 * y_prev;
        x_prev = xn;
        y_prev = y;
        *v = y;
    }
}

/// The order a declared lab low-pass has when none is given (the common
/// 4th-order Butterworth).
pub const DEFAULT_LAB_FILTER_ORDER: u32 = 4;

/// Highest order of a lab's declared low-pass (a Butterworth of order 8
/// already falls 48 dB per octave).
pub const MAX_LAB_FILTER_ORDER: u32 = 8;

/// Highest cut-off a declared lab filter may have, Hz (a plate samples at most some kHz).
pub const MAX_LAB_LOWPASS_HZ: f64 = 10_000.0;

/// The low-pass a lab's software ran over the COP before it was exported
/// (spec §13: BDS ≈ 10 Hz). It is part of the recording: the model's
/// measures set beside the recording's pass through the same filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"lowpass_hz": 10.0, "order": 4, "form": "zero-lag", "source": "detected"})))]
#[serde(deny_unknown_fields)]
pub struct LabFilter {
    /// −3 dB cut-off, Hz.
    pub lowpass_hz: f64,
    /// Butterworth order of one pass (1–8; 4 is the common choice).
    pub order: u32,
    /// One causal pass, or a zero-lag forward–backward pass (MATLAB's and
    /// SciPy's `filtfilt`): the same order, its power gain squared.
    #[serde(default)]
    pub form: LabFilterForm,
    /// How it became known: declared by the user, detected from the
    /// recording's periodogram above the fitted band, or found on most files
    /// of the same session and applied to this one.
    #[serde(default)]
    pub source: LabFilterSource,
}

/// How a lab's Butterworth was run over the recording.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("zero-lag")))]
#[serde(rename_all = "kebab-case")]
pub enum LabFilterForm {
    /// One forward pass: |H|² = 1/(1 + (f/f_c)^{2N}), half power at f_c.
    #[default]
    Causal,
    /// Forward and backward (zero phase): |H|² = 1/(1 + (f/f_c)^{2N})²,
    /// a quarter of the power at f_c.
    ZeroLag,
}

impl LabFilterForm {
    /// Both forms, as the detector tries them.
    pub const ALL: [LabFilterForm; 2] = [LabFilterForm::Causal, LabFilterForm::ZeroLag];

    /// The name (`causal`, `zero-lag`).
    pub fn as_str(self) -> &'static str {
        match self {
            LabFilterForm::Causal => "causal",
            LabFilterForm::ZeroLag => "zero-lag",
        }
    }

    /// Passes of the filter over the record.
    pub fn passes(self) -> i32 {
        match self {
            LabFilterForm::Causal => 1,
            LabFilterForm::ZeroLag => 2,
        }
    }
}

impl std::str::FromStr for LabFilterForm {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        LabFilterForm::ALL
            .into_iter()
            .find(|f| f.as_str() == s || (s == "zero_lag" && *f == LabFilterForm::ZeroLag))
            .ok_or_else(|| {
                format!(
                    "'{s}' is not a filter form: causal (one pass) or zero-lag (forward–backward)"
                )
            })
    }
}

/// Where a [`LabFilter`] came from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("declared")))]
#[serde(rename_all = "lowercase")]
pub enum LabFilterSource {
    #[default]
    Declared,
    Detected,
    /// Detected on most files of a batch, applied where a file's own
    /// periodogram did not show it clearly (one lab, one filter).
    Session,
}

impl LabFilter {
    /// A declared filter, checked: 0 < cut-off ≤ 10 kHz, order 1–8.
    pub fn declared(lowpass_hz: f64, order: u32, form: LabFilterForm) -> Result<Self, String> {
        if !(lowpass_hz.is_finite() && lowpass_hz > 0.0 && lowpass_hz <= MAX_LAB_LOWPASS_HZ) {
            return Err(format!(
                "lab low-pass {lowpass_hz} Hz: give the cut-off in Hz, above 0 and at most 10000"
            ));
        }
        if !(1..=MAX_LAB_FILTER_ORDER).contains(&order) {
            return Err(format!(
                "lab low-pass order {order}: give 1 to {MAX_LAB_FILTER_ORDER}, the order of one pass (4 when unsure; a forward–backward filter is form zero-lag, not twice the order)"
            ));
        }
        Ok(LabFilter {
            lowpass_hz,
            order,
            form,
            source: LabFilterSource::Declared,
        })
    }

    /// |H(f)|² = 1/(1 + (f/f_c)^{2N}), the Butterworth power gain, squared
    /// for a zero-lag (forward–backward) run.
    pub fn power_gain(&self, freq_hz: f64) -> f64 {
        let one_pass = 1.0 / (1.0 + (freq_hz / self.lowpass_hz).powi(2 * self.order as i32));
        one_pass.powi(self.form.passes())
    }

    /// As a report says it: "10.0 Hz, order 4, zero-lag".
    pub fn describe(&self) -> String {
        format!(
            "{:.1} Hz, order {}, {}",
            self.lowpass_hz,
            self.order,
            self.form.as_str()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_filter_gain_is_half_at_the_cutoff_and_falls_by_its_order() {
        let causal = LabFilterForm::Causal;
        let f = LabFilter::declared(10.0, 4, causal).unwrap();
        assert!((f.power_gain(10.0) - 0.5).abs() < 1e-12);
        assert!((f.power_gain(0.0) - 1.0).abs() < 1e-12);
        // 8 orders of f² an octave above: 1/(1 + 2^8).
        assert!((f.power_gain(20.0) - 1.0 / 257.0).abs() < 1e-12);
        assert!(LabFilter::declared(0.0, 4, causal).is_err());
        assert!(LabFilter::declared(10.0, 0, causal).is_err());
        assert!(LabFilter::declared(10.0, 9, causal).is_err());
        assert!(LabFilter::declared(f64::NAN, 2, causal).is_err());
    }

    /// A forward–backward run squares the gain: a quarter of the power at
    /// the cut-off, not the half that a causal filter of twice the order
    /// passes, and less than it below the cut-off.
    #[test]
    fn a_zero_lag_filter_squares_the_gain_of_one_pass() {
        let zero_lag = LabFilter::declared(10.0, 4, LabFilterForm::ZeroLag).unwrap();
        let doubled = LabFilter::declared(10.0, 8, LabFilterForm::Causal).unwrap();
        assert!((zero_lag.power_gain(10.0) - 0.25).abs() < 1e-12);
        assert!((doubled.power_gain(10.0) - 0.5).abs() < 1e-12);
        assert!((zero_lag.power_gain(20.0) - (1.0f64 / 257.0).powi(2)).abs() < 1e-15);
        assert!(zero_lag.power_gain(8.0) < doubled.power_gain(8.0));
        assert_eq!(zero_lag.describe(), "10.0 Hz, order 4, zero-lag");
        for form in LabFilterForm::ALL {
            assert_eq!(form.as_str().parse::<LabFilterForm>(), Ok(form));
        }
        assert!("filtfilt".parse::<LabFilterForm>().is_err());
        let old: LabFilter =
            serde_json::from_str(r#"{"lowpass_hz": 10.0, "order": 8, "source": "detected"}"#)
                .unwrap();
        assert_eq!(old.form, LabFilterForm::Causal);
    }

    #[test]
    fn constant_passes_and_gain_at_cutoff_is_half_power() {
        let mut c = vec![3.0; 100];
        lowpass_first_order(&mut c, 5.0, 100.0);
        assert!(c.iter().all(|v| (v - 3.0).abs() < 1e-12));

        // A sinusoid at the cut-off comes out at 1/√2 amplitude (bilinear warps
        // the analog prototype so that the −3 dB point is exact).
        let fs = 100.0;
        let f = 5.0;
        let mut s: Vec<f64> = (0..20_000)
            .map(|i| (2.0 * std::f64::consts::PI * f * i as f64 / fs).sin())
            .collect();
        lowpass_first_order(&mut s, f, fs);
        let tail = &s[10_000..];
        let rms = (tail.iter().map(|v| v * v).sum::<f64>() / tail.len() as f64).sqrt();
        assert!(
            (rms * 2f64.sqrt() - 1.0 / 2f64.sqrt()).abs() < 1e-3,
            "{rms}"
        );
    }
}
