//! The ways the validation examples fit a trial: the spectral method under
//! each likelihood (spec §11, §13), and the measures method (spec §8).

use swayfit::fit::{FitOptions, Method, SpectralLikelihood};
use swayfit::model::ParamName;

/// One way of fitting: its label, method and likelihood.
#[derive(Clone, Copy)]
pub struct Fitter {
    pub label: &'static str,
    pub method: Method,
    pub likelihood: SpectralLikelihood,
}

pub const FITTERS: [Fitter; 3] = [
    Fitter {
        label: "debiased",
        method: Method::Spectral,
        likelihood: SpectralLikelihood::Debiased,
    },
    Fitter {
        label: "whittle",
        method: Method::Spectral,
        likelihood: SpectralLikelihood::Whittle,
    },
    Fitter {
        label: "measures",
        method: Method::Measures,
        likelihood: SpectralLikelihood::Debiased,
    },
];

impl Fitter {
    /// The parameters this fit estimates by default (spectral debiased: K_I too).
    pub fn free(&self) -> Vec<ParamName> {
        match self.method {
            Method::Spectral => FitOptions::default_free(self.method, self.likelihood),
            Method::Measures => FitOptions::default().free,
        }
    }

    /// `base` set up for this fit.
    pub fn options(&self, base: FitOptions) -> FitOptions {
        FitOptions {
            method: Some(self.method),
            likelihood: self.likelihood,
            band_hz: self.likelihood.default_band_hz(),
            free: self.free(),
            ..base
        }
    }
}
