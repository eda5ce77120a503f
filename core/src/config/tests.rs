//! Config loading and validation tests: one per rule, each checking the key is named.

use std::collections::HashMap;
use std::time::Duration;

use super::*;

fn err(toml: &str) -> ConfigError {
    match from_toml_str(toml) {
        Ok(c) => panic!("accepted {toml:?}: {c:?}"),
        Err(e) => e,
    }
}

const AXIS: &str = "v_max = 1.0\nv_min = 0.1\ndead_time_s = 0.15\nbraking_table = [[0.08, 0.017], [0.15, 0.03]]\nbraking_table_rope_length = 4.0\nposition_limits = [0.0, 30.0]\n";

/// The default's axes with `extra` lines (overriding keys) appended to each.
fn axes_with(extra: &str) -> String {
    format!("[axes.bridge]\n{AXIS}\n[axes.trolley]\n{AXIS}{extra}\n")
}

/// A full axis table for `name`, the key `key` set to `value`.
fn axis_with(name: &str, key: &str, value: &str) -> String {
    let body: String = AXIS
        .lines()
        .filter(|l| !l.starts_with(&format!("{key} ")))
        .map(|l| format!("{l}\n"))
        .collect();
    format!("[axes.{name}]\n{body}{key} = {value}\n")
}

mod reporting;

#[track_caller]
fn refuses(toml: &str, key: &str, needle: &str) {
    let e = err(toml);
    assert!(
        e.mentions(key, needle),
        "expected `{key}: ..{needle}..` in:\n{e}"
    );
}

/// [`refuses`] for each `(toml, key, needle)`.
#[track_caller]
fn refuses_all(cases: &[(&str, &str, &str)]) {
    for &(toml, key, needle) in cases {
        refuses(toml, key, needle);
    }
}

#[test]
fn embedded_default_is_valid_and_carries_the_papers_numbers() {
    let c = Config::default();
    assert_eq!(c.server.listen, Some("127.0.0.1:5020".parse().unwrap()));
    assert_eq!(c.server.clients.len(), 2);
    assert_eq!(c.server.writers, c.server.clients);
    assert_eq!(c.server.max_connections, 8);
    assert_eq!(c.server.idle_timeout, Duration::from_secs(60));
    assert_eq!(c.server.unit_ids, vec![0, 1, 255]);
    assert_eq!(c.control.cycle, Duration::from_millis(10));
    assert_eq!(c.control.heartbeat_timeout, Duration::from_millis(500));
    assert_eq!(c.control.shutdown_timeout, Duration::from_secs(30));
    assert_eq!(
        (c.hoist.rope_length_min_m, c.hoist.rope_length_max_m),
        (0.5, 30.0)
    );
    assert_eq!(c.registers.word_order, WordOrder::HighFirst);
    assert_eq!(c.registers.base_address, 0);
    assert!(c.registers.addresses.is_empty());
    assert_eq!(c.log.level, "info");
    let names: Vec<_> = c.axes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["bridge", "trolley"]);
    for a in &c.axes {
        assert_eq!(a.planner.v_max_mps(), 1.0);
        assert_eq!(a.planner.v_min_mps(), 0.1);
        assert_eq!(a.planner.dead_time_s(), 0.15);
        assert_eq!(a.planner.braking_table_rope_length_m(), 4.0);
        assert_eq!(
            a.planner.braking_table().points(),
            &[(0.08, 0.017), (0.10, 0.020), (0.12, 0.024), (0.15, 0.030)]
        );
        assert_eq!((a.position_min_m, a.position_max_m), (0.0, 30.0));
        assert_eq!(a.position_noise_m, 0.005);
        assert_eq!(a.position_frozen_timeout, Duration::from_millis(1000));
    }
    assert_eq!(from_toml_str("").unwrap(), c);
    assert_eq!(load_with_env(None, HashMap::new()).unwrap(), c);
}

#[test]
fn file_values_override_the_default() {
    let c = from_toml_str(
        "[server]\nlisten = \"0.0.0.0:502\"\nwriters = [\"10.0.0.5\"]\n[control]\ncycle_ms = 20\n",
    )
    .unwrap();
    assert_eq!(c.server.listen.map(|a| a.port()), Some(502));
    assert_eq!(c.server.writers, vec!["10.0.0.5/32".parse().unwrap()]);
    assert_eq!(c.control.cycle, Duration::from_millis(20));
    assert_eq!(c.axes.len(), 2, "axes kept when the file has none");
}

