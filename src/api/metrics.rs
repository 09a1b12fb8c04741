//! Prometheus metrics of the service (text exposition format).
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// Labels of the request counter.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RequestLabels {
    /// Matched route, e.g. `/solve`.
    pub route: String,
    /// HTTP status code.
    pub status: u16,
}

/// Labels naming a solver status or a rejection reason.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct ReasonLabels {
    /// The status or reason.
    pub reason: String,
}

/// All metrics, registered once.
pub struct Metrics {
    registry: Registry,
    /// Requests by route and status.
    pub requests: Family<RequestLabels, Counter>,
    /// Solve durations (s).
    pub solve_duration: Histogram,
    /// Solves running now.
    pub solves_in_flight: Gauge,
    /// Finished solves by status.
    pub solves: Family<ReasonLabels, Counter>,
    /// Solves stopped because their client went away.
    pub solves_cancelled: Counter,
    /// Requests rejected before solving, by reason (overload, unauthorized, connections).
    pub rejected: Family<ReasonLabels, Counter>,
    /// Client connections open now.
    pub connections_open: Gauge,
    /// Connections the server closed on a timeout, by reason (header_timeout, write_stall).
    pub connections_timed_out: Family<ReasonLabels, Counter>,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// Creates and registers the metrics.
    pub fn new() -> Self {
        let mut registry = Registry::with_prefix("wheelopt");
        let requests = Family::<RequestLabels, Counter>::default();
        let buckets = [
            0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0,
        ];
        let solve_duration = Histogram::new(buckets);
        let solves_in_flight = Gauge::default();
        let solves = Family::<ReasonLabels, Counter>::default();
        let solves_cancelled = Counter::default();
        let rejected = Family::<ReasonLabels, Counter>::default();
        let connections_open = Gauge::default();
        let connections_timed_out = Family::<ReasonLabels, Counter>::default();
        registry.register(
            "http_requests",
            "HTTP requests by route and status",
            requests.clone(),
        );
        registry.register(
            "solve_duration_seconds",
            "Wall time of each solve",
            solve_duration.clone(),
        );
        registry.register(
            "solves_in_flight",
            "Solves running now",
            solves_in_flight.clone(),
        );
        registry.register("solves", "Finished solves by solver status", solves.clone());
        registry.register(
            "solves_cancelled",
            "Solves stopped because the client disconnected",
            solves_cancelled.clone(),
        );
        registry.register(
            "rejected_requests",
            "Requests rejected before solving, by reason",
            rejected.clone(),
        );
        registry.register(
            "connections_open",
            "Client connections open now",
            connections_open.clone(),
        );
        registry.register(
            "connections_timed_out",
            "Connections closed on the header-read or write-stall timeout",
            connections_timed_out.clone(),
        );
        Self {
            registry,
            requests,
            solve_duration,
            solves_in_flight,
            solves,
            solves_cancelled,
            rejected,
            connections_open,
            connections_timed_out,
        }
    }

    /// The text exposition.
    pub fn render(&self) -> String {
        let mut out = String::new();
        if prometheus_client::encoding::text::encode(&mut out, &self.registry).is_err() {
            out.clear();
        }
        out
    }

    /// Counts a rejection.
    pub fn reject(&self, reason: &str) {
        self.rejected
            .get_or_create(&ReasonLabels {
                reason: reason.into(),
            })
            .inc();
    }
}
