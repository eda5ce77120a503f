//! The report of a run, built from what each axis saw.

use super::Sim;
use crate::report::Report;

impl Sim<'_> {
    /// The run's report; the scenario's expectations are checked when it started.
    pub(super) fn report(&mut self, duration_s: f64) -> Report {
        let mut r = Report {
            scenario: self.scenario.name.clone(),
            duration_s,
            cycles: self.cycles,
            late_cycles: self.late_cycles,
            longest_cycle_s: self.longest_cycle.as_secs_f64(),
            connects: self.link.connects(),
            modbus_exceptions: self.link.exceptions(),
            daemon_lost: self.watch.ever_lost(),
            axes: self.axes.iter().map(|a| a.report()).collect(),
            events: std::mem::take(&mut self.events),
            failures: std::mem::take(&mut self.failures),
            passed: false,
            zones: None,
            started: self.started,
            daemon_log: self
                .daemon
                .as_ref()
                .and_then(|d| d.log_file())
                .map(|p| p.display().to_string()),
        };
        r.zones = self.zone_watch.report();
        if let Some(entered) = r.zones.as_ref().and_then(|z| z.entered.clone()) {
            r.failures.push(entered);
        }
        if self.started {
            r.check(self.scenario, &self.trace);
        }
        r
    }
}
