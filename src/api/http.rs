//! The HTTP service: routes, handlers and middleware. `app(state)` builds the router that `main`
//! serves and the integration tests talk to.
use super::dto::{
    SolvePlotRequest, SolveRequest, SolveResponse, SweepPoint, SweepRequest, SweepResponse,
    SweepSummary, SweepSummaryLine,
};
use super::error::{ApiError, ProblemDetails};
use super::metrics::{Metrics, ReasonLabels, RequestLabels};
use super::openapi::ApiDoc;
use super::plot::{PlotJob, plan_svg, solve_plot_job, sweep_svg};
use super::sweep::{point_of, summarize, validate_sweep};
use crate::config::Config;
use crate::plan::Plan;
use axum::body::Body;
use axum::extract::{FromRequest, MatchedPath, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use tokio::sync::{Semaphore, mpsc};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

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

/// The router: every route, with request ids, tracing, metrics, body limit and authentication.
pub fn app(state: AppState) -> Router {
    let protected = Router::new()
        .route("/solve", post(solve))
        .route("/sweep", post(sweep))
        .route("/solve/plot", post(solve_plot))
        .route("/sweep/plot", post(sweep_plot))
        .route("/metrics", get(metrics))
        .route_layer(middleware::from_fn_with_state(state.clone(), authenticate));
    Router::new()
        .merge(protected)
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .merge(SwaggerUi::new("/docs").url("/openapi.json", ApiDoc::openapi()))
        .fallback(not_found)
        .layer(axum::extract::DefaultBodyLimit::max(state.config.max_body_bytes))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(handler_panic))
        .layer(middleware::from_fn_with_state(state.clone(), count_requests))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(TraceLayer::new_for_http().make_span_with(|req: &Request| {
            let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
            tracing::info_span!("request", method = %req.method(), uri = %req.uri(), request_id = %id)
        }))
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .with_state(state)
}

/// JSON body extractor whose rejections come out as problem+json.
pub struct ApiJson<T>(pub T);

impl<T, S> FromRequest<S> for ApiJson<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
    AppState: axum::extract::FromRef<S>,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let limit = <AppState as axum::extract::FromRef<S>>::from_ref(state)
            .config
            .max_body_bytes;
        match Json::<super::object::Obj<T>>::from_request(req, state).await {
            Ok(Json(v)) => Ok(ApiJson(v.0)),
            Err(r) => Err(ApiError::from_json_rejection(r, limit)),
        }
    }
}

async fn not_found() -> ApiError {
    ApiError::NotFound
}

/// A panic in a handler answers 500 problem+json instead of dropping the connection.
fn handler_panic(cause: Box<dyn std::any::Any + Send + 'static>) -> Response {
    ApiError::Internal(format!(
        "handler panicked: {}",
        panic_message(cause.as_ref())
    ))
    .into_response()
}

/// The text a panic was raised with.
fn panic_message(cause: &(dyn std::any::Any + Send)) -> String {
    cause
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| cause.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

async fn count_requests(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let resp = next.run(req).await;
    state
        .metrics
        .requests
        .get_or_create(&RequestLabels {
            route,
            status: resp.status().as_u16(),
        })
        .inc();
    resp
}

async fn authenticate(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(token) = state.config.api_token.as_deref() {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .unwrap_or("");
        use subtle::ConstantTimeEq;
        if !bool::from(given.as_bytes().ct_eq(token.as_bytes())) {
            state.metrics.reject("unauthorized");
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

/// Sets a solve's cancellation flag when the request future is dropped before the solve is done
/// (the client went away), and counts that.
struct CancelOnDrop {
    flag: Arc<AtomicBool>,
    metrics: Arc<Metrics>,
    armed: bool,
}

impl CancelOnDrop {
    /// The work finished: dropping no longer cancels.
    fn disarm(&mut self) {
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
async fn on_blocking_pool<T: Send + 'static>(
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
        work(cancel)
    })
    .await;
    guard.disarm();
    result.map_err(join_error)
}

/// Keeps the in-flight gauge and a slot for the life of a blocking solve.
struct SolveSlot {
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

fn take_slot(state: &AppState) -> Result<SolveSlot, ApiError> {
    match state.slots.clone().try_acquire_owned() {
        Ok(p) => Ok(SolveSlot::new(state.metrics.clone(), p)),
        Err(_) => {
            state.metrics.reject("overload");
            Err(ApiError::Overloaded)
        }
    }
}

fn record(metrics: &Metrics, plan: &Plan) {
    metrics
        .solve_duration
        .observe(plan.solver.solve_time.as_secs_f64());
    metrics
        .solves
        .get_or_create(&ReasonLabels {
            reason: plan.status.as_str().into(),
        })
        .inc();
}

fn join_error(e: tokio::task::JoinError) -> ApiError {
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

/// Solve one problem.
#[utoipa::path(
    post, path = "/solve", tag = "planning",
    request_body(content = SolveRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "A solver outcome (see `status`)", body = SolveResponse),
        (status = 400, description = "Malformed JSON", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not application/json", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 422, description = "Invalid values, naming the field", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 500, description = "Unexpected failure", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 503, description = "All solve slots busy; see Retry-After", body = ProblemDetails, content_type = "application/problem+json",
            headers(("Retry-After" = u32, description = "Seconds to wait"))),
    )
)]
pub async fn solve(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SolveRequest>,
) -> Result<Json<SolveResponse>, ApiError> {
    let job = req.to_job(state.config.time_limit_ceiling())?;
    let metrics = state.metrics.clone();
    let plan = on_blocking_pool(&state, move |cancel| {
        let mut settings = job.settings;
        settings.cancel = cancel;
        let plan = crate::search::solve(&job.problem, &settings, &job.strategy);
        if let Ok(p) = &plan {
            record(&metrics, p);
        }
        plan
    })
    .await?
    .map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(Json(SolveResponse::from(&plan)))
}

fn wants_ndjson(headers: &HeaderMap) -> bool {
    headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.split(',')
                .any(|p| p.trim().starts_with("application/x-ndjson"))
        })
}

