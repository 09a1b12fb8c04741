//! The service's shared state and how work reaches the blocking pool: solve slots (503 when
//! none is free), cancellation when the client goes away or shutdown ends, and the metrics of
//! each solve.
use super::error::ApiError;
use super::metrics::{Metrics, ReasonLabels};
use crate::config::Config;
use crate::plan::Plan;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;

/// Shared state of the service.
#[derive(Clone)]
pub struct AppState {
    /// Configuration.
    pub config: Arc<Config>,
    /// Solve slots.
    pub slots: Arc<Semaphore>,
    /// Metrics.
    pub metrics: Arc<Metrics>,
    /// Set once shutdown begins (readiness goes 503).
    pub shutting_down: Arc<AtomicBool>,
    /// Set when in-flight work must stop (shutdown grace period over).
    pub abort: Arc<AtomicBool>,
}

impl AppState {
    /// State for `config`.
    pub fn new(config: Config) -> Self {
        let slots = Arc::new(Semaphore::new(config.slots()));
        Self {
            config: Arc::new(config),
            slots,
            metrics: Arc::new(Metrics::new()),
            shutting_down: Arc::new(AtomicBool::new(false)),
            abort: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// The response whose body is the chunks `rx` receives, as JSON or NDJSON: the `guard` travels
/// with the body, so that dropping it (the client gone) cancels the work; it is disarmed once
/// the work has sent everything.
pub(crate) fn streamed(
    rx: tokio::sync::mpsc::Receiver<Vec<u8>>,
    guard: CancelOnDrop,
    ndjson: bool,
) -> axum::response::Response {
    use axum::http::{HeaderValue, header};
    let stream = futures_util::stream::unfold((rx, guard), |(mut rx, mut guard)| async move {
        match rx.recv().await {
            Some(chunk) => Some((
                Ok::<_, std::convert::Infallible>(axum::body::Bytes::from(chunk)),
                (rx, guard),
            )),
            None => {
                guard.disarm();
                None
            }
        }
    });
    let mut resp = axum::response::Response::new(axum::body::Body::from_stream(stream));
    let kind = if ndjson {
        "application/x-ndjson"
    } else {
        "application/json"
    };
    let headers = resp.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(kind));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    headers.insert("x-accel-buffering", HeaderValue::from_static("no"));
    resp
}

/// Sets a solve's cancellation flag when the request future is dropped before the solve is done
/// (the client went away), and counts that.
pub(crate) struct CancelOnDrop {
    pub(crate) flag: Arc<AtomicBool>,
    pub(crate) metrics: Arc<Metrics>,
    pub(crate) armed: bool,
}

impl CancelOnDrop {
    /// The work finished: dropping no longer cancels.
    pub(crate) fn disarm(&mut self) {
        self.armed = false;
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if self.armed {
            self.flag.store(true, Ordering::Relaxed);
            self.metrics.solves_cancelled.inc();
        }
    }
}

/// Runs `work` on the blocking pool holding a solve slot (503 when none is free). `work` gets the
/// cancellation flags for its solver settings: a per-request flag, set if the client goes away
/// before the work ends, and the server's shutdown flag.
pub(crate) async fn on_blocking_pool<T: Send + 'static>(
    state: &AppState,
    work: impl FnOnce(Vec<Arc<AtomicBool>>) -> T + Send + 'static,
) -> Result<T, ApiError> {
    let slot = take_slot(state)?;
    let flag = Arc::new(AtomicBool::new(false));
    let cancel = vec![flag.clone(), state.abort.clone()];
    let mut guard = CancelOnDrop {
        flag,
        metrics: state.metrics.clone(),
        armed: true,
    };
    let result = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        // On a thread of the solver pool, whose workspaces are prewarmed: the solves a request
        // makes outside its parallel starts then touch no fresh memory either.
        rayon::scope(|_| work(cancel))
    })
    .await;
    guard.disarm();
    result.map_err(join_error)
}

/// Keeps the in-flight gauge and a slot for the life of a blocking solve.
pub(crate) struct SolveSlot {
    metrics: Arc<Metrics>,
    _permit: tokio::sync::OwnedSemaphorePermit,
}

impl SolveSlot {
    fn new(metrics: Arc<Metrics>, permit: tokio::sync::OwnedSemaphorePermit) -> Self {
        metrics.solves_in_flight.inc();
        Self {
            metrics,
            _permit: permit,
        }
    }
}

impl Drop for SolveSlot {
    fn drop(&mut self) {
        self.metrics.solves_in_flight.dec();
    }
}

/// Logs overload rejections at INFO, at most one line per [`OVERLOAD_LOG_INTERVAL`] with the
/// count since the last line: a burst of rejections must not flood the logs (/metrics counts each).
fn log_overload() {
    static SUPPRESSED: AtomicU64 = AtomicU64::new(0);
    static LAST: Mutex<Option<Instant>> = Mutex::new(None);
    SUPPRESSED.fetch_add(1, Ordering::Relaxed);
    let Ok(mut last) = LAST.try_lock() else {
        return;
    };
    if last.is_some_and(|t| t.elapsed() < OVERLOAD_LOG_INTERVAL) {
        return;
    }
    *last = Some(Instant::now());
    let count = SUPPRESSED.swap(0, Ordering::Relaxed);
    tracing::info!(
        rejected = count,
        "all solve slots busy: requests answered 503"
    );
}

/// The shortest interval between two overload log lines.
pub const OVERLOAD_LOG_INTERVAL: Duration = Duration::from_secs(1);

pub(crate) fn take_slot(state: &AppState) -> Result<SolveSlot, ApiError> {
    match state.slots.clone().try_acquire_owned() {
        Ok(p) => Ok(SolveSlot::new(state.metrics.clone(), p)),
        Err(_) => {
            state.metrics.reject("overload");
            log_overload();
            Err(ApiError::Overloaded)
        }
    }
}

pub(crate) fn record(metrics: &Metrics, plan: &Plan) {
    metrics
        .solve_duration
        .observe(plan.solver.solve_time.as_secs_f64());
    metrics
        .solves
        .get_or_create(&ReasonLabels {
            reason: super::status::Status::from(plan.status).name().into(),
        })
        .inc();
}

pub(crate) fn join_error(e: tokio::task::JoinError) -> ApiError {
    if e.is_panic() {
        let cause = e.into_panic();
        ApiError::Internal(format!(
            "solver panicked: {}",
            panic_message(cause.as_ref())
        ))
    } else {
        ApiError::Internal("solver task was cancelled".into())
    }
}

/// The text a panic was raised with.
pub(crate) fn panic_message(cause: &(dyn std::any::Any + Send)) -> String {
    cause
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| cause.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{StatusCode, header};
    use axum::response::IntoResponse;

    #[tokio::test]
    async fn a_panicking_solve_becomes_a_500_problem() {
        let err = tokio::task::spawn_blocking(|| -> u32 { panic!("boom") })
            .await
            .unwrap_err();
        let api = join_error(err);
        assert!(matches!(&api, ApiError::Internal(m) if m.contains("boom")));
        let resp = api.into_response();
        assert_eq!(resp.status(), StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(
            resp.headers()[header::CONTENT_TYPE],
            "application/problem+json"
        );
        let body = axum::body::to_bytes(resp.into_body(), 1 << 16)
            .await
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(v["status"], 500);
        // The cause is logged, not sent.
        assert!(!v["detail"].as_str().unwrap().contains("boom"));
    }
}
