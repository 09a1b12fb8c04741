//! Service configuration: one typed struct, read from flags and the environment.
use clap::{Args, ValueEnum};
use std::net::SocketAddr;
use std::time::Duration;

/// The defaults of the flags below, written once for clap and for [`Config::default`].
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";
const DEFAULT_MAX_TIME_LIMIT_MS: u64 = 60_000;
const DEFAULT_MAX_SWEEP_TIME_MS: u64 = 300_000;
const DEFAULT_MAX_BODY_BYTES: usize = 1 << 20;
const DEFAULT_MAX_SWEEP_POINTS: usize = 2_500;
const DEFAULT_MAX_SCENARIOS: usize = 100;
const DEFAULT_MAX_SWEEP_STEPS: usize = 100_000;
const DEFAULT_SHUTDOWN_GRACE_S: u64 = 10;
const DEFAULT_MAX_CONNECTIONS: usize = 4096;
const DEFAULT_HEADER_READ_TIMEOUT_MS: u64 = 10_000;
const DEFAULT_BODY_READ_TIMEOUT_MS: u64 = 10_000;
const DEFAULT_WRITE_STALL_TIMEOUT_MS: u64 = 10_000;

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line.
    Json,
}

/// Configuration of `wheelopt serve`.
#[derive(Debug, Clone, Args)]
pub struct Config {
    /// Address to listen on.
    #[arg(
        long,
        env = "WHEELOPT_ADDR",
        default_value = DEFAULT_ADDR
    )]
    pub addr: SocketAddr,
    /// Solves (and sweeps) running at once; further requests get 503 at once. Default: the number of
    /// cores available to the process (container CPU limits included).
    #[arg(long, env = "WHEELOPT_MAX_IN_FLIGHT")]
    pub max_in_flight: Option<usize>,
    /// Ceiling on `solver.time_limit_ms` (ms).
    #[arg(
        long,
        env = "WHEELOPT_MAX_TIME_LIMIT_MS",
        default_value_t = DEFAULT_MAX_TIME_LIMIT_MS
    )]
    pub max_time_limit_ms: u64,
    /// Wall-clock budget of one whole sweep or fleet (ms): points (robots) not reached by then
    /// are answered `time_limit` at once, without a plan, so an answer is due within this budget.
    #[arg(
        long,
        env = "WHEELOPT_MAX_SWEEP_TIME_MS",
        default_value_t = DEFAULT_MAX_SWEEP_TIME_MS
    )]
    pub max_sweep_time_ms: u64,
    /// Largest request body accepted (bytes).
    #[arg(long, env = "WHEELOPT_MAX_BODY_BYTES", default_value_t = DEFAULT_MAX_BODY_BYTES)]
    pub max_body_bytes: usize,
    /// Most points (scenarios × energy weights × time weights) in one sweep.
    #[arg(
        long,
        env = "WHEELOPT_MAX_SWEEP_POINTS",
        default_value_t = DEFAULT_MAX_SWEEP_POINTS
    )]
    pub max_sweep_points: usize,
    /// Most steps in one sweep, its points times N: what a sweep holds in memory grows with it,
    /// by at most about 0.6 kB a step (every point's plan and its continuation rounds').
    #[arg(
        long,
        env = "WHEELOPT_MAX_SWEEP_STEPS",
        default_value_t = DEFAULT_MAX_SWEEP_STEPS
    )]
    pub max_sweep_steps: usize,
    /// Most scenarios in one sweep.
    #[arg(
        long,
        env = "WHEELOPT_MAX_SCENARIOS",
        default_value_t = DEFAULT_MAX_SCENARIOS
    )]
    pub max_scenarios: usize,
    /// Most robots in one fleet (/fleet); each later robot keeps clear of the earlier ones as
    /// moving obstacles, so at most 33 whatever this says.
    #[arg(
        long,
        env = "WHEELOPT_MAX_FLEET_ROBOTS",
        default_value_t = crate::fleet::DEFAULT_MAX_ROBOTS
    )]
    pub max_fleet_robots: usize,
    /// Seconds to let in-flight work finish after SIGTERM/Ctrl-C before it is cancelled.
    #[arg(
        long,
        env = "WHEELOPT_SHUTDOWN_GRACE_S",
        default_value_t = DEFAULT_SHUTDOWN_GRACE_S
    )]
    pub shutdown_grace_s: u64,
    /// Most open client connections; a connection past it is closed at once (counted in
    /// /metrics as `connections`).
    #[arg(long, env = "WHEELOPT_MAX_CONNECTIONS", default_value_t = DEFAULT_MAX_CONNECTIONS)]
    pub max_connections: usize,
    /// Time a client has to send a request's headers (ms), from its connection or from the end
    /// of its previous response: an idle kept-alive connection is closed after it too.
    #[arg(
        long,
        env = "WHEELOPT_HEADER_READ_TIMEOUT_MS",
        default_value_t = DEFAULT_HEADER_READ_TIMEOUT_MS
    )]
    pub header_read_timeout_ms: u64,
    /// Time a client has to send a whole request body (ms), answered 408 past it.
    #[arg(
        long,
        env = "WHEELOPT_BODY_READ_TIMEOUT_MS",
        default_value_t = DEFAULT_BODY_READ_TIMEOUT_MS
    )]
    pub body_read_timeout_ms: u64,
    /// Longest a client may leave a response unread while it is being sent (ms): the connection
    /// is then closed, and the work of its request cancelled.
    #[arg(
        long,
        env = "WHEELOPT_WRITE_STALL_TIMEOUT_MS",
        default_value_t = DEFAULT_WRITE_STALL_TIMEOUT_MS
    )]
    pub write_stall_timeout_ms: u64,
    /// Horizon of the solver workspace that each solver thread is given at start-up, with as
    /// many obstacles as the limits accept there, so that the first solves up to that size touch
    /// no fresh memory (about 11 kB a step and thread, 22 MB at 2000, the largest N; 0 for none):
    /// faulting in a fresh workspace of the largest N with obstacles takes about 13 ms.
    #[arg(
        long,
        env = "WHEELOPT_PREWARM_STEPS",
        default_value_t = crate::problem::MAX_STEPS
    )]
    pub prewarm_steps: usize,
    /// Log format.
    #[arg(long, env = "WHEELOPT_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Bearer token required by /solve, /sweep and /metrics when set (health endpoints stay open).
    #[arg(long, env = "WHEELOPT_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<String>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            addr: DEFAULT_ADDR.parse().expect("valid literal address"),
            max_in_flight: None,
            max_time_limit_ms: DEFAULT_MAX_TIME_LIMIT_MS,
            max_sweep_time_ms: DEFAULT_MAX_SWEEP_TIME_MS,
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            max_sweep_points: DEFAULT_MAX_SWEEP_POINTS,
            max_scenarios: DEFAULT_MAX_SCENARIOS,
            max_sweep_steps: DEFAULT_MAX_SWEEP_STEPS,
            max_fleet_robots: crate::fleet::DEFAULT_MAX_ROBOTS,
            shutdown_grace_s: DEFAULT_SHUTDOWN_GRACE_S,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            header_read_timeout_ms: DEFAULT_HEADER_READ_TIMEOUT_MS,
            body_read_timeout_ms: DEFAULT_BODY_READ_TIMEOUT_MS,
            write_stall_timeout_ms: DEFAULT_WRITE_STALL_TIMEOUT_MS,
            prewarm_steps: crate::problem::MAX_STEPS,
            log_format: LogFormat::Text,
            api_token: None,
        }
    }
}

impl Config {
    /// Slots for concurrent solves.
    pub fn slots(&self) -> usize {
        self.max_in_flight
            .unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            })
            .max(1)
    }

    /// Budget of one whole sweep.
    pub fn sweep_budget(&self) -> Duration {
        Duration::from_millis(self.max_sweep_time_ms.max(1))
    }

    /// Ceiling on a solve's time limit.
    pub fn time_limit_ceiling(&self) -> Duration {
        Duration::from_millis(self.max_time_limit_ms.max(1))
    }
}
