//! Live progress, always on stderr (stdout carries only the report, so
//! `crane-sim run --json > report.json` and a pipe into `jq` see nothing else).
//!
//! Only what moves or changes is shown: an axis gets a line while it moves
//! (on a terminal redrawn in place at 10 Hz with ANSI cursor-up + clear; elsewhere
//! once a second), and one line when it comes to rest or its stage or fault
//! changes at rest. An axis that stays idle never appears, so a one-axis move
//! on a two-axis crane shows one line, not two. Warnings and errors of the
//! daemon crane-sim started (its [`Feed`]) are printed above the live lines,
//! so they never break the redraw.

use std::collections::{HashMap, VecDeque};
use std::io::{IsTerminal, Write};
use std::sync::{Arc, Mutex};

/// Lines another thread hands over for printing (the spawned daemon's log).
pub type Feed = Arc<Mutex<VecDeque<String>>>;

/// What one progress line shows.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisLine {
    pub axis: String,
    pub stage: u16,
    pub fault: u16,
    pub position_m: f64,
    pub speed_mps: f64,
    pub sway_deg: f64,
    pub remaining_m: f64,
}

pub fn stage_name(stage: u16) -> &'static str {
    crane_core::contract::Stage::from_code(stage).map_or("?", crane_core::contract::Stage::name)
}

/// Below this true speed an axis outside the motion stages counts as at rest, m/s
/// (the plant's chatter at standstill stays far below it).
const REST_SPEED_MPS: f64 = 1e-3;

impl AxisLine {
    pub fn render(&self, t_s: f64, link: &str) -> String {
        let fault = if self.fault != 0 {
            format!(" FAULT {}", self.fault)
        } else {
            String::new()
        };
        format!(
            "{t_s:6.2} s {:<8} {:<10} x {:8.4} m  v {:+6.3} m/s  sway {:+6.2}°  rem {:+8.4} m{fault}{link}",
            self.axis,
            stage_name(self.stage),
            self.position_m,
            self.speed_mps,
            self.sway_deg,
            self.remaining_m
        )
    }

    /// Moving: a motion stage (1–5, 7 stopping) or a true speed above rest.
    fn moving(&self) -> bool {
        matches!(self.stage, 1..=5 | 7) || self.speed_mps.abs() > REST_SPEED_MPS
    }
}

/// How an axis's line is shown this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Show {
    /// Moving: a live line (redrawn, or once a second).
    Moving,
    /// At rest with a new stage or fault, or just come to rest: one line, kept.
    Changed,
    /// At rest as before: nothing.
    Quiet,
}

/// Per axis, what was last shown: decides [`Show`] (pure, unit-tested).
#[derive(Debug, Default)]
pub struct Activity {
    /// Axis name → (stage, fault) last seen and whether it was moving. An axis
    /// not yet seen counts as idle without fault: a crane that starts idle
    /// shows nothing.
    last: HashMap<String, ((u16, u16), bool)>,
}

