//! The command line: `serve` (default), `solve FILE|-`, `sweep FILE|-`, `fleet FILE|-`, `plot`,
//! `bench`, `openapi`.
use super::solve::{DiscretizationMethod, Obstacle, SolveRequest, SolveResponse, ValidationError};
use super::sweep::{Answering, SweepPoint, SweepRequest, SweepResponse, answer, validate_sweep};
use super::{AppState, app};
use crate::config::{Config, LogFormat};
use crate::sweep::Continuation;
use clap::{Parser, Subcommand};
use std::io::{IsTerminal, Read};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Time-energy optimal motions for differential-drive robots.
#[derive(Debug, Parser)]
#[command(name = "wheelopt", version, about)]
pub struct Cli {
    /// What to do (default: serve).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Server configuration, when no subcommand is given (`serve` is then the default).
    #[command(flatten)]
    pub config: Config,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Serve the HTTP API (the default).
    Serve {
        /// Server configuration.
        #[command(flatten)]
        config: Config,
    },
    /// Solve a SolveRequest (a file, or - for stdin) and print the SolveResponse. The options
    /// override the request's fields of the same names.
    Solve {
        /// Request file, or - for standard input.
        file: String,
        /// Request fields to override.
        #[command(flatten)]
        overrides: SolveOverrides,
    },
    /// Run a SweepRequest (a file, or - for stdin) and print the SweepResponse.
    Sweep {
        /// Request file, or - for standard input.
        file: String,
    },
    /// Plan a FleetRequest (a file, or - for stdin) and print the FleetResponse.
    Fleet {
        /// Request file, or - for standard input.
        file: String,
    },
    /// Draw a plan, a sweep or a fleet as SVG: FILE holds a SolveRequest, {"request", "plan"},
    /// a SweepRequest, a saved SweepResponse or a FleetRequest (or - for stdin). Requests are
    /// solved first.
    Plot {
        /// Input file, or - for standard input.
        file: String,
        /// Output SVG file (default: standard output).
        #[arg(short, long)]
        output: Option<String>,
    },
    /// Benchmark the paper's cases: median solve time, iterations and objective.
    Bench {
        /// Solves per case.
        #[arg(long, default_value_t = 21)]
        repeat: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Multi-start count (default: the service's default).
        #[arg(long)]
        starts: Option<usize>,
        /// `discretization.method` of every case (default: the service's default, exact).
        #[arg(long, value_enum)]
        discretization: Option<DiscretizationMethod>,
    },
    /// Print the OpenAPI document.
    Openapi,
    /// Exit 0 when the server at --addr answers GET /healthz (for container health checks).
    Healthcheck {
        /// The server's address (an unspecified IP means this host).
        #[arg(long, env = "WHEELOPT_ADDR", default_value = crate::config::DEFAULT_ADDR)]
        addr: std::net::SocketAddr,
    },
}

/// `wheelopt solve` options that override fields of the request.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SolveOverrides {
    /// `discretization.method`: exact (the default), taylor2 (the paper's) or rk4.
    #[arg(long, value_enum)]
    pub discretization: Option<DiscretizationMethod>,
    /// `discretization.substeps`: RK4 substeps per period (1 to 32).
    #[arg(long)]
    pub substeps: Option<u64>,
    /// An obstacle X,Y,RADIUS (m); repeat for several. Replaces the request's obstacles.
    #[arg(long = "obstacle", value_name = "X,Y,RADIUS", value_parser = parse_obstacle)]
    pub obstacles: Vec<Obstacle>,
    /// `clearance`: the robot's own radius (m).
    #[arg(long)]
    pub clearance: Option<f64>,
    /// `goal.heading_wrap`: accept any goal heading φ_F + 2πk.
    #[arg(long)]
    pub heading_wrap: bool,
    /// `start.v_r` and `start.v_l`: start wheel speeds V_R,V_L (rad/s).
    #[arg(long, value_name = "V_R,V_L", value_parser = parse_pair)]
    pub start_speeds: Option<[f64; 2]>,
    /// `output.sample_period`: add the plan's fixed-rate `reference`, a sample every this many
    /// seconds (s).
    #[arg(long)]
    pub sample_period: Option<f64>,
}

