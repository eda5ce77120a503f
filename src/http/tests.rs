//! In-process route tests: the router answered with `oneshot`, no socket.

use axum::body::{to_bytes, Body};
use axum::http::{Request, StatusCode};
use tower::ServiceExt;

use super::record::{
    AxisLive, AxisValues, BrakingPreview, LastMove, Learned, LiveSnapshot, MoveResult, TraceSample,
};
use super::*;

fn state() -> Arc<ConsoleState> {
    let cfg = Config::default();
    let (console, _publisher) = console(&cfg, Arc::new(ServerStats::default()));
    let s = console.state();
    let mut live = LiveSnapshot::default();
    live.controller.cycles = 42;
    live.controller.uptime_s = 0.42;
    live.controller.plc_alive = true;
    live.axes = vec![
        AxisLive::default(),
        AxisLive {
            values: AxisValues {
                position_m: 4.5,
                stage: 2,
                sway_deg: f64::NAN,
                learned: Learned {
                    braking: BrakingPreview {
                        speeds_mps: [0.08, 0.1, 0.12],
                        ropes_m: [1.0, 4.0, 8.0],
                        distance_m: [[0.01, 0.02, 0.03]; 3],
                        learned: true,
                    },
                    ..Learned::default()
                },
                ..AxisValues::default()
            },
            learned_changed_s: Some(0.3),
            target_m: 9.0,
            moves_total: 1,
            last_move: Some(LastMove {
                id: 7,
                error_m: 0.0012,
                duration_s: 16.2,
                max_sway_deg: 2.8,
                residual_sway_deg: 0.15,
            }),
            ..AxisLive::default()
        },
    ];
    live.axes[1].faults_total[3] = 2;
    live.controller.cycles = 42;
    s.live.try_publish(&live);
    s.push_move(FinishedMove {
        id: 7,
        axis: 1,
        start_s: 1.0,
        end_s: 17.2,
        from_m: 1.0,
        to_m: 9.0,
        error_m: 0.0012,
        duration_s: 16.2,
        max_sway_deg: 2.8,
        residual_sway_deg: 0.15,
        motion: crane_core::planner::MotionProfile::Paper,
        profile: Some(crane_core::planner::ProfileKind::Full),
        result: MoveResult::Arrived,
        trace: (0..3)
            .map(|k| TraceSample {
                t_s: k as f32 * 0.01,
                position_m: 1.0,
                speed_ref_mps: 0.1 * k as f32,
                sway_deg: 0.0,
                stage: 1,
            })
            .collect(),
        trace_truncated: false,
    });
    s
}

async fn call(s: &Arc<ConsoleState>, method: &str, uri: &str) -> (StatusCode, String, String) {
    let req = Request::builder()
        .method(method)
        .uri(uri)
        .body(Body::empty())
        .unwrap();
    let resp = router(s.clone()).oneshot(req).await.unwrap();
    let status = resp.status();
    let ct = resp
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let body = to_bytes(resp.into_body(), 1 << 24).await.unwrap();
    (status, ct, String::from_utf8_lossy(&body).into_owned())
}

#[tokio::test]
async fn get_routes_answer_with_their_content_types() {
    let s = state();
    let (st, ct, html) = call(&s, "GET", "/").await;
    assert_eq!(st, StatusCode::OK);
    assert!(ct.starts_with("text/html"), "{ct}");
    assert!(html.contains("/uPlot.iife.min.js") && !html.contains("http://"));
    let (st, ct, js) = call(&s, "GET", "/uPlot.iife.min.js").await;
    assert_eq!(
        (st, ct.starts_with("text/javascript")),
        (StatusCode::OK, true)
    );
    assert!(js.contains("uPlot"));
    let (st, _, _) = call(&s, "GET", "/uPlot.min.css").await;
    assert_eq!(st, StatusCode::OK);
    let (st, ct, _) = call(&s, "GET", "/metrics").await;
    assert_eq!(st, StatusCode::OK);
    assert!(ct.starts_with("text/plain; version=0.0.4"), "{ct}");
}

