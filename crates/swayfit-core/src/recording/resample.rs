//! Band-limited resampling (spec §7): rubato's asynchronous sinc resampler
//! (Blackman–Harris windowed sinc, 256 taps, cubic interpolation of a
//! 256-fold oversampled filter), which low-passes before decimating; plain
//! every-k-th-sample decimation would alias and inflate MV.

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{
    Async, FixedAsync, Resampler, SincInterpolationParameters, SincInterpolationType,
    WindowFunction,
};

/// Resamples `x` (should be mean-removed) from `from_hz` to `to_hz`.
/// The output has round(len · to/from) samples, aligned with the input's start.
pub fn resample(x: &[f64], from_hz: f64, to_hz: f64) -> Result<Vec<f64>, String> {
    if (from_hz - to_hz).abs() <= 1e-9 * to_hz {
        return Ok(x.to_vec());
    }
    let ratio = to_hz / from_hz;
    let params = SincInterpolationParameters {
        sinc_len: 256,
        f_cutoff: Some(0.95),
        oversampling_factor: 256,
        interpolation: SincInterpolationType::Cubic,
        window: WindowFunction::BlackmanHarris2,
    };
    let mut r = Async::<f64>::new_sinc(ratio, 1.0, &params, 1024, 1, FixedAsync::Input)
        .map_err(|e| format!("cannot build the resampler: {e}"))?;
    let input = InterleavedSlice::new(x, 1, x.len()).map_err(|e| e.to_string())?;
    let out = r
        .process_all(&input, x.len(), None)
        .map_err(|e| format!("resampling failed: {e}"))?;
    let mut y = out.take_data();
    let want = (x.len() as f64 * ratio).round() as usize;
    y.truncate(want);
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn keeps_in_band_tone_and_removes_alias() {
        // 1000 Hz → 100 Hz: a 1-Hz tone keeps its amplitude, and a 70-Hz tone
        // (which plain decimation folds to 30 Hz at full strength) is removed.
        let fs = 1000.0;
        let tone = |a70: f64| -> Vec<f64> {
            (0..60_000)
                .map(|i| {
                    let t = i as f64 / fs;
                    (2.0 * PI * t).sin() + a70 * (2.0 * PI * 70.0 * t).sin()
                })
                .collect()
        };
        let clean = resample(&tone(0.0), fs, 100.0).unwrap();
        let mixed = resample(&tone(0.5), fs, 100.0).unwrap();
        assert_eq!(clean.len(), 6000);
        let mid = 500..5500;
        let rms = (clean[mid.clone()].iter().map(|v| v * v).sum::<f64>() / 5000.0).sqrt();
        assert!((rms - 0.5f64.sqrt()).abs() < 1e-3, "in-band RMS {rms}");
        let alias = mid.map(|i| (mixed[i] - clean[i]).abs()).fold(0.0, f64::max);
        assert!(alias < 1e-3, "alias residue {alias}");
        let decimated: Vec<f64> = tone(0.5).iter().step_by(10).copied().collect();
        let exact = tone(0.0);
        let naive = (500..5500)
            .map(|i| (decimated[i] - exact[i * 10]).abs())
            .fold(0.0, f64::max);
        assert!(naive > 0.4, "plain decimation keeps the alias: {naive}");
    }

    #[test]
    fn identity_at_same_rate() {
        let x = vec![1.0, 2.0, 3.0];
        assert_eq!(resample(&x, 100.0, 100.0).unwrap(), x);
    }
}
