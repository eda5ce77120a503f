//! Scenario files (`sim/scenarios/*.toml`): what the simulated PLC does, which
//! faults it injects and what the run must achieve.
//!
//! Steps run in order, one after the other (`move` waits for the axis to
//! finish unless `wait = false`). Steps with `at_s` are timed events instead:
//! they fire at that many seconds after the scenario started, whatever the
//! sequential steps are doing. The run ends when every step is done, every
//! timed event has fired and every axis is at rest, plus `settle_s`.

use std::collections::BTreeMap;
use std::path::Path;

use crane_sim::plant::PlantParams;
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seed of the plants' random effects (noise, chatter, brake slide); axis
    /// `i` (in config order) uses `seed + i`.
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub rope_length_m: f64,
    /// Overrides of the plant's parameters (every field optional); the
    /// scenario's `seed`, `rope_length_m` and per-axis initial positions win.
    #[serde(default)]
    pub plant: Option<PlantParams>,
    /// Per axis: initial position (axes not listed start at 0 m).
    #[serde(default)]
    pub axes: BTreeMap<String, AxisInit>,
    #[serde(default)]
    pub steps: Vec<Step>,
    #[serde(default)]
    pub expect: Vec<Expect>,
    /// Rest after every axis stopped before the final measurement, s.
    #[serde(default = "default_settle_s")]
    pub settle_s: f64,
    /// Hard limit on the whole run, s (a failed expectation when hit).
    #[serde(default = "default_timeout_s")]
    pub timeout_s: f64,
    /// `[[zones]]` as in the daemon's config: appended to the config the
    /// daemon gets, and the simulated load (trolley + l·sin θ) is checked
    /// against them every PLC cycle (entering one fails the run).
    #[serde(default)]
    pub zones: Vec<toml::Table>,
    /// `[[destinations]]` as in the daemon's config, appended with the zones.
    #[serde(default)]
    pub destinations: Vec<toml::Table>,
}

fn default_seed() -> u64 {
    1
}
fn default_settle_s() -> f64 {
    1.0
}
fn default_timeout_s() -> f64 {
    90.0
}
fn default_true() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisInit {
    #[serde(default)]
    pub initial_position_m: f64,
}

