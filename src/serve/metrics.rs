//! `GET /metrics`: the manager's counters in the Prometheus text format (the `prometheus`
//! crate's registry and text encoder, without its protobuf feature).

use prometheus::{
    Encoder, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge, Opts, Registry, TextEncoder,
};

pub struct Metrics {
    registry: Registry,
    /// HTTP requests by endpoint.
    pub requests: IntCounterVec,
    /// Error answers by code.
    pub errors: IntCounterVec,
    pub admissions: IntCounter,
    pub refusals: IntCounter,
    /// Seconds deciding one request (admission and suggestion search).
    pub latency: Histogram,
    pub active: IntGauge,
    /// Requests waiting for their solve (each behind a provisional hold).
    pub pending: IntGauge,
    pub cache_hits: IntGauge,
    pub cache_misses: IntGauge,
    /// Connections open now (served, not counting those refused `busy`).
    pub connections: IntGauge,
    /// `accept` calls that failed (EMFILE and the like), each retried after a back-off.
    pub accept_errors: IntCounter,
}

impl Metrics {
    pub fn new() -> Metrics {
        let registry = Registry::new();
        let requests = IntCounterVec::new(
            Opts::new("islc_http_requests_total", "HTTP requests received, by endpoint"),
            &["endpoint"],
        )
        .expect("invariant: valid metric");
        let errors = IntCounterVec::new(
            Opts::new("islc_http_errors_total", "Error answers (4xx, 5xx), by error code"),
            &["code"],
        )
        .expect("invariant: valid metric");
        let admissions =
            IntCounter::new("islc_admissions_total", "Requests admitted").expect("invariant: valid metric");
        let refusals = IntCounter::new("islc_refusals_total", "Requests refused (decided, not admitted)")
            .expect("invariant: valid metric");
        let latency = Histogram::with_opts(
            HistogramOpts::new(
                "islc_admission_seconds",
                "Seconds deciding one request (the admission and, for a refusal, the search for a later departure)",
            )
            .buckets(vec![0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]),
        )
        .expect("invariant: valid metric");
        let active = IntGauge::new("islc_active_reservations", "Reservations active now")
            .expect("invariant: valid metric");
        let pending =
            IntGauge::new("islc_pending_requests", "Requests waiting for their solve, each behind a hold")
                .expect("invariant: valid metric");
        let cache_hits =
            IntGauge::new("islc_situation_cache_hits", "Decisions taken from the situation cache")
                .expect("invariant: valid metric");
        let cache_misses =
            IntGauge::new("islc_situation_cache_misses", "Decisions computed (situation cache misses)")
                .expect("invariant: valid metric");
        let connections = IntGauge::new("islc_http_connections", "HTTP connections open now")
            .expect("invariant: valid metric");
        let accept_errors = IntCounter::new(
            "islc_http_accept_errors_total",
            "Failed accepts of a connection (e.g. too many open files), each retried after a back-off",
        )
        .expect("invariant: valid metric");
        for c in [
            Box::new(requests.clone()) as Box<dyn prometheus::core::Collector>,
            Box::new(errors.clone()),
            Box::new(admissions.clone()),
            Box::new(refusals.clone()),
            Box::new(latency.clone()),
            Box::new(active.clone()),
            Box::new(pending.clone()),
            Box::new(cache_hits.clone()),
            Box::new(cache_misses.clone()),
            Box::new(connections.clone()),
            Box::new(accept_errors.clone()),
        ] {
            registry.register(c).expect("invariant: distinct metric names");
        }
        Metrics {
            registry,
            requests,
            errors,
            admissions,
            refusals,
            latency,
            active,
            pending,
            cache_hits,
            cache_misses,
            connections,
            accept_errors,
        }
    }

    /// The text exposition format.
    pub fn render(&self) -> String {
        let mut buf = Vec::new();
        if TextEncoder::new().encode(&self.registry.gather(), &mut buf).is_err() {
            return String::new();
        }
        String::from_utf8(buf).unwrap_or_default()
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics::new()
    }
}
