//! The linearised model in the frequency domain (spec §10): the
//! characteristic function Δ(s), the COP transfer function H(s), the sampled
//! one-sided spectrum S(f) of the 100-Hz COP with its aliased sum, and the
//! stability of a parameter set by the argument principle, and the expected
//! sway measures that follow from the spectrum without simulating (spec §12).
//!
//! Nothing here simulates: the simulator in [`crate::model`] is the
//! independent check of these formulas (see the tests and `tests/spectral.rs`).

mod expected;
mod prepared;
mod sensitivity;
mod spectrum;
mod stability;
mod transfer;

pub use prepared::{KEPT_PER_THREAD, Kept, kept_or_made};

pub use expected::{
    EXACT_LINES, ExpectedEngine, ExpectedError, MAXD_CROSSING_BAND_HZ, expected_measures,
};
pub use sensitivity::{Sensitivity, sensitivity, sensitivity_at};
pub use spectrum::{SampledSpectrum, SpectrumError, sampled_spectrum};
pub use stability::{Stability, stability};
pub use transfer::{Complex, LinearLoop};