#[tokio::test]
async fn status_json_has_axes_and_no_nan() {
    let s = state();
    let (st, ct, body) = call(&s, "GET", "/api/status").await;
    assert_eq!((st, ct.as_str()), (StatusCode::OK, "application/json"));
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["cycles"], 42);
    assert_eq!(v["mode"], "running");
    assert_eq!(v["axes"][0]["name"], "bridge");
    assert_eq!(v["axes"][1]["name"], "trolley");
    assert_eq!(v["axes"][1]["stage_name"], "cruise");
    assert_eq!(v["axes"][1]["position_m"], 4.5);
    assert!(
        v["axes"][1]["sway_deg"].is_null(),
        "NaN must be null: {body}"
    );
    assert_eq!(v["axes"][1]["position_max_m"], 30.0);
    let b = &v["axes"][1]["learned"]["braking"];
    assert_eq!(b["source"], "learned", "{body}");
    assert_eq!(b["ropes_m"][1], 4.0, "{body}");
    assert_eq!(b["distance_m"][2][2], 0.03, "{body}");
    // serde_json's default float parser may be one ulp off (no `float_roundtrip`).
    let changed = v["axes"][1]["learned"]["changed_unix_s"].as_f64().unwrap();
    assert!((changed - (s.started_unix_s + 0.3)).abs() < 1e-6, "{body}");
    assert!(v["axes"][0]["learned"]["changed_unix_s"].is_null());
}

#[tokio::test]
async fn moves_list_and_csv() {
    let s = state();
    let (st, _, body) = call(&s, "GET", "/api/moves").await;
    assert_eq!(st, StatusCode::OK);
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    let m = &v[0];
    assert_eq!(m["id"], 7);
    assert_eq!(m["axis"], "trolley");
    assert_eq!(m["result"], "arrived");
    assert_eq!(m["profile"], "paper");
    assert_eq!(m["plan"], "full");
    assert_eq!(m["samples"], 3);
    assert_eq!(m["csv"], "/api/moves/7.csv");
    let (st, ct, csv) = call(&s, "GET", "/api/moves/7.csv").await;
    assert_eq!(st, StatusCode::OK);
    assert!(ct.starts_with("text/csv"));
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "t_s,position_m,speed_ref_mps,sway_deg,stage");
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[2], "0.0100,1.00000,0.10000,0.0000,1");
    for bad in [
        "/api/moves/8.csv",
        "/api/moves/7",
        "/api/moves/x.csv",
        "/api/moves/.csv",
    ] {
        assert_eq!(call(&s, "GET", bad).await.0, StatusCode::NOT_FOUND, "{bad}");
    }
}

#[tokio::test]
async fn metrics_have_the_contract_names() {
    let s = state();
    let text = metrics_with(
        &s,
        &[
            "crane_moves_total{axis=\"trolley\"} 1",
            "crane_faults_total{axis=\"trolley\",code=\"3\"} 2",
            "crane_last_move_error_meters{axis=\"trolley\"} 0.0012",
            "crane_last_move_duration_seconds{axis=\"trolley\"} 16.2",
            "crane_last_move_residual_sway_degrees{axis=\"trolley\"} 0.15",
            "# TYPE crane_cycle_lateness_seconds histogram",
            "crane_cycle_overruns_total 0",
            "crane_cycles_total 42",
            "crane_modbus_connections 0",
            "# TYPE crane_learned_delay_seconds gauge",
            "# TYPE crane_learned_moves gauge",
        ],
    )
    .await;
    // No last move on the bridge yet: no gauge rather than a made-up 0.
    assert!(!text.contains("crane_last_move_error_meters{axis=\"bridge\"}"));
    for line in text.lines().filter(|l| l.starts_with("# HELP")) {
        assert!(line.split_whitespace().count() > 3, "help text: {line}");
    }
}

#[tokio::test]
async fn other_methods_are_405_and_unknown_paths_404() {
    let s = state();
    for uri in [
        "/",
        "/metrics",
        "/api/status",
        "/api/moves",
        "/api/moves/7.csv",
        "/nope",
    ] {
        for method in ["POST", "PUT", "DELETE", "PATCH"] {
            let (st, _, _) = call(&s, method, uri).await;
            assert_eq!(st, StatusCode::METHOD_NOT_ALLOWED, "{method} {uri}");
        }
    }
    assert_eq!(call(&s, "GET", "/nope").await.0, StatusCode::NOT_FOUND);
    assert_eq!(call(&s, "GET", "/api").await.0, StatusCode::NOT_FOUND);
    assert_eq!(call(&s, "HEAD", "/metrics").await.0, StatusCode::OK);
}

#[test]
fn move_file_names() {
    assert_eq!(api::parse_move_file("17.csv"), Some(17));
    assert_eq!(api::parse_move_file("+17.csv"), None);
    assert_eq!(api::parse_move_file("17.CSV"), None);
    assert_eq!(api::parse_move_file("99999999999999999999999.csv"), None);
}