fn numbers(text: &str, count: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    if v.len() == count {
        Ok(v)
    } else {
        Err(format!("expected {count} comma-separated numbers"))
    }
}

fn parse_obstacle(text: &str) -> Result<Obstacle, String> {
    let v = numbers(text, 3)?;
    Ok(Obstacle {
        x: v[0],
        y: v[1],
        radius: v[2],
    })
}

fn parse_pair(text: &str) -> Result<[f64; 2], String> {
    let v = numbers(text, 2)?;
    Ok([v[0], v[1]])
}

impl SolveOverrides {
    /// `req` with these overrides applied.
    pub fn apply(&self, mut req: SolveRequest) -> SolveRequest {
        if let Some(m) = self.discretization {
            req.discretization.method = m;
        }
        if let Some(n) = self.substeps {
            req.discretization.substeps = n;
        }
        if !self.obstacles.is_empty() {
            req.obstacles.clone_from(&self.obstacles);
        }
        if let Some(c) = self.clearance {
            req.clearance = c;
        }
        if self.heading_wrap {
            req.goal.heading_wrap = true;
        }
        if let Some([vr, vl]) = self.start_speeds {
            req.start.v_r = vr;
            req.start.v_l = vl;
        }
        if let Some(p) = self.sample_period {
            req.output.sample_period = Some(p);
        }
        req
    }
}

/// A command-line failure: message for stderr and exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Could not read the input.
    #[error("cannot read {0}: {1}")]
    Read(String, std::io::Error),
    /// Not JSON, or JSON of the wrong shape.
    #[error("invalid request in {file}: {message}")]
    Parse {
        /// Input name.
        file: String,
        /// What is wrong, with the field path.
        message: String,
    },
    /// Out-of-range values.
    #[error("invalid request in {0}: {1}")]
    Invalid(String, ValidationError),
    /// Could not write the output.
    #[error("cannot write {0}: {1}")]
    Write(String, std::io::Error),
    /// Server failure.
    #[error("{0}")]
    Serve(String),
}

fn read_input(file: &str) -> Result<String, CliError> {
    let mut text = String::new();
    if file == "-" {
        std::io::stdin()
            .read_to_string(&mut text)
            .map_err(|e| CliError::Read("stdin".into(), e))?;
    } else {
        text = std::fs::read_to_string(file).map_err(|e| CliError::Read(file.into(), e))?;
    }
    Ok(text)
}

/// The subcommand that reads a request of the kind `text` holds, if it is not `this` one: a
/// SweepRequest has `problem`, a SolveRequest `start` and `goal`.
fn other_kind(text: &str, this: &str) -> Option<&'static str> {
    let v: serde_json::Value = serde_json::from_str(text).ok()?;
    let o = v.as_object()?;
    let kind = if o.contains_key("robots") {
        "fleet"
    } else if o.contains_key("problem") {
        "sweep"
    } else if o.contains_key("start") && o.contains_key("goal") {
        "solve"
    } else {
        return None;
    };
    (kind != this).then_some(kind)
}

/// Parses JSON for the subcommand `this`, naming the path of a field of the wrong shape, and the
/// subcommand to use for a request of another kind.
fn parse<T: serde::de::DeserializeOwned>(
    file: &str,
    text: &str,
    this: &str,
) -> Result<T, CliError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de)
        .map(|o: super::object::Obj<T>| o.0)
        .map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let mut message = if path == "." || path.is_empty() {
                inner.to_string()
            } else {
                format!("{path}: {inner}")
            };
            if let Some(kind) = other_kind(text, this) {
                message.push_str(&format!(
                    " (this looks like a {kind} request: run `wheelopt {kind} {file}`)"
                ));
            }
            CliError::Parse {
                file: file.into(),
                message,
            }
        })
}

fn input_name(file: &str) -> String {
    if file == "-" {
        "stdin".into()
    } else {
        file.into()
    }
}

