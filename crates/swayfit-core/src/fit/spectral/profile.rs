//! Profile-likelihood intervals (spec §13, docs/methods.md "K_I"): for a
//! parameter whose Fisher interval cannot be trusted (se_log above
//! [`PROFILE_SE_LOG`]: the likelihood is far from quadratic in its log),
//! the values where −log L, every other free parameter re-fitted, rises
//! 1.92 (half χ²₁'s 95 % point, times the taper's variance inflation) above
//! its minimum. A side where it never rises that far before the parameter's
//! range ends has no end: the trial does not determine the parameter there.

use super::likelihood::WhittleLikelihood;
use super::search::{WhittleEstimate, whittle_optimum};
use crate::fit::options::{CancelToken, FitOptions};
use crate::fit::report::{Confidence, ProfileInterval};
use crate::model::{ControlParams, ParamName};

/// Above this se_log a parameter's interval is its profile's.
pub const PROFILE_SE_LOG: f64 = 0.3;

/// A profile point's re-fit stops where scoring predicts less than a
/// hundredth of this gain (5·10⁻⁴ in −log L, against a threshold of 1.92),
/// not at the estimate's 10⁻⁶: with the warm starts, the ends of 40 BDS
/// trials' profiles moved by at most 0.21 % (docs/methods.md).
const PROFILE_TOL_FUN: f64 = 0.05;
const PROFILE_TOL_X: f64 = 1e-3;

/// Half the 95 % point of χ²₁.
const HALF_CHI2_95: f64 = 1.920_729_410_347;

/// How far below its estimate a parameter whose range starts at 0 is
/// followed (a value 10⁴ times smaller is as good as none).
const FLOOR_SHARE: f64 = 1e-4;

/// Steps outward (each doubling), then regula falsi (Illinois) steps on
/// the bracketed crossing: the profile is smooth, so a few suffice.
const MAX_STEPS: usize = 8;
const REFINEMENTS: usize = 4;

/// `confidence` with a profile interval for every free parameter (K_N aside:
/// it is profiled in closed form) whose se_log exceeds [`PROFILE_SE_LOG`].
pub(crate) fn with_profiles(
    w: &WhittleLikelihood,
    est: &WhittleEstimate,
    opts: &FitOptions,
    taper_inflation: f64,
    step_s: f64,
    cancel: &CancelToken,
) -> Option<Confidence> {
    let mut c = est.confidence.clone()?;
    let threshold = est.neg_log_likelihood + HALF_CHI2_95 * taper_inflation.max(1.0);
    for (name, interval) in c.params.iter_mut() {
        if *name == ParamName::Kn
            || interval.se_log.is_nan()
            || interval.se_log <= PROFILE_SE_LOG
            || !est.neg_log_likelihood.is_finite()
        {
            continue;
        }
        let side = |dir: f64| crossing(w, est, opts, *name, dir, threshold, step_s, cancel);
        interval.profile = Some(ProfileInterval {
            lo: side(-1.0),
            hi: side(1.0),
        });
    }
    Some(c)
}

/// −log L at `name` = e^`x`, the other free parameters re-fitted from
/// `from` (the nearest point of the profile already found: the others move
/// smoothly along it, so scoring starts close), and where they went.
fn profile_at(
    w: &WhittleLikelihood,
    from: &ControlParams,
    opts: &FitOptions,
    name: ParamName,
    x: f64,
    cancel: &CancelToken,
) -> (f64, ControlParams) {
    let mut start = *from;
    start.set(name, x.exp());
    let held = FitOptions {
        free: opts.free.iter().copied().filter(|p| *p != name).collect(),
        start,
        tol_fun: PROFILE_TOL_FUN,
        tol_x: PROFILE_TOL_X,
        ..opts.clone()
    };
    let (params, neg_log_likelihood) = whittle_optimum(w, &held, cancel);
    (neg_log_likelihood, params)
}

/// Where the profile crosses `threshold` on the side `dir` (−1 below, +1
/// above the estimate), or none before the range ends.
#[allow(clippy::too_many_arguments)] // one side of one profile: all of it is needed
fn crossing(
    w: &WhittleLikelihood,
    est: &WhittleEstimate,
    opts: &FitOptions,
    name: ParamName,
    dir: f64,
    threshold: f64,
    step_s: f64,
    cancel: &CancelToken,
) -> Option<f64> {
    let v = est.params.get(name);
    if !(v.is_finite() && v > 0.0) {
        return None;
    }
    let x0 = v.ln();
    let floor = name.lower_bound(step_s).max(v * FLOOR_SHARE);
    let end = if dir < 0.0 {
        floor.ln()
    } else {
        name.max().ln()
    };
    let se = est
        .confidence
        .as_ref()
        .and_then(|c| c.params.get(&name))
        .map_or(0.5, |i| i.se_log);
    // The far end first: where the profile there is still below the
    // threshold the 95 % set reaches the range's end (its hull does, even
    // should the profile rise and fall between), so the side has no end,
    // and one re-fit says so instead of the whole walk out.
    let (f_end, _) = profile_at(w, &est.params, opts, name, end, cancel);
    let f_end = f_end - threshold;
    if cancel.is_cancelled() || f_end.is_nan() || f_end <= 0.0 {
        return None;
    }
    let mut step = se.clamp(0.1, 1.0);
    // f(x) = profile − threshold: negative at the estimate, positive at the end.
    let (mut inside, mut f_in, mut near) = (x0, est.neg_log_likelihood - threshold, est.params);
    let mut outside = (end, f_end);
    for _ in 0..MAX_STEPS {
        let x = if dir < 0.0 {
            (x0 - step).max(end)
        } else {
            (x0 + step).min(end)
        };
        if x == end || cancel.is_cancelled() {
            break;
        }
        let (f, at) = profile_at(w, &near, opts, name, x, cancel);
        let f = f - threshold;
        if f > 0.0 {
            outside = (x, f);
            break;
        }
        (inside, f_in, near) = (x, f, at);
        step *= 2.0;
    }
    if cancel.is_cancelled() {
        return None;
    }
    let (mut out, mut f_out) = outside;
    let mut last_side = 0i8;
    for _ in 0..REFINEMENTS {
        let x = if f_out.is_finite() {
            inside - f_in * (out - inside) / (f_out - f_in)
        } else {
            0.5 * (inside + out)
        };
        let (f, at) = profile_at(w, &near, opts, name, x, cancel);
        let f = f - threshold;
        if f > 0.0 {
            (out, f_out) = (x, f);
            if last_side == 1 {
                f_in *= 0.5;
            }
            last_side = 1;
        } else {
            (inside, f_in, near) = (x, f, at);
            if last_side == -1 {
                f_out *= 0.5;
            }
            last_side = -1;
        }
    }
    // The end of the interval: where f crosses zero between the last two.
    let x = if f_out.is_finite() && f_out > f_in {
        inside - f_in * (out - inside) / (f_out - f_in)
    } else {
        0.5 * (inside + out)
    };
    Some(x.exp())
}