/// One entry of `steps`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Step {
    /// Command 1 to `target_m`; with `wait` (default) the next step starts when
    /// the axis is no longer moving.
    Move {
        axis: String,
        target_m: f64,
        #[serde(default = "default_true")]
        wait: bool,
        /// Fail the run unless `command_result` is this (e.g. 4 for a target
        /// outside the limits). Without it any result is only reported.
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Command 2 (controlled stop) at `at_s`.
    Stop {
        axis: String,
        at_s: f64,
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Command 3 (reset fault), sequential.
    Reset {
        axis: String,
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Command 4 (forget what was learned), sequential.
    Forget {
        axis: String,
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Wait `wait_s` seconds before the next sequential step.
    Wait { wait_s: f64 },
    /// The sim stops changing `plc.heartbeat` from `at_s` on.
    HeartbeatStop { at_s: f64 },
    /// The laser reads `jump_m` more than the truth from `at_s` on.
    LaserJump {
        axis: String,
        at_s: f64,
        jump_m: f64,
    },
    /// The laser keeps sending the value it had at `at_s`.
    LaserStuck { axis: String, at_s: f64 },
    /// The laser sends NaN from `at_s` (for `duration_s`, default to the end).
    LaserNan {
        axis: String,
        at_s: f64,
        #[serde(default)]
        duration_s: Option<f64>,
    },
    /// Close the TCP connection at `at_s` and keep it down for `down_s`
    /// (default 0); then the sim reconnects with backoff.
    DropConnection {
        at_s: f64,
        #[serde(default)]
        down_s: Option<f64>,
    },
    /// Kill the daemon (SIGKILL, like a crash) at `at_s` and start it again on
    /// the same port; only with `--spawn-daemon`.
    RestartDaemon { at_s: f64 },
    /// From `at_s` every plant hoists to `to_m` at `speed_mps` (the `2 l' θ'`
    /// pendulum); the sim writes the live rope length to `hoist.rope_length`.
    Hoist {
        at_s: f64,
        to_m: f64,
        speed_mps: f64,
    },
    /// Manual mode on `axis` (sequential): `<axis>.mode` = 1 with the joystick at rest
    /// for 0.3 s (it must read 0 to arm), then the joystick (`<axis>.manual_speed`)
    /// plays `speeds` = [[from s, m/s], ...] (seconds from then, each held until the
    /// next), 0 from `release_s`; the step ends when the axis is at rest after the
    /// release. The mode stays 1.
    Manual {
        axis: String,
        speeds: Vec<[f64; 2]>,
        release_s: f64,
    },
    /// Command 7 (guided commissioning), sequential: the next step starts when the
    /// axis is at rest after the daemon's runs (or at once when refused).
    Commission {
        axis: String,
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Command 6 to destination `id` on every axis of `axes` at once: the
    /// sim writes `<axis>.destination` first, then the commands in one
    /// cycle; with `wait` (default) the next step starts when all are at rest.
    Destination {
        axes: Vec<String>,
        id: u16,
        #[serde(default = "default_true")]
        wait: bool,
        /// Fail the run unless every axis answers this result.
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// Command 5 (damp the sway at standstill), sequential, as `commission`; recorded as
    /// a move to where the axis was.
    Damp {
        axis: String,
        #[serde(default)]
        expect_result: Option<u16>,
    },
    /// The sway sensor's counter stops (value held) from `at_s` for `duration_s`.
    SwaySensorFreeze {
        axis: String,
        at_s: f64,
        #[serde(default)]
        duration_s: Option<f64>,
    },
    /// The sway sensor reads NaN from `at_s` for `duration_s` (default: to the end).
    SwaySensorNan {
        axis: String,
        at_s: f64,
        #[serde(default)]
        duration_s: Option<f64>,
    },
    /// A gust pushes the load with `accel_mps2` (+ = larger positions) from `at_s`.
    Gust {
        axis: String,
        at_s: f64,
        duration_s: f64,
        accel_mps2: f64,
    },
}

impl Step {
    /// The firing time of a timed event, `None` for sequential steps.
    pub fn at_s(&self) -> Option<f64> {
        match self {
            Step::Stop { at_s, .. }
            | Step::HeartbeatStop { at_s }
            | Step::LaserJump { at_s, .. }
            | Step::LaserStuck { at_s, .. }
            | Step::LaserNan { at_s, .. }
            | Step::DropConnection { at_s, .. }
            | Step::Hoist { at_s, .. }
            | Step::SwaySensorFreeze { at_s, .. }
            | Step::SwaySensorNan { at_s, .. }
            | Step::Gust { at_s, .. }
            | Step::RestartDaemon { at_s } => Some(*at_s),
            Step::Move { .. }
            | Step::Reset { .. }
            | Step::Forget { .. }
            | Step::Wait { .. }
            | Step::Manual { .. }
            | Step::Commission { .. }
            | Step::Damp { .. }
            | Step::Destination { .. } => None,
        }
    }

    fn axis(&self) -> Option<&str> {
        match self {
            Step::Move { axis, .. }
            | Step::Stop { axis, .. }
            | Step::Reset { axis, .. }
            | Step::Forget { axis, .. }
            | Step::LaserJump { axis, .. }
            | Step::LaserStuck { axis, .. }
            | Step::LaserNan { axis, .. }
            | Step::Manual { axis, .. }
            | Step::Damp { axis, .. }
            | Step::SwaySensorFreeze { axis, .. }
            | Step::SwaySensorNan { axis, .. }
            | Step::Gust { axis, .. }
            | Step::Commission { axis, .. } => Some(axis),
            _ => None,
        }
    }
}

/// A condition on the end state of one axis; any unmet one makes `crane-sim
/// run` exit non-zero.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub axis: String,
    /// |true position − last accepted target| after settling, mm.
    #[serde(default)]
    pub final_error_max_mm: Option<f64>,
    /// Residual sway amplitude of the plant at the end, degrees.
    #[serde(default)]
    pub residual_sway_max_deg: Option<f64>,
    /// Largest |sway| of the plant during the run, degrees.
    #[serde(default)]
    pub max_sway_max_deg: Option<f64>,
    /// The latched `<axis>.fault` at the end.
    #[serde(default)]
    pub fault: Option<u16>,
    /// `<axis>.stage` at the end.
    #[serde(default)]
    pub stage: Option<u16>,
    /// Largest change of the speed reference between two reads, m/s (a
    /// controlled stop ramps; a jump to 0 would show as the full speed).
    #[serde(default)]
    pub max_ref_step_mps: Option<f64>,
    /// With `max_travel_m`: the true position must not move more than this
    /// from where it was at `after_s` (e.g. no motion on a stale command).
    #[serde(default)]
    pub after_s: Option<f64>,
    #[serde(default)]
    pub max_travel_m: Option<f64>,
    /// The PLC-side watchdog must (true) / must not (false) have seen the
    /// daemon lost.
    #[serde(default)]
    pub daemon_lost: Option<bool>,
    /// `<axis>.learned_delay_s` at the end within [min, max], s.
    #[serde(default)]
    pub learned_delay_min_s: Option<f64>,
    #[serde(default)]
    pub learned_delay_max_s: Option<f64>,
    /// `<axis>.learned_moves` at the end: at least / exactly.
    #[serde(default)]
    pub learned_moves_min: Option<u16>,
    #[serde(default)]
    pub learned_moves: Option<u16>,
    /// Per-move checks apply to move `from_move` (1-based, default 1) and later.
    #[serde(default)]
    pub from_move: Option<usize>,
    /// |true position − target| of each checked move at rest, mm.
    #[serde(default)]
    pub move_error_max_mm: Option<f64>,
    /// Residual sway of each checked move at rest, degrees.
    #[serde(default)]
    pub move_residual_sway_max_deg: Option<f64>,
    /// The sway each checked move added to what it started with, degrees
    /// (moves chained without letting an undamped load settle).
    #[serde(default)]
    pub move_added_sway_max_deg: Option<f64>,
    /// The true position never exceeded this during the run, m (manual soft limits).
    #[serde(default)]
    pub position_max_m: Option<f64>,
    /// The true position at the end is at least / at most this, m.
    #[serde(default)]
    pub final_position_min_m: Option<f64>,
    #[serde(default)]
    pub final_position_max_m: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("reading {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: String,
        source: Box<toml::de::Error>,
    },
    #[error("{0}")]
    Invalid(String),
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text).map_err(|e| match e {
            ScenarioError::Parse { source, .. } => ScenarioError::Parse {
                path: path.display().to_string(),
                source,
            },
            ScenarioError::Invalid(m) => ScenarioError::Invalid(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The scenario's `[[zones]]` and `[[destinations]]` as TOML to append to
    /// a daemon config ("" when it has none).
    pub fn sites_toml(&self) -> String {
        if self.zones.is_empty() && self.destinations.is_empty() {
            return String::new();
        }
        let mut t = toml::Table::new();
        let list = |v: &[toml::Table]| {
            toml::Value::Array(v.iter().cloned().map(toml::Value::Table).collect())
        };
        if !self.destinations.is_empty() {
            t.insert("destinations".into(), list(&self.destinations));
        }
        if !self.zones.is_empty() {
            t.insert("zones".into(), list(&self.zones));
        }
        toml::to_string(&t).unwrap_or_default()
    }

    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: String::new(),
            source: Box::new(e),
        })?;
        s.validate_values()?;
        Ok(s)
    }

    fn validate_values(&self) -> Result<(), ScenarioError> {
        let bad = |m: String| Err(ScenarioError::Invalid(m));
        if !(self.rope_length_m.is_finite() && self.rope_length_m > 0.0) {
            return bad(format!(
                "rope_length_m must be > 0, got {}",
                self.rope_length_m
            ));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return bad("settle_s must be ≥ 0".into());
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return bad("timeout_s must be > 0".into());
        }
        for (i, s) in self.steps.iter().enumerate() {
            if let Some(t) = s.at_s() {
                if !(t.is_finite() && t >= 0.0) {
                    return bad(format!("steps[{i}]: at_s must be ≥ 0"));
                }
            }
            match s {
                Step::Move { target_m, .. } if !target_m.is_finite() => {
                    return bad(format!("steps[{i}]: target_m must be finite"))
                }
                Step::Wait { wait_s } if !(wait_s.is_finite() && *wait_s >= 0.0) => {
                    return bad(format!("steps[{i}]: wait_s must be ≥ 0"))
                }
                Step::DropConnection {
                    down_s: Some(d), ..
                }
                | Step::LaserNan {
                    duration_s: Some(d),
                    ..
                } if !(d.is_finite() && *d >= 0.0) => {
                    return bad(format!("steps[{i}]: durations must be ≥ 0"))
                }
                Step::LaserJump { jump_m, .. } if !jump_m.is_finite() => {
                    return bad(format!("steps[{i}]: jump_m must be finite"))
                }
                Step::Hoist {
                    to_m, speed_mps, ..
                } if !(to_m.is_finite()
                    && *to_m > 0.0
                    && speed_mps.is_finite()
                    && *speed_mps > 0.0) =>
                {
                    return bad(format!("steps[{i}]: to_m and speed_mps must be > 0"))
                }
                Step::Manual {
                    speeds, release_s, ..
                } if !(release_s.is_finite()
                    && *release_s >= 0.0
                    && speeds.iter().flatten().all(|x| x.is_finite())) =>
                {
                    return bad(format!("steps[{i}]: speeds and release_s must be finite"))
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Check every axis the scenario names exists in the daemon's layout.
    pub fn check_axes(&self, axes: &[String]) -> Result<(), ScenarioError> {
        let known = |a: &str| axes.iter().any(|x| x == a);
        let named = self
            .axes
            .keys()
            .map(String::as_str)
            .chain(self.steps.iter().filter_map(Step::axis))
            .chain(self.expect.iter().map(|e| e.axis.as_str()));
        for a in named {
            if !known(a) {
                return Err(ScenarioError::Invalid(format!(
                    "scenario {:?} names axis {a:?}, the register map has {axes:?}",
                    self.name
                )));
            }
        }
        Ok(())
    }

    /// Whether a step needs the sim to own the daemon process.
    pub fn needs_spawned_daemon(&self) -> bool {
        self.steps
            .iter()
            .any(|s| matches!(s, Step::RestartDaemon { .. }))
    }

    /// Apply `--plant KEY=VALUE` overrides (TOML values) on top of the
    /// scenario's `[plant]`: the crane differs from the daemon's config.
    pub fn override_plant(&mut self, overrides: &[String]) -> Result<(), ScenarioError> {
        if overrides.is_empty() {
            return Ok(());
        }
        let bad = |m: String| ScenarioError::Invalid(format!("--plant: {m}"));
        let base = self.plant.clone().unwrap_or_default();
        let mut table = toml::Table::try_from(&base).map_err(|e| bad(e.to_string()))?;
        for o in overrides {
            let Some((key, value)) = o.split_once('=') else {
                return Err(bad(format!("{o:?} is not KEY=VALUE")));
            };
            let key = key.trim();
            if matches!(key, "rope_length_m" | "seed" | "initial_position_m") {
                return Err(bad(format!(
                    "{key} comes from the scenario (rope_length_m, seed, [axes.*] initial_position_m)"
                )));
            }
            if !table.contains_key(key) {
                let known: Vec<&str> = table.keys().map(String::as_str).collect();
                return Err(bad(format!(
                    "no plant parameter {key:?} (known: {})",
                    known.join(", ")
                )));
            }
            let parsed: toml::Table = format!("v = {}", value.trim())
                .parse()
                .map_err(|e| bad(format!("{key}: {value:?} is not a TOML value: {e}")))?;
            let v = parsed
                .get("v")
                .cloned()
                .ok_or_else(|| bad(format!("{key}: no value")))?;
            table.insert(key.to_string(), v);
        }
        let p: PlantParams = table
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
        p.validate().map_err(|e| bad(e.to_string()))?;
        self.plant = Some(p);
        Ok(())
    }

    /// Plant parameters of axis number `index` (config order) named `axis`.
    pub fn plant_params(&self, index: usize, axis: &str) -> PlantParams {
        let mut p = self.plant.clone().unwrap_or_default();
        p.rope_length_m = self.rope_length_m;
        p.seed = self.seed.wrapping_add(index as u64);
        p.initial_position_m = self
            .axes
            .get(axis)
            .map(|a| a.initial_position_m)
            .unwrap_or(0.0);
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_scenario_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).expect("scenario dir") {
            let p = e.expect("entry").path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
                s.check_axes(&["bridge".into(), "trolley".into()])
                    .unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 12, "only {n} scenarios");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let base = "name = \"x\"\nrope_length_m = 4.0\n";
        assert!(Scenario::from_toml(base).is_ok());
        assert!(Scenario::from_toml(&format!("{base}bogus = 1\n")).is_err());
        assert!(Scenario::from_toml(&format!(
            "{base}[[steps]]\nkind = \"move\"\naxis = \"trolley\"\ntarget_m = 1.0\nspeed = 2\n"
        ))
        .is_err());
        assert!(Scenario::from_toml(&format!("{base}[plant]\nno_such = 1.0\n")).is_err());
        assert!(Scenario::from_toml("name = \"x\"\nrope_length_m = -1.0\n").is_err());
        assert!(Scenario::from_toml(&format!(
            "{base}[[steps]]\nkind = \"drop_connection\"\nat_s = 1.0\ndown_s = nan\n"
        ))
        .is_err());
        let s = Scenario::from_toml(&format!(
            "{base}[plant]\ndead_time_s = 0.2\n[axes.trolley]\ninitial_position_m = 2.0\n"
        ))
        .expect("valid");
        let p = s.plant_params(1, "trolley");
        assert_eq!(p.dead_time_s, 0.2);
        assert_eq!(p.initial_position_m, 2.0);
        assert_eq!(p.seed, 2);
        assert!(s.check_axes(&["bridge".into()]).is_err());
    }

    #[test]
    fn plant_overrides_change_the_crane_and_refuse_typos() {
        let mut s = Scenario::from_toml(
            "name = \"x\"\nrope_length_m = 4.0\n[plant]\nload_slip_fraction = 0.03\n",
        )
        .unwrap();
        s.override_plant(&[
            "dead_time_s=0.15".into(),
            "lag_time_constant_s = 0.05".into(),
        ])
        .unwrap();
        let p = s.plant_params(0, "trolley");
        assert_eq!(p.dead_time_s, 0.15);
        assert_eq!(p.lag_time_constant_s, 0.05);
        assert_eq!(p.load_slip_fraction, 0.03, "the scenario's [plant] is kept");
        let e = s.override_plant(&["dead_time=0.1".into()]).unwrap_err();
        assert!(
            e.to_string().contains("no plant parameter \"dead_time\""),
            "{e}"
        );
        assert!(s.override_plant(&["dead_time_s".into()]).is_err());
        assert!(s.override_plant(&["dead_time_s=fast".into()]).is_err());
        assert!(s.override_plant(&["dead_time_s=-1.0".into()]).is_err());
        assert!(s.override_plant(&["rope_length_m=5.0".into()]).is_err());
        assert_eq!(
            s.plant_params(0, "trolley").dead_time_s,
            0.15,
            "a refused override changes nothing"
        );
    }
}