#[test]
fn file_axes_replace_the_default_axes_and_are_ordered_by_name() {
    let axis = "v_max = 0.5\nv_min = 0.1\ndead_time_s = 0.1\nbraking_table = [[0.1, 0.02], [0.12, 0.024]]\nbraking_table_rope_length = 3.0\nposition_limits = [-1.0, 10.0]\n";
    let c = from_toml_str(&format!("[axes.zeta]\n{axis}[axes.alpha]\n{axis}")).unwrap();
    let names: Vec<_> = c.axes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["alpha", "zeta"]);
    assert_eq!(c.axes[0].position_noise_m, 0.005, "default applies");
}

#[test]
fn unknown_keys_are_refused_at_every_level() {
    refuses("bogus = 1", "bogus", "unknown section");
    refuses(
        "[server]\nlistn = \"1.2.3.4:5\"",
        "server",
        "unknown field `listn`",
    );
    refuses(
        &axes_with("v_maxx = 1.0"),
        "axes.trolley",
        "unknown field `v_maxx`",
    );
    refuses(
        "[registers]\nword_ordr = \"low_first\"",
        "registers",
        "unknown field `word_ordr`",
    );
}

#[test]
fn missing_axis_key_is_named() {
    refuses(
        "[axes.trolley]\nv_max = 1.0",
        "axes.trolley.v_min",
        "missing",
    );
}

#[test]
fn axis_speed_rules() {
    refuses(
        &axis_with("trolley", "v_min", "1.5"),
        "axes.trolley.v_min",
        "must be below v_max (1.0), got 1.5",
    );
    refuses(
        &axis_with("trolley", "v_max", "-1.0"),
        "axes.trolley.v_max",
        "> 0",
    );
    refuses(
        &axis_with("trolley", "v_min", "0.0"),
        "axes.trolley.v_min",
        "> 0",
    );
    refuses(
        &axis_with("trolley", "v_max", "inf"),
        "axes.trolley.v_max",
        "finite",
    );
    refuses(
        &axis_with("trolley", "v_max", "nan"),
        "axes.trolley.v_max",
        "finite",
    );
    refuses(
        &axis_with("bridge", "dead_time_s", "2.5"),
        "axes.bridge.dead_time_s",
        "[0, 2]",
    );
    refuses(
        &axis_with("bridge", "dead_time_s", "-0.1"),
        "axes.bridge.dead_time_s",
        "[0, 2]",
    );
    refuses(
        &axis_with("bridge", "braking_table_rope_length", "0.0"),
        "axes.bridge.braking_table_rope_length",
        "> 0",
    );
    refuses(
        &axis_with("bridge", "position_noise_m", "-1.0"),
        "axes.bridge.position_noise_m",
        ">= 0",
    );
    refuses(
        &axis_with("bridge", "position_frozen_timeout_ms", "5"),
        "axes.bridge.position_frozen_timeout_ms",
        "above control.cycle_ms",
    );
}

#[test]
fn braking_table_rules() {
    let k = "axes.trolley.braking_table";
    for t in [
        "[]",
        "[[0.1, 0.02], [0.1, 0.03]]",
        "[[0.12, 0.02], [0.1, 0.03]]",
        "[[0.1, -0.02]]",
        "[[0.0, 0.02]]",
        "[[0.1, inf]]",
    ] {
        let e = err(&axis_with("trolley", "braking_table", t));
        assert!(e.problems.iter().any(|p| p.key == k), "{t}: {e}");
    }
    refuses(
        &axis_with("trolley", "braking_table", "[[0.1, 0.02, 3.0]]"),
        k,
        "[v_b, d_b]",
    );
}

#[test]
fn position_and_rope_limits() {
    refuses(
        &axis_with("trolley", "position_limits", "[10.0, 0.0]"),
        "axes.trolley.position_limits",
        "below max",
    );
    refuses(
        &axis_with("trolley", "position_limits", "[0.0]"),
        "axes.trolley.position_limits",
        "[min, max]",
    );
    refuses(
        &axis_with("trolley", "position_limits", "[0.0, inf]"),
        "axes.trolley.position_limits",
        "finite",
    );
    refuses(
        "[hoist]\nrope_length_limits = [0.0, 10.0]",
        "hoist.rope_length_limits",
        "> 0",
    );
    refuses(
        "[hoist]\nrope_length_limits = [10.0, 1.0]",
        "hoist.rope_length_limits",
        "below max",
    );
}