/// Solve a grid of weights over one or more scenarios.
#[utoipa::path(
    post, path = "/sweep", tag = "planning",
    request_body(content = SweepRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "All points in (scenario, energy weight, time weight) order and a summary; with `Accept: application/x-ndjson`, one SweepPoint per line as they finish, then a SweepSummaryLine",
            content((SweepResponse = "application/json"), (SweepPoint = "application/x-ndjson"))),
        (status = 400, description = "Malformed JSON", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not application/json", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 422, description = "Invalid values, naming the field; too many points", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 500, description = "Unexpected failure", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 503, description = "All solve slots busy; see Retry-After", body = ProblemDetails, content_type = "application/problem+json",
            headers(("Retry-After" = u32, description = "Seconds to wait"))),
    )
)]
pub async fn sweep(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(req): ApiJson<SweepRequest>,
) -> Result<Response, ApiError> {
    let (tasks, mut settings, starts) = validate_sweep(&req, &state.config)?;
    let slot = take_slot(&state)?;
    let flag = Arc::new(AtomicBool::new(false));
    settings.cancel = vec![flag.clone(), state.abort.clone()];
    let include = req.include_solutions;
    let metrics = state.metrics.clone();
    let started = Instant::now();

    if wants_ndjson(&headers) {
        let (tx, rx) = mpsc::channel::<String>(64);
        let guard = CancelOnDrop {
            flag: flag.clone(),
            metrics: metrics.clone(),
            armed: true,
        };
        tokio::task::spawn_blocking(move || {
            let _slot = slot;
            let plans = crate::sweep::run(&tasks, &settings, starts, |_, task, plan| {
                record(&metrics, plan);
                let line =
                    serde_json::to_string(&point_of(task, plan, include)).unwrap_or_default();
                tx.blocking_send(line + "\n").is_ok()
            });
            let summary = summarize(&tasks, &plans, started);
            let _ = tx.blocking_send(
                serde_json::to_string(&SweepSummaryLine { summary }).unwrap_or_default() + "\n",
            );
        });
        // The guard travels with the body: dropping the stream (client gone) cancels the sweep.
        let stream = futures_util::stream::unfold(
            (rx, guard),
            |(mut rx, mut guard): (mpsc::Receiver<String>, CancelOnDrop)| async move {
                match rx.recv().await {
                    Some(line) => Some((Ok::<_, std::convert::Infallible>(line), (rx, guard))),
                    None => {
                        guard.disarm();
                        None
                    }
                }
            },
        );
        let mut resp = Response::new(Body::from_stream(stream));
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/x-ndjson"),
        );
        resp.headers_mut()
            .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
        resp.headers_mut()
            .insert("x-accel-buffering", HeaderValue::from_static("no"));
        return Ok(resp);
    }

    let mut guard = CancelOnDrop {
        flag,
        metrics: metrics.clone(),
        armed: true,
    };
    let result = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let plans = crate::sweep::run(&tasks, &settings, starts, |_, _, plan| {
            record(&metrics, plan);
            true
        });
        let points: Vec<SweepPoint> = tasks
            .iter()
            .zip(&plans)
            .filter_map(|(t, p)| p.as_ref().map(|p| point_of(t, p, include)))
            .collect();
        let summary: SweepSummary = summarize(&tasks, &plans, started);
        SweepResponse { points, summary }
    })
    .await;
    guard.armed = false;
    let body = result.map_err(join_error)?;
    Ok(Json(body).into_response())
}