/// `wheelopt solve`.
pub fn solve_file(file: &str, overrides: &SolveOverrides) -> Result<String, CliError> {
    let text = read_input(file)?;
    let req: SolveRequest = overrides.apply(parse(&input_name(file), &text, "solve")?);
    let job = req
        .to_job(Config::default().time_limit_ceiling())
        .map_err(|e| CliError::Invalid(input_name(file), e))?;
    let plan = crate::search::solve(&job.problem, &job.settings, &job.strategy)
        .map_err(|e| CliError::Serve(e.to_string()))?;
    Ok(serde_json::to_string_pretty(&SolveResponse::of_job(&job, &plan)).unwrap_or_default())
}

/// `wheelopt sweep`.
pub fn sweep_file(file: &str) -> Result<String, CliError> {
    let text = read_input(file)?;
    let req: SweepRequest = parse(&input_name(file), &text, "sweep")?;
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default())
        .map_err(|e| CliError::Invalid(input_name(file), e))?;
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(tasks.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let mut points = Vec::with_capacity(tasks.len());
    let how = Answering {
        continuation: req
            .continuation
            .map_or(Continuation::Rounds, Continuation::from),
        ordered: true,
        include_solutions: req.include_solutions,
    };
    let summary = answer(&tasks, &settings, starts, how, None, |p: &SweepPoint| {
        if let Some(b) = &bar {
            b.inc(1);
        }
        points.push(p.clone());
        true
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let summary = summary.ok_or_else(|| CliError::Serve("the sweep was cancelled".into()))?;
    Ok(serde_json::to_string_pretty(&SweepResponse { points, summary }).unwrap_or_default())
}

/// `wheelopt fleet`.
pub fn fleet_file(file: &str) -> Result<String, CliError> {
    let text = read_input(file)?;
    let req: super::fleet::FleetRequest = parse(&input_name(file), &text, "fleet")?;
    let job = super::fleet::validate_fleet(&req, &Config::default())
        .map_err(|e| CliError::Invalid(input_name(file), e))?;
    let (_, resp) = job.run(None, |_| {});
    Ok(serde_json::to_string_pretty(&resp).unwrap_or_default())
}

/// `wheelopt plot`: the SVG text.
pub fn plot_file(file: &str) -> Result<String, CliError> {
    use super::plot::{
        PlotInput, PlotJob, parse_input, plan_svg, solve_plot_job, sweep_response_svg, sweep_svg,
    };
    let text = read_input(file)?;
    let name = input_name(file);
    let input = parse_input(&text).map_err(|message| CliError::Parse {
        file: name.clone(),
        message,
    })?;
    let ceiling = Config::default().time_limit_ceiling();
    let figure = match input {
        PlotInput::Fleet(req) => {
            let job = super::fleet::validate_fleet(&req, &Config::default())
                .map_err(|e| CliError::Invalid(name.clone(), e))?;
            let (fleet, _) = job.run(None, |_| {});
            return super::plot::fleet_svg(&job, &fleet)
                .map(|f| f.svg)
                .map_err(|e| CliError::Serve(e.to_string()));
        }
        PlotInput::SweepResponse(resp) => sweep_response_svg(&resp),
        PlotInput::SweepRequest(req) => {
            let (tasks, settings, starts) = validate_sweep(&req, &Config::default())
                .map_err(|e| CliError::Invalid(name.clone(), e))?;
            let continuation = req
                .continuation
                .map_or(Continuation::Rounds, Continuation::from);
            let plans = crate::sweep::collect(&tasks, &settings, starts, continuation);
            sweep_svg(&tasks, &plans)
        }
        PlotInput::Solve(req) => {
            match solve_plot_job(&req, ceiling).map_err(|e| CliError::Invalid(name.clone(), e))? {
                PlotJob::Draw(problem, plan, period) => plan_svg(&problem, &plan, period),
                PlotJob::Solve(job) => {
                    let plan = crate::search::solve(&job.problem, &job.settings, &job.strategy)
                        .map_err(|e| CliError::Serve(e.to_string()))?;
                    plan_svg(&job.problem, &plan, job.reference_period)
                }
            }
        }
    }
    .map_err(|e| CliError::Serve(e.to_string()))?;
    Ok(figure.svg)
}

/// `wheelopt bench`.
pub fn bench(
    repeat: usize,
    json: bool,
    starts: Option<usize>,
    discretization: Option<DiscretizationMethod>,
) -> Result<String, CliError> {
    let rows =
        super::bench::run(repeat, starts.unwrap_or(0), discretization).map_err(CliError::Serve)?;
    Ok(if json {
        serde_json::to_string_pretty(&rows).unwrap_or_default() + "\n"
    } else {
        super::bench::table(&rows)
    })
}

/// For the one-shot commands: logs to stderr only where `RUST_LOG` asks for it (for instance
/// `RUST_LOG=wheelopt=trace`, one line per interior-point iteration), so stdout stays the answer.
pub fn log_from_env() {
    if std::env::var_os("RUST_LOG").is_some() {
        init_tracing(LogFormat::Text);
    }
}

fn init_tracing(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,tower_http=info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Json => builder.json().try_init(),
        LogFormat::Text => builder.try_init(),
    };
}

/// Serves until SIGTERM or Ctrl-C, then drains: readiness goes 503, new connections stop, in-flight
/// work gets the grace period and is then cancelled; the process exits within about twice the grace.
pub async fn serve(config: Config) -> Result<(), CliError> {
    if config
        .api_token
        .as_deref()
        .is_some_and(|t| t.trim().is_empty())
    {
        // An empty token would turn authentication off without a word: refuse instead.
        return Err(CliError::Serve(
            "WHEELOPT_API_TOKEN (--api-token) is set but empty; unset it to serve without authentication".into(),
        ));
    }
    init_tracing(config.log_format);
    if let Some(files) = super::server::raise_open_file_limit()
        && files < config.max_connections as u64 + 64
    {
        tracing::warn!(
            files,
            max_connections = config.max_connections,
            "the open-file limit is below the connection cap: accepts fail before the cap"
        );
    }
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|e| CliError::Serve(format!("cannot listen on {}: {e}", config.addr)))?;
    let grace = Duration::from_secs(config.shutdown_grace_s);
    let steps = config.prewarm_steps;
    if tokio::task::spawn_blocking(move || crate::search::prewarm(steps))
        .await
        .is_ok()
        && steps > 0
    {
        tracing::info!(steps, "solver workspaces prewarmed");
    }
    let state = AppState::new(config);
    tracing::info!(addr = %listener.local_addr().map(|a| a.to_string()).unwrap_or_default(), slots = state.config.slots(), "wheelopt listening");
    let router = app(state.clone());
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let shutdown_state = state.clone();
    tokio::spawn(async move {
        shutdown_signal().await;
        tracing::info!("shutdown requested; draining");
        shutdown_state.shutting_down.store(true, Ordering::Relaxed);
        let _ = stop_tx.send(true);
        tokio::time::sleep(grace).await;
        tracing::warn!("grace period over; cancelling in-flight solves");
        shutdown_state.abort.store(true, Ordering::Relaxed);
        tokio::time::sleep(grace).await;
        tracing::error!("in-flight work did not finish; exiting");
        std::process::exit(1);
    });
    let mut rx = stop_rx;
    let limits = super::server::ConnectionLimits::of(&state.config);
    super::server::serve(
        listener,
        router,
        limits,
        state.metrics.clone(),
        async move {
            let _ = rx.wait_for(|v| *v).await;
        },
    )
    .await;
    tracing::info!("stopped");
    Ok(())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// `wheelopt healthcheck`-style probe used by the container's HEALTHCHECK: GET /healthz on `addr`.
pub async fn probe(addr: std::net::SocketAddr) -> bool {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let Ok(Ok(mut s)) =
        tokio::time::timeout(Duration::from_secs(2), tokio::net::TcpStream::connect(addr)).await
    else {
        return false;
    };
    let req = format!("GET /healthz HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    if s.write_all(req.as_bytes()).await.is_err() {
        return false;
    }
    let mut buf = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(2), s.read_to_end(&mut buf)).await;
    buf.starts_with(b"HTTP/1.1 200")
}