impl Activity {
    pub fn classify(&mut self, line: &AxisLine) -> Show {
        let state = (line.stage, line.fault);
        let moving = line.moving();
        let (before, was_moving) = self
            .last
            .get(&line.axis)
            .copied()
            .unwrap_or(((0, 0), false));
        self.last.insert(line.axis.clone(), (state, moving));
        if moving {
            Show::Moving
        } else if was_moving || before != state {
            Show::Changed
        } else {
            Show::Quiet
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Off,
    Live,
    Plain,
}

pub struct Progress {
    mode: Mode,
    last_s: Option<f64>,
    /// Live lines drawn last time (to move the cursor back over them).
    drawn: usize,
    activity: Activity,
    link: &'static str,
    feed: Option<Feed>,
}

impl Progress {
    /// Progress on stderr: redrawn in place on a terminal, plain lines elsewhere;
    /// nothing but the daemon's warnings when `enabled` is false (`--quiet`).
    pub fn new(enabled: bool) -> Self {
        let mode = match (enabled, std::io::stderr().is_terminal()) {
            (false, _) => Mode::Off,
            (true, true) => Mode::Live,
            (true, false) => Mode::Plain,
        };
        Self {
            mode,
            last_s: None,
            drawn: 0,
            activity: Activity::default(),
            link: "",
            feed: None,
        }
    }

    /// Also print the lines handed over on `feed` (the spawned daemon's warnings).
    pub fn follow(&mut self, feed: Feed) {
        self.feed = Some(feed);
    }

    fn out(s: &str) {
        let mut e = std::io::stderr().lock();
        let _ = e.write_all(s.as_bytes());
        let _ = e.flush();
    }

    fn take_feed(&self) -> Vec<String> {
        self.feed
            .as_ref()
            .and_then(|f| f.lock().ok().map(|mut q| q.drain(..).collect()))
            .unwrap_or_default()
    }

    pub fn update(&mut self, t_s: f64, lines: &[AxisLine], connected: bool, daemon_lost: bool) {
        let mut kept: Vec<String> = self
            .take_feed()
            .into_iter()
            .map(|l| format!("[daemon] {l}\n"))
            .collect();
        if self.mode == Mode::Off {
            let s: String = kept.concat();
            if !s.is_empty() {
                Self::out(&s);
            }
            return;
        }
        let link = if !connected {
            "  [link down]"
        } else if daemon_lost {
            "  [daemon lost]"
        } else {
            ""
        };
        if link != self.link {
            let now = if link.is_empty() { "  [link ok]" } else { link };
            kept.push(format!("{t_s:6.2} s{now}\n"));
            self.link = link;
        }
        let mut live = Vec::new();
        for l in lines {
            match self.activity.classify(l) {
                Show::Moving => live.push(l.render(t_s, link)),
                Show::Changed => kept.push(format!("{}\n", l.render(t_s, link))),
                Show::Quiet => {}
            }
        }
        let every = if self.mode == Mode::Live { 0.1 } else { 1.0 };
        let due = !self.last_s.is_some_and(|l| t_s - l < every);
        if kept.is_empty() && !due {
            return;
        }
        let mut s = String::new();
        if self.mode == Mode::Live && self.drawn > 0 {
            // Back over the live lines and clear to the end of the screen.
            s.push_str(&format!("\x1b[{}A\r\x1b[J", self.drawn));
        }
        s.extend(kept);
        if self.mode == Mode::Live || due {
            for l in &live {
                s.push_str(l);
                s.push('\n');
            }
            self.drawn = if self.mode == Mode::Live {
                live.len()
            } else {
                0
            };
            if due {
                self.last_s = Some(t_s);
            }
        }
        Self::out(&s);
    }

    /// The run is over: keep what is drawn, print what the daemon still said.
    pub fn finish(&mut self) {
        self.drawn = 0;
        self.last_s = None;
        self.flush_feed();
    }

    /// Print the daemon's lines handed over since the last update (after the run:
    /// what it logged while shutting down).
    pub fn flush_feed(&mut self) {
        let s: String = self
            .take_feed()
            .into_iter()
            .map(|l| format!("[daemon] {l}\n"))
            .collect();
        if !s.is_empty() {
            Self::out(&s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(axis: &str, stage: u16, fault: u16, speed_mps: f64) -> AxisLine {
        AxisLine {
            axis: axis.into(),
            stage,
            fault,
            position_m: 3.5,
            speed_mps,
            sway_deg: -0.5,
            remaining_m: 4.5,
        }
    }

    #[test]
    fn line_shows_stage_position_speed_sway_remaining() {
        let l = line("trolley", 2, 0, 1.0);
        let s = l.render(12.0, "");
        for part in ["trolley", "cruise", "3.5000", "+1.000", "-0.50", "+4.5000"] {
            assert!(s.contains(part), "{s} lacks {part}");
        }
        assert!(line("trolley", 2, 3, 1.0)
            .render(0.0, "")
            .contains("FAULT 3"));
        assert_eq!(stage_name(8), "faulted");
    }

    #[test]
    fn an_idle_axis_is_never_shown_a_moving_one_always() {
        let mut a = Activity::default();
        for _ in 0..100 {
            assert_eq!(a.classify(&line("bridge", 0, 0, 0.0)), Show::Quiet);
            assert_eq!(a.classify(&line("trolley", 1, 0, 0.2)), Show::Moving);
        }
        // Stage 1 before the drive's dead time has passed: moving already.
        assert_eq!(a.classify(&line("hoist", 1, 0, 0.0)), Show::Moving);
    }

    #[test]
    fn coming_to_rest_and_changes_at_rest_are_shown_once() {
        let mut a = Activity::default();
        assert_eq!(a.classify(&line("t", 5, 0, 0.05)), Show::Moving);
        // Arrived, still creeping to a halt: moving.
        assert_eq!(a.classify(&line("t", 6, 0, 0.009)), Show::Moving);
        // At rest: once, then quiet.
        assert_eq!(a.classify(&line("t", 6, 0, 0.0)), Show::Changed);
        assert_eq!(a.classify(&line("t", 6, 0, 0.0)), Show::Quiet);
        // A fault latched at standstill (e.g. a refused move): once.
        assert_eq!(a.classify(&line("t", 8, 4, 0.0)), Show::Changed);
        assert_eq!(a.classify(&line("t", 8, 4, 0.0)), Show::Quiet);
        // An idle axis that faults (heartbeat lost on every axis): once.
        assert_eq!(a.classify(&line("b", 0, 0, 0.0)), Show::Quiet);
        assert_eq!(a.classify(&line("b", 8, 1, 0.0)), Show::Changed);
        assert_eq!(a.classify(&line("b", 8, 1, 0.0)), Show::Quiet);
    }
}