fn svg_response(svg: String) -> Response {
    let mut resp = Response::new(Body::from(svg));
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("image/svg+xml"),
    );
    resp
}

/// Draw a plan as SVG: the top view with heading and footprint, the torques and the sampling
/// periods. The body is a SolveRequest (solved first, exactly as by /solve) or
/// `{"request", "plan"}` with an existing plan of that request (a SolveResponse will do).
#[utoipa::path(
    post, path = "/solve/plot", tag = "planning",
    request_body(content = SolvePlotRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The figure, 800 px wide", body = String, content_type = "image/svg+xml"),
        (status = 400, description = "Malformed JSON", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not application/json", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 422, description = "Invalid values, naming the field", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 500, description = "Unexpected failure", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 503, description = "All solve slots busy; see Retry-After", body = ProblemDetails, content_type = "application/problem+json",
            headers(("Retry-After" = u32, description = "Seconds to wait"))),
    )
)]
pub async fn solve_plot(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SolvePlotRequest>,
) -> Result<Response, ApiError> {
    let job = solve_plot_job(&req, state.config.time_limit_ceiling())?;
    let metrics = state.metrics.clone();
    let figure = on_blocking_pool(&state, move |cancel| match job {
        PlotJob::Draw(problem, plan) => {
            plan_svg(&problem, &plan).map_err(|e| ApiError::Internal(e.to_string()))
        }
        PlotJob::Solve(job) => {
            let mut settings = job.settings;
            settings.cancel = cancel;
            let plan = crate::search::solve(&job.problem, &settings, &job.strategy)
                .map_err(|e| ApiError::Internal(e.to_string()))?;
            record(&metrics, &plan);
            plan_svg(&job.problem, &plan).map_err(|e| ApiError::Internal(e.to_string()))
        }
    })
    .await??;
    Ok(svg_response(figure.svg))
}

/// Run a sweep and draw its trade-off figures as SVG (Figs. 8-10 of the paper: t_f against β per
/// α, E_optimal against α per β, normalised time and energy over the grid) for its first
/// scenario. Same body, validation and limits as /sweep.
#[utoipa::path(
    post, path = "/sweep/plot", tag = "planning",
    request_body(content = SweepRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The figure, 800 px wide", body = String, content_type = "image/svg+xml"),
        (status = 400, description = "Malformed JSON", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not application/json", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 422, description = "Invalid values, naming the field; too many points", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 500, description = "Unexpected failure", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 503, description = "All solve slots busy; see Retry-After", body = ProblemDetails, content_type = "application/problem+json",
            headers(("Retry-After" = u32, description = "Seconds to wait"))),
    )
)]
pub async fn sweep_plot(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SweepRequest>,
) -> Result<Response, ApiError> {
    let (tasks, mut settings, starts) = validate_sweep(&req, &state.config)?;
    let metrics = state.metrics.clone();
    let figure = on_blocking_pool(&state, move |cancel| {
        settings.cancel = cancel;
        let plans = crate::sweep::run(&tasks, &settings, starts, |_, _, plan| {
            record(&metrics, plan);
            true
        });
        sweep_svg(&tasks, &plans).map_err(|e| ApiError::Internal(e.to_string()))
    })
    .await??;
    Ok(svg_response(figure.svg))
}

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations", responses((status = 200, description = "Alive", body = String, content_type = "text/plain")))]
pub async fn healthz() -> &'static str {
    "ok"
}

/// Readiness: 503 once shutdown has begun.
#[utoipa::path(get, path = "/readyz", tag = "operations", responses(
    (status = 200, description = "Ready", body = String, content_type = "text/plain"),
    (status = 503, description = "Shutting down", body = String, content_type = "text/plain")))]
pub async fn readyz(State(state): State<AppState>) -> (StatusCode, &'static str) {
    if state.shutting_down.load(Ordering::Relaxed) {
        (StatusCode::SERVICE_UNAVAILABLE, "shutting down")
    } else {
        (StatusCode::OK, "ready")
    }
}

/// Prometheus metrics.
#[utoipa::path(get, path = "/metrics", tag = "operations", responses(
    (status = 200, description = "Prometheus text exposition", body = String, content_type = "text/plain"),
    (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json")))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    let mut r = state.metrics.render().into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
    );
    r
}

#[cfg(test)]
mod tests {
    use super::*;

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
