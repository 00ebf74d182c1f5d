//! Why a model input cannot be simulated, and the checks that say so.

/// Why a parameter set cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is negative, zero where it must be positive, or not finite.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: String,
    },
    /// The requested record is too short to say anything about sway.
    #[error("duration {duration_s} s is too short: at least {min_s} s is needed")]
    DurationTooShort { duration_s: f64, min_s: f64 },
    /// The output rate does not divide the integration grid.
    #[error(
        "output rate {rate_hz} Hz is not compatible with the step {step_s} s: 1/(rate·step) must be a whole number"
    )]
    IncompatibleRate { rate_hz: f64, step_s: f64 },
}

pub(crate) fn check(name: &'static str, value: f64, positive: bool) -> Result<(), ModelError> {
    if !value.is_finite() {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be a finite number".into(),
        });
    }
    if positive && value <= 0.0 {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be greater than zero".into(),
        });
    }
    if value < 0.0 {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must not be negative".into(),
        });
    }
    Ok(())
}
