//! Live progress: on a terminal one compact line per axis, redrawn in place
//! (ANSI cursor-up + clear-line, 10 Hz); elsewhere plain lines once a second
//! so logs and CI output stay readable.

use std::io::{IsTerminal, Write};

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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Off,
    Live,
    Plain,
}

pub struct Progress {
    mode: Mode,
    to_stderr: bool,
    last_s: Option<f64>,
    drawn: usize,
}

impl Progress {
    /// `to_stderr` when stdout carries the JSON report.
    pub fn new(enabled: bool, to_stderr: bool) -> Self {
        let tty = if to_stderr {
            std::io::stderr().is_terminal()
        } else {
            std::io::stdout().is_terminal()
        };
        let mode = match (enabled, tty) {
            (false, _) => Mode::Off,
            (true, true) => Mode::Live,
            (true, false) => Mode::Plain,
        };
        Self {
            mode,
            to_stderr,
            last_s: None,
            drawn: 0,
        }
    }

    pub fn off() -> Self {
        Self::new(false, false)
    }

    fn out(&self, s: &str) {
        if self.to_stderr {
            let mut e = std::io::stderr().lock();
            let _ = e.write_all(s.as_bytes());
            let _ = e.flush();
        } else {
            let mut o = std::io::stdout().lock();
            let _ = o.write_all(s.as_bytes());
            let _ = o.flush();
        }
    }

    pub fn update(&mut self, t_s: f64, lines: &[AxisLine], connected: bool, daemon_lost: bool) {
        let every = match self.mode {
            Mode::Off => return,
            Mode::Live => 0.1,
            Mode::Plain => 1.0,
        };
        if self.last_s.is_some_and(|l| t_s - l < every) {
            return;
        }
        self.last_s = Some(t_s);
        let link = if !connected {
            "  [link down]"
        } else if daemon_lost {
            "  [daemon lost]"
        } else {
            ""
        };
        let mut s = String::new();
        if self.mode == Mode::Live && self.drawn > 0 {
            s.push_str(&format!("\x1b[{}A", self.drawn));
        }
        for l in lines {
            if self.mode == Mode::Live {
                s.push_str("\r\x1b[2K");
            }
            s.push_str(&l.render(t_s, link));
            s.push('\n');
        }
        self.drawn = lines.len();
        self.out(&s);
    }

    pub fn finish(&mut self) {
        self.drawn = 0;
        self.last_s = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_shows_stage_position_speed_sway_remaining() {
        let l = AxisLine {
            axis: "trolley".into(),
            stage: 2,
            fault: 0,
            position_m: 3.5,
            speed_mps: 1.0,
            sway_deg: -0.5,
            remaining_m: 4.5,
        };
        let s = l.render(12.0, "");
        for part in ["trolley", "cruise", "3.5000", "+1.000", "-0.50", "+4.5000"] {
            assert!(s.contains(part), "{s} lacks {part}");
        }
        assert!(AxisLine { fault: 3, ..l }
            .render(0.0, "")
            .contains("FAULT 3"));
        assert_eq!(stage_name(8), "faulted");
    }
}