#[test]
fn control_rules() {
    refuses_all(&[
        ("[control]\ncycle_ms = 0", "control.cycle_ms", "1..=1000"),
        ("[control]\ncycle_ms = 1001", "control.cycle_ms", "1..=1000"),
        (
            "[control]\ncycle_ms = 10.5",
            "control.cycle_ms",
            "must be an integer, got 10.5",
        ),
        (
            "[control]\nheartbeat_timeout_ms = 10",
            "control.heartbeat_timeout_ms",
            "above control.cycle_ms (10)",
        ),
        (
            "[control]\nshutdown_timeout_ms = -1",
            "control.shutdown_timeout_ms",
            "must be in",
        ),
    ]);
}

#[test]
fn server_rules() {
    refuses(
        "[server]\nlisten = \"localhost\"",
        "server.listen",
        "IP:port",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nmax_connections = 0",
        "server.max_connections",
        "1..=",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nidle_timeout_s = 0",
        "server.idle_timeout_s",
        "1..=",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nclients = [\"10.0.0.0/33\"]",
        "server.clients",
        "not an IP address",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nclients = []",
        "server.clients",
        "empty",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nwriters = [\"10.0.0.1/8\"]",
        "server.writers",
        "host bits",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nclients = [\"10.0.0.0/8\"]\nwriters = [\"192.168.0.1\"]",
        "server.writers",
        "not inside server.clients",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nunit_ids = [1, 256]",
        "server.unit_ids",
        "0..=255",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nunit_ids = [1, 1]",
        "server.unit_ids",
        "twice",
    );
}

#[test]
fn axis_name_and_count_rules() {
    let axis = "v_max = 0.5\nv_min = 0.1\ndead_time_s = 0.1\nbraking_table = [[0.1, 0.02], [0.12, 0.024]]\nbraking_table_rope_length = 3.0\nposition_limits = [0.0, 10.0]\n";
    for bad in [
        "Trolley",
        "1st",
        "a_very_long_axis_name",
        "controller",
        "\"tro-lley\"",
    ] {
        let e = err(&format!("[axes.{bad}]\n{axis}"));
        let key = format!("axes.{}", bad.trim_matches('"'));
        assert!(e.mentions(&key, "[a-z][a-z0-9_]*"), "{bad}: {e}");
    }
    assert!(from_toml_str(&format!("[axes.axis_16_chars_ab]\n{axis}")).is_ok());
    refuses("[axes]", "axes", "at least one axis");
}

#[test]
fn register_rules() {
    refuses(
        "[registers]\nword_order = \"middle\"",
        "registers.word_order",
        "high_first",
    );
    refuses(
        "[registers]\nbase_address = 70000",
        "registers.base_address",
        "0..=65535",
    );
    refuses(
        "[registers]\nbase_address = 65530",
        "registers.base_address",
        "past 65535",
    );
    refuses(
        "[registers.addresses]\n\"trolley.positon\" = 100",
        "registers.addresses.\"trolley.positon\"",
        "no such field",
    );
    refuses(
        "[registers.addresses]\n\"trolley.position\" = 65535",
        "registers.addresses.\"trolley.position\"",
        "past 65535",
    );
    refuses(
        "[registers.addresses]\n\"trolley.position\" = -1",
        "registers.addresses.\"trolley.position\"",
        "0..=65535",
    );
    refuses(
        "[registers.addresses]\n\"trolley.position\" = 100\n\"trolley.target\" = 101",
        "registers.addresses.\"trolley.target\"",
        "overlaps \"trolley.position\"",
    );
    let c =
        from_toml_str("[registers.addresses]\n\"trolley.position\" = 100\n\"plc.heartbeat\" = 500")
            .unwrap();
    assert_eq!(c.registers.addresses.len(), 2);
}

#[test]
fn http_console_rules() {
    let d = Config::default();
    assert_eq!(d.http.listen, Some("127.0.0.1:9020".parse().unwrap()));
    let off = from_toml_str("[http]\nlisten = \"\"").unwrap();
    assert_eq!(off.http.listen, None);
    let any = from_toml_str("[http]\nlisten = \"0.0.0.0:8080\"").unwrap();
    assert_eq!(any.http.listen, Some("0.0.0.0:8080".parse().unwrap()));
    refuses("[http]\nlisten = \"localhost\"", "http.listen", "IP:port");
    refuses(
        "[http]\nlisten = \"127.0.0.1:5020\"",
        "http.listen",
        "server.listen already",
    );
    refuses("[http]\nlisen = \"\"", "http", "unknown field `lisen`");
}

#[test]
fn http_crane_names_the_crane() {
    assert_eq!(Config::default().http.crane, None);
    let named = from_toml_str("[http]\ncrane = \"bay-3 crane 2\"").unwrap();
    assert_eq!(named.http.crane.as_deref(), Some("bay-3 crane 2"));
    let long = format!("[http]\ncrane = \"{}\"", "x".repeat(CRANE_NAME_MAX_LEN + 1));
    refuses_all(&[
        ("[http]\ncrane = \"\"", "http.crane", "must not be empty"),
        ("[http]\ncrane = \" bay 3\"", "http.crane", "white space"),
        (
            "[http]\ncrane = \"a\\tb\"",
            "http.crane",
            "control characters",
        ),
        (&long, "http.crane", "at most 64"),
    ]);
    assert!(
        crane_name(&"é".repeat(CRANE_NAME_MAX_LEN)).is_ok(),
        "characters, not bytes"
    );
}

/// Issue 13's case: a PLC engineer writes only the speeds of a new axis. One
/// run names the relation between the two present keys and every missing one.
#[test]
fn reserved_for_writers_and_realtime_rules() {
    let c = Config::default();
    assert_eq!(c.server.reserved_for_writers, 1);
    assert_eq!((c.control.realtime_priority, c.control.cpu), (None, None));
    let c = from_toml_str("[server]\nlisten = \"1.2.3.4:5\"\nmax_connections = 1").unwrap();
    assert_eq!(c.server.reserved_for_writers, 0, "default capped below max");
    let c = from_toml_str(
        "[server]\nlisten = \"1.2.3.4:5\"\nreserved_for_writers = 3\n[control]\nrealtime_priority = 40\ncpu = 1",
    )
    .unwrap();
    assert_eq!(c.server.reserved_for_writers, 3);
    assert_eq!(
        (c.control.realtime_priority, c.control.cpu),
        (Some(40), Some(1))
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nmax_connections = 4\nreserved_for_writers = 4",
        "server.reserved_for_writers",
        "below server.max_connections (4)",
    );
    refuses(
        "[server]\nlisten = \"1.2.3.4:5\"\nreserved_for_writers = -1",
        "server.reserved_for_writers",
        "0..=",
    );
    refuses(
        "[control]\nrealtime_priority = 100",
        "control.realtime_priority",
        "0..=99",
    );
    refuses("[control]\ncpu = -1", "control.cpu", "0..=1023");
}

#[test]
fn profile_and_a_max_rules() {
    use crate::planner::MotionProfile;
    let c = from_toml_str("").unwrap();
    assert!(c
        .axes
        .iter()
        .all(|a| a.planner.profile() == MotionProfile::Paper));
    assert!(c.axes.iter().all(|a| a.planner.a_max_mps2().is_none()));
    let direct = from_toml_str(&format!(
        "{}profile = \"direct\"\na_max = 0.4\n",
        axis_with("trolley", "profile", "\"direct\"")
            .lines()
            .filter(|l| !l.starts_with("profile"))
            .map(|l| format!("{l}\n"))
            .collect::<String>()
    ))
    .unwrap();
    let t = direct.axis("trolley").unwrap();
    assert_eq!(t.planner.profile(), MotionProfile::Direct);
    assert_eq!(t.planner.a_max_mps2(), Some(0.4));
    assert_eq!(
        from_toml_str(&axis_with("trolley", "profile", "\"paper\""))
            .unwrap()
            .axis("trolley")
            .unwrap()
            .planner
            .profile(),
        MotionProfile::Paper
    );
    refuses(
        &axis_with("trolley", "profile", "\"fast\""),
        "axes.trolley.profile",
        "must be \"paper\" or \"direct\", got \"fast\"",
    );
    refuses(
        &axis_with("trolley", "a_max", "0.5"),
        "axes.trolley.a_max",
        "profile = \"direct\" only",
    );
    for bad in ["0.0", "-1.0", "nan", "inf"] {
        refuses(
            &format!(
                "{}profile = \"direct\"\n",
                axis_with("trolley", "a_max", bad)
            ),
            "axes.trolley.a_max",
            "must be finite and > 0",
        );
    }
    // From the environment too.
    let env: HashMap<String, String> = [(
        "CRANE_PLANNER__AXES__TROLLEY__PROFILE".to_string(),
        "direct".to_string(),
    )]
    .into();
    let c = load_with_env(None, env).unwrap();
    assert_eq!(
        c.axis("trolley").unwrap().planner.profile(),
        MotionProfile::Direct
    );
}
