//! `/metrics`: the live snapshot and the Modbus server's counters in the
//! Prometheus text format (0.0.4), encoded by `prometheus-client`.
//!
//! A fresh registry is filled from one snapshot per scrape, so every series of
//! one scrape comes from the same control cycle. Counter names get `_total`
//! and unit suffixes from the library (`crane_moves` → `crane_moves_total`).

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::atomic::AtomicU64;

use prometheus_client::encoding::{EncodeMetric, MetricEncoder, NoLabelSet};
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::exemplar::Exemplar;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::MetricType;
use prometheus_client::registry::{Registry, Unit};

use super::record::{Lateness, LiveSnapshot, FAULT_CODES};

// Every fault code has a counter (a code appended to the contract must grow FAULT_CODES).
const _: () = {
    let all = crane_core::control::FaultCode::ALL;
    let mut i = 0;
    while i < all.len() {
        assert!((all[i].code() as usize) < FAULT_CODES);
        i += 1;
    }
};
use crate::server::ServerStats;

/// `Content-Type` of the answer.
pub use prometheus_client::encoding::prometheus_text::CONTENT_TYPE;

type Labels = Vec<(&'static str, String)>;
type FloatGauge = Gauge<f64, AtomicU64>;

/// Everything `/metrics` reports.
pub struct MetricsInput<'a> {
    pub axis_names: &'a [String],
    /// `http.crane`: added as the `crane` label to every series.
    pub crane: Option<&'a str>,
    /// Per axis, the configured `dead_time_s`.
    pub configured_delay_s: &'a [f64],
    pub live: &'a LiveSnapshot,
    pub stats: &'a ServerStats,
    pub http_requests: u64,
}

