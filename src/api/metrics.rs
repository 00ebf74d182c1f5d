//! The process-wide Prometheus recorder and the metrics it describes.

use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use std::sync::OnceLock;

/// The process-wide Prometheus recorder (installed once).
pub fn prometheus() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let builder = PrometheusBuilder::new();
            let builder = builder
                .set_buckets_for_metric(
                    Matcher::Full("swayfit_fit_duration_seconds".into()),
                    &[
                        0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0,
                    ],
                )
                .unwrap_or_else(|_| PrometheusBuilder::new());
            let recorder = builder.build_recorder();
            let handle = recorder.handle();
            let _ = metrics::set_global_recorder(recorder);
            describe_metrics();
            handle
        })
        .clone()
}

/// The `# HELP` lines of `/metrics`.
fn describe_metrics() {
    use metrics::{Unit, describe_counter, describe_gauge, describe_histogram};
    describe_gauge!("swayfit_queue_depth", "Fits waiting in the queue.");
    describe_gauge!(
        "swayfit_fits_running",
        "Fits being fitted now, by any instance."
    );
    describe_gauge!("swayfit_fits", "Stored fits by status.");
    describe_gauge!(
        "swayfit_fitting_threads_busy",
        "Threads of this process busy fitting (replicates included)."
    );
    describe_gauge!(
        "swayfit_fitting_threads_max",
        "Most threads this process fits with (--workers)."
    );
    describe_counter!(
        "swayfit_fits_finished_total",
        "Fits this process finished, by outcome."
    );
    describe_histogram!(
        "swayfit_fit_duration_seconds",
        Unit::Seconds,
        "Wall time of finished fits."
    );
}
