//! The console's move records over Modbus: a move that arrived and after
//! which the PLC's heartbeat lapses within the 1.5 s settle window is listed
//! as arrived (with its error), not as `fault 1`; the profile is listed by
//! name. The real daemon with the embedded default config (`paper`) and with
//! the trolley on `direct`; an ideal crane played by `daemon::rig`.

use crane_testkit::daemon;

use std::time::{Duration, Instant};

use crane_core::contract::Stage;
use crane_testkit::console::Daemon;
use crane_testkit::rig::{Rig, TROLLEY};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

#[test]
fn an_arrived_move_then_a_heartbeat_loss_within_1_5_s_is_listed_as_arrived_paper() {
    arrived_then_heartbeat_lost(None, "paper", Some("full"));
}

#[test]
fn an_arrived_move_then_a_heartbeat_loss_within_1_5_s_is_listed_as_arrived_direct() {
    let dir = tempfile::tempdir().unwrap();
    let toml = include_str!("../core/src/config/default.toml")
        .replace("[axes.trolley]\n", "[axes.trolley]\nprofile = \"direct\"\n");
    assert!(toml.contains("profile = \"direct\""));
    let path = daemon::config_file(&dir, &toml);
    arrived_then_heartbeat_lost(Some(&path), "direct", None);
}

/// Trolley 5 → 6 m, arrive, 0.1 s of PLC cycles, then the PLC stops; the
/// move's record as `/api/moves` lists it.
fn arrived_then_heartbeat_lost(
    config: Option<&std::path::Path>,
    profile: &str,
    plan: Option<&str>,
) {
    let d = Daemon::start(BIN, config);
    let (arrived_at, fault, rest_m) = daemon::rt().block_on(async {
        let mut r = Rig::new(BIN, d.modbus).await;
        let (result, _, _) = r.command(TROLLEY, 1, 6.0).await;
        assert_eq!(result, 0, "move refused");
        assert!(
            r.until_stage(Stage::Arrived.code(), Duration::from_secs(30))
                .await,
            "never arrived: stage {}",
            r.stage(TROLLEY)
        );
        let arrived_at = Instant::now();
        r.ticks(10).await;
        // The PLC stops: no heartbeat, nothing written. The daemon's 500 ms
        // heartbeat timeout fires inside the record's 1.5 s settle window.
        tokio::time::sleep(Duration::from_millis(1000)).await;
        r.read_all().await;
        (arrived_at, r.fault(TROLLEY), f64::from(r.pos[TROLLEY]))
    });
    assert_eq!(fault, 1, "the heartbeat loss did not latch fault 1");
    assert!(
        arrived_at.elapsed() < Duration::from_millis(1500),
        "fault checked {:?} after the arrival: not inside the settle window",
        arrived_at.elapsed()
    );

    // The record is finished 1.5 s after the motion ended.
    let end = Instant::now() + Duration::from_secs(5);
    let moves = loop {
        let (status, body) = d.get("/api/moves");
        assert_eq!(status, 200, "{body}");
        let v: serde_json::Value = serde_json::from_str(&body).unwrap();
        if v.as_array().is_some_and(|a| !a.is_empty()) || Instant::now() > end {
            break v;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let m = &moves[0];
    assert_eq!(m["axis"], "trolley", "{moves}");
    assert_eq!(m["result"], "arrived", "{moves}");
    assert_eq!(m["profile"], profile, "{moves}");
    assert_eq!(m["plan"].as_str(), plan, "{moves}");
    // The error the move had at its standstill: target − where the crane stands.
    let error_m = m["error_m"].as_f64().expect("an error");
    assert!(
        (error_m - (6.0 - rest_m)).abs() < 1e-3,
        "error {error_m} m, crane at {rest_m} m: {moves}"
    );
    // /api/status: the braking distances the next move would use, and when
    // the learned values last changed (if this move taught something).
    let (_, body) = d.get("/api/status");
    let status: serde_json::Value = serde_json::from_str(&body).unwrap();
    let learned = &status["axes"][1]["learned"];
    let b = &learned["braking"];
    assert!(
        matches!(b["source"].as_str(), Some("table" | "learned")),
        "{learned}"
    );
    let rows = b["distance_m"].as_array().expect("distance rows");
    assert_eq!(rows.len(), 3, "{learned}");
    for row in rows {
        let row: Vec<f64> = row
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(row.iter().all(|&d| d > 0.0 && d < 1.0), "{learned}");
    }
    // At the table's own rope (column 1) faster brakes go further. (Not at
    // every rope: the embedded table's coast is negative above 0.12 m/s — its
    // distances are shorter than its own ramp — so at a short rope's steep ramp
    // the prediction falls with speed; `learned show` shows the same.)
    let at = |v: usize| rows[v][1].as_f64().unwrap();
    assert!(at(0) < at(1) && at(1) < at(2), "{learned}");
    if learned["moves"].as_u64().unwrap_or(0) > 0 {
        assert!(learned["changed_unix_s"].as_f64().is_some(), "{learned}");
    } else {
        assert!(learned["changed_unix_s"].is_null(), "{learned}");
    }
    eprintln!("{profile}: learned {learned}");
    // The fault is counted for the axis all the same.
    let (_, metrics) = d.get("/metrics");
    assert!(
        metrics.lines().any(|l| l.starts_with("crane_faults_total")
            && l.contains("axis=\"trolley\"")
            && l.contains("code=\"1\"")
            && l.ends_with(" 1")),
        "fault 1 not counted:\n{metrics}"
    );
}