/// The exposition text.
pub fn render(input: &MetricsInput<'_>) -> String {
    let mut reg = match input.crane {
        Some(name) => Registry::with_labels(std::iter::once((
            Cow::Borrowed("crane"),
            Cow::Owned(name.to_string()),
        ))),
        None => Registry::default(),
    };
    let live = input.live;
    let axis = |i: usize| -> Labels {
        vec![("axis", input.axis_names.get(i).cloned().unwrap_or_default())]
    };

    let moves = Family::<Labels, Counter>::default();
    let faults = Family::<Labels, Counter>::default();
    let error = Family::<Labels, FloatGauge>::default();
    let duration = Family::<Labels, FloatGauge>::default();
    let residual = Family::<Labels, FloatGauge>::default();
    let max_sway = Family::<Labels, FloatGauge>::default();
    let position = Family::<Labels, FloatGauge>::default();
    let speed_ref = Family::<Labels, FloatGauge>::default();
    let sway = Family::<Labels, FloatGauge>::default();
    let stage = Family::<Labels, Gauge>::default();
    let fault = Family::<Labels, Gauge>::default();
    let speed_ratio = Family::<Labels, FloatGauge>::default();
    let delay = Family::<Labels, FloatGauge>::default();
    let configured_delay = Family::<Labels, FloatGauge>::default();
    let learned_moves = Family::<Labels, Gauge>::default();
    for (i, a) in live.axes.iter().enumerate() {
        let l = axis(i);
        moves.get_or_create(&l).inc_by(a.moves_total);
        // The codes that exist (7–10 are not fault codes).
        for code in crane_core::control::FaultCode::ALL.map(|c| usize::from(c.code())) {
            let mut lc = l.clone();
            lc.push(("code", code.to_string()));
            faults
                .get_or_create(&lc)
                .inc_by(a.faults_total.get(code).copied().unwrap_or(0));
        }
        if let Some(m) = a.last_move {
            error.get_or_create(&l).set(m.error_m);
            duration.get_or_create(&l).set(m.duration_s);
            residual.get_or_create(&l).set(m.residual_sway_deg);
            max_sway.get_or_create(&l).set(m.max_sway_deg);
        }
        position.get_or_create(&l).set(a.values.position_m);
        speed_ref.get_or_create(&l).set(a.values.speed_ref_mps);
        sway.get_or_create(&l).set(a.values.sway_deg);
        stage.get_or_create(&l).set(i64::from(a.values.stage));
        fault.get_or_create(&l).set(i64::from(a.values.fault));
        speed_ratio
            .get_or_create(&l)
            .set(a.values.learned.speed_ratio);
        delay.get_or_create(&l).set(a.values.learned.delay_s);
        if let Some(&d) = input.configured_delay_s.get(i) {
            configured_delay.get_or_create(&l).set(d);
        }
        learned_moves
            .get_or_create(&l)
            .set(i64::from(a.values.learned.moves));
    }
    let degrees = || Unit::Other("degrees".into());
    reg.register(
        "crane_moves",
        "Moves finished (any result), per axis",
        moves,
    );
    reg.register(
        "crane_faults",
        "Faults latched, per axis and fault code (docs/PLC.md)",
        faults,
    );
    reg.register_with_unit(
        "crane_last_move_error",
        "Last move: target minus laser position at standstill",
        Unit::Meters,
        error,
    );
    reg.register_with_unit(
        "crane_last_move_duration",
        "Last move: from acceptance to the end of motion",
        Unit::Seconds,
        duration,
    );
    reg.register_with_unit(
        "crane_last_move_residual_sway",
        "Last move: amplitude of the model sway estimate after settling",
        degrees(),
        residual,
    );
    reg.register_with_unit(
        "crane_last_move_max_sway",
        "Last move: largest model sway estimate",
        degrees(),
        max_sway,
    );
    reg.register_with_unit(
        "crane_axis_position",
        "Laser position the PLC wrote",
        Unit::Meters,
        position,
    );
    reg.register_with_unit(
        "crane_axis_speed_ref",
        "Speed reference published to the drive, m/s",
        Unit::Other("meters_per_second".into()),
        speed_ref,
    );
    reg.register_with_unit("crane_axis_sway", "Model sway estimate", degrees(), sway);
    reg.register(
        "crane_axis_stage",
        "Planner stage (0..8, docs/PLC.md)",
        stage,
    );
    reg.register("crane_axis_fault", "Latched fault code, 0 = none", fault);
    reg.register(
        "crane_learned_speed_ratio",
        "Measured/commanded speed ratio the planner uses",
        speed_ratio,
    );
    reg.register_with_unit(
        "crane_learned_delay",
        "Drive delay the planner compensates",
        Unit::Seconds,
        delay,
    );
    reg.register_with_unit(
        "crane_configured_delay",
        "Drive delay the config gives (dead_time_s), the learned delay's start",
        Unit::Seconds,
        configured_delay,
    );
    reg.register(
        "crane_learned_moves",
        "Moves the learned values come from",
        learned_moves,
    );

    let c = &live.controller;
    reg.register_with_unit(
        "crane_cycle_lateness",
        "Wake-up lateness of the control cycle",
        Unit::Seconds,
        ConstHistogram(c.lateness),
    );
    reg.register(
        "crane_cycle_overruns",
        "Missed or late control cycles",
        counter(u64::from(c.overruns)),
    );
    reg.register("crane_cycles", "Control cycles run", counter(c.cycles));
    reg.register_with_unit(
        "crane_cycle_max",
        "Longest control cycle execution",
        Unit::Seconds,
        float_gauge(f64::from(c.cycle_max_us) * 1e-6),
    );
    reg.register_with_unit(
        "crane_uptime",
        "Time since the control loop started",
        Unit::Seconds,
        float_gauge(c.uptime_s),
    );
    reg.register(
        "crane_plc_alive",
        "1 while the PLC heartbeat is alive",
        int_gauge(i64::from(c.plc_alive)),
    );
    reg.register_with_unit(
        "crane_rope_length",
        "Rope length the PLC wrote",
        Unit::Meters,
        float_gauge(c.rope_length_m),
    );

    let s = input.stats.snapshot();
    let by_function = Family::<Labels, Counter>::default();
    for (f, n) in input.stats.responses.by_function() {
        by_function
            .get_or_create(&vec![("function", f.to_string())])
            .inc_by(n);
    }
    let exceptions = Family::<Labels, Counter>::default();
    for (code, n) in input.stats.responses.exceptions() {
        exceptions
            .get_or_create(&vec![("code", code.to_string())])
            .inc_by(n);
    }
    reg.register(
        "crane_modbus_requests",
        "Modbus requests answered, by function code",
        by_function,
    );
    reg.register(
        "crane_modbus_exceptions",
        "Modbus exception responses, by exception code",
        exceptions,
    );
    reg.register(
        "crane_modbus_connections",
        "Modbus/TCP connections open now",
        int_gauge(i64::try_from(s.connections).unwrap_or(i64::MAX)),
    );
    reg.register(
        "crane_modbus_connections_accepted",
        "Modbus/TCP connections admitted",
        counter(s.connections_accepted),
    );
    reg.register(
        "crane_modbus_connections_refused",
        "Modbus/TCP connections refused (peer not in server.clients, server full of writers, or too many TLS handshakes in flight)",
        counter(s.connections_refused),
    );
    reg.register(
        "crane_modbus_connections_displaced",
        "Modbus/TCP connections closed to make room for a new one",
        counter(s.connections_displaced),
    );
    reg.register(
        "crane_modbus_frames_rejected",
        "Modbus frames the guard did not forward",
        counter(s.frames_rejected),
    );
    let denied = Family::<Labels, Counter>::default();
    for (role, function, n) in input.stats.denied.all() {
        denied
            .get_or_create(&vec![("role", role), ("function", function.to_string())])
            .inc_by(n);
    }
    reg.register(
        "crane_modbus_denied",
        "Modbus requests answered exception 01 because the connection's role (TLS certificate; \"plain\" = plain Modbus/TCP) or address (server.writers) does not allow them",
        denied,
    );
    let get = |a: &AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
    reg.register(
        "crane_modbus_tls_handshakes_failed",
        "Modbus/TCP Security handshakes that failed (certificate refused, protocol, timeout)",
        counter(get(&input.stats.tls_handshakes_failed)),
    );
    reg.register(
        "crane_modbus_tls_handshake_timeouts",
        "Modbus/TCP Security handshakes not finished within server.tls.handshake_timeout_ms",
        counter(get(&input.stats.tls_handshake_timeouts)),
    );
    reg.register(
        "crane_http_requests",
        "Console HTTP requests served",
        counter(input.http_requests),
    );

    let mut out = String::new();
    // Writing into a String cannot fail.
    let _ = prometheus_client::encoding::prometheus_text::encode(&mut out, &reg);
    out
}

fn counter(v: u64) -> Counter {
    let c = Counter::default();
    c.inc_by(v);
    c
}

fn float_gauge(v: f64) -> FloatGauge {
    let g = FloatGauge::default();
    g.set(v);
    g
}

fn int_gauge(v: i64) -> Gauge {
    let g = Gauge::default();
    g.set(v);
    g
}

/// A histogram whose buckets were counted on the control thread.
#[derive(Debug)]
struct ConstHistogram(Lateness);

impl EncodeMetric for ConstHistogram {
    fn encode(&self, mut encoder: MetricEncoder) -> Result<(), std::fmt::Error> {
        let buckets = self.0.buckets();
        encoder.encode_histogram::<NoLabelSet>(
            self.0.sum_s,
            self.0.count,
            &buckets,
            None::<&HashMap<usize, Exemplar<NoLabelSet, f64>>>,
        )
    }

    fn metric_type(&self) -> MetricType {
        MetricType::Histogram
    }
}