#[test]
fn old_moves_are_dropped_first() {
    let s = state();
    let first = s.recent_moves()[0].clone();
    for id in 100..100 + MOVES_KEPT as u64 {
        s.push_move(FinishedMove {
            id,
            ..(*first).clone()
        });
    }
    let ids: Vec<u64> = s.recent_moves().iter().map(|m| m.id).collect();
    assert_eq!(ids.len(), MOVES_KEPT);
    assert_eq!(ids[0], 100 + MOVES_KEPT as u64 - 1);
    assert!(s.find_move(7).is_none());
}

#[tokio::test]
async fn bodies_are_rendered_once_per_published_cycle() {
    let s = state();
    let (_, _, a) = call(&s, "GET", "/api/status").await;
    let mut live = s.live.read();
    live.axes[1].values.position_m = 5.5;
    s.live.try_publish(&live);
    let (_, _, b) = call(&s, "GET", "/api/status").await;
    assert_eq!(a, b, "same cycle: the cached body");
    live.controller.cycles += 1;
    s.live.try_publish(&live);
    let (_, _, c) = call(&s, "GET", "/api/status").await;
    assert!(c.contains("\"position_m\":5.5"), "{c}");
    let (_, _, m) = call(&s, "GET", "/metrics").await;
    assert!(
        m.contains("crane_axis_position_meters{axis=\"trolley\"} 5.5"),
        "{m}"
    );
}

#[tokio::test]
async fn live_history_is_sampled_once_per_new_snapshot() {
    let s = state();
    s.sample_history();
    s.sample_history();
    let mut live = s.live.read();
    live.controller.cycles += 10;
    live.controller.uptime_s += 0.1;
    live.axes[1].values.speed_ref_mps = 0.25;
    s.live.try_publish(&live);
    s.sample_history();
    let (st, _, body) = call(&s, "GET", "/api/live").await;
    assert_eq!(st, StatusCode::OK);
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["uptime_s"].as_array().map(Vec::len), Some(2), "{body}");
    assert_eq!(v["axes"][1]["name"], "trolley");
    assert_eq!(v["axes"][1]["speed_ref_mps"][1], 0.25);
    assert!(v["axes"][1]["sway_deg"][0].is_null(), "NaN → null: {body}");
}

#[tokio::test]
async fn metrics_carry_the_crane_label_and_the_configured_delay() {
    let plain = state();
    let (_, _, text) = call(&plain, "GET", "/metrics").await;
    assert!(
        !text.contains("crane=\""),
        "no http.crane, no label:\n{text}"
    );
    assert!(
        text.contains("crane_configured_delay_seconds{axis=\"trolley\"} 0.15"),
        "{text}"
    );

    let mut cfg = Config::default();
    cfg.http.crane = Some("bay-3 crane 2".into());
    let (console, _publisher) = console(&cfg, Arc::new(ServerStats::default()));
    let s = console.state();
    s.live.try_publish(&plain.live.read());
    let text = metrics_with(
        &s,
        &[
            "crane_moves_total{crane=\"bay-3 crane 2\",axis=\"trolley\"} 1",
            "crane_plc_alive{crane=\"bay-3 crane 2\"} 1",
            "crane_cycle_lateness_seconds_count{crane=\"bay-3 crane 2\"}",
            "crane_configured_delay_seconds{crane=\"bay-3 crane 2\",axis=\"bridge\"} 0.15",
        ],
    )
    .await;
    // Every sample line carries it.
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
    {
        assert!(line.contains("crane=\"bay-3 crane 2\""), "{line}");
    }
    let (_, _, status) = call(&s, "GET", "/api/status").await;
    let v: serde_json::Value = serde_json::from_str(&status).unwrap();
    assert_eq!(v["crane"], "bay-3 crane 2");
    let (_, _, status) = call(&plain, "GET", "/api/status").await;
    let v: serde_json::Value = serde_json::from_str(&status).unwrap();
    assert!(v["crane"].is_null(), "{status}");
}

/// `/metrics` of `s`, checked to hold every one of `wants`.
async fn metrics_with(s: &Arc<ConsoleState>, wants: &[&str]) -> String {
    let (_, _, text) = call(s, "GET", "/metrics").await;
    for want in wants {
        assert!(text.contains(want), "missing {want:?} in\n{text}");
    }
    text
}
