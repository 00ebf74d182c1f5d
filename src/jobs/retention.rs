//! The data lifecycle: a finished fit (its request with the uploaded
//! recordings, its result and so its report) is deleted a set time after it
//! finished (`--retention-days`). Queued and running fits are never touched.
//! Every instance may sweep: a delete is idempotent.

use super::store::FitStore;
use std::sync::Arc;
use std::time::Duration;

/// How long finished fits are kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetentionPolicy {
    keep: Duration,
}

/// A retention that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("retention of {days} days: must be a positive number of days, at most 36500")]
pub struct RetentionError {
    pub days: f64,
}

impl RetentionPolicy {
    /// Keeps finished fits `days` days (fractions allowed: 0.5 is 12 hours).
    pub fn from_days(days: f64) -> Result<Self, RetentionError> {
        if !(days.is_finite() && days > 0.0 && days <= 36_500.0) {
            return Err(RetentionError { days });
        }
        Ok(RetentionPolicy {
            keep: Duration::from_secs_f64(days * 86_400.0),
        })
    }

    /// How long a finished fit is kept.
    pub fn keep(&self) -> Duration {
        self.keep
    }

    /// Time between sweeps: a tenth of the retention, between 1 s and 1 h,
    /// so a fit outlives its retention by at most a tenth of it (or an hour).
    pub fn sweep_interval(&self) -> Duration {
        (self.keep / 10).clamp(Duration::from_secs(1), Duration::from_secs(3600))
    }

    /// Fits that finished before this instant are due for deletion.
    pub fn cutoff(&self, now: chrono::DateTime<chrono::Utc>) -> chrono::DateTime<chrono::Utc> {
        let keep = chrono::Duration::from_std(self.keep).unwrap_or(chrono::Duration::MAX);
        now.checked_sub_signed(keep)
            .unwrap_or(chrono::DateTime::<chrono::Utc>::MIN_UTC)
    }
}

/// Deletes expired fits every [`RetentionPolicy::sweep_interval`], for ever
/// (spawn it; it ends with the runtime). A failed sweep is logged and retried.
pub async fn keep_deleting_expired(store: Arc<dyn FitStore>, policy: RetentionPolicy) {
    let mut tick = tokio::time::interval(policy.sweep_interval());
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        match store
            .delete_finished_before(policy.cutoff(chrono::Utc::now()))
            .await
        {
            Ok(0) => {}
            Ok(n) => tracing::info!(deleted = n, "finished fits past their retention deleted"),
            Err(e) => tracing::warn!(error = %e, "retention sweep failed; retrying"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn days_are_checked_and_converted() {
        let p = RetentionPolicy::from_days(30.0).unwrap();
        assert_eq!(p.keep(), Duration::from_secs(30 * 86_400));
        assert_eq!(p.sweep_interval(), Duration::from_secs(3600));
        let short = RetentionPolicy::from_days(0.0001).unwrap();
        assert_eq!(short.sweep_interval(), Duration::from_secs(1));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e9] {
            assert!(RetentionPolicy::from_days(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_cutoff_is_now_minus_the_retention() {
        let p = RetentionPolicy::from_days(2.0).unwrap();
        let now = chrono::DateTime::parse_from_rfc3339("2026-12-14T12:00:00Z")
            .unwrap()
            .with_timezone(&chrono::Utc);
        assert_eq!(p.cutoff(now).to_rfc3339(), "2026-12-12T12:00:00+00:00");
    }
}
