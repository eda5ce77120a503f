//! The report of a run, built from what each axis saw.

use super::Sim;
use crate::report::{AxisReport, Report};

impl Sim<'_> {
    pub(super) fn report(&mut self, duration_s: f64) -> Report {
        let axes = self
            .axes
            .iter()
            .map(|a| {
                let pos = a.plant.true_position_m();
                AxisReport {
                    axis: a.name.clone(),
                    target_m: a.move_target_m,
                    initial_position_m: a.initial_position_m,
                    final_position_m: pos,
                    final_error_mm: a.move_target_m.map(|t| (pos - t).abs() * 1000.0),
                    final_laser_m: a.last_laser_m,
                    residual_sway_deg: a.plant.residual_sway_rad().to_degrees(),
                    max_sway_deg: a.max_sway_rad.to_degrees(),
                    move_time_s: a.move_time_s,
                    faults_seen: a.faults_seen.clone(),
                    final_fault: a.fault,
                    final_stage: a.stage,
                    max_ref_step_mps: a.max_ref_step_mps,
                    max_speed_ref_mps: a.max_speed_ref_mps,
                    stopped: a.plant.at_standstill() && a.drive_ref_mps == 0.0,
                    commands: a.commands.clone(),
                    learned: a.learned,
                    moves: a.moves.clone(),
                }
            })
            .collect();
        let mut r = Report {
            scenario: self.scenario.name.clone(),
            duration_s,
            cycles: self.cycles,
            late_cycles: self.late_cycles,
            connects: self.link.connects,
            modbus_exceptions: self.link.exceptions,
            daemon_lost: self.ever_lost,
            axes,
            events: std::mem::take(&mut self.events),
            failures: std::mem::take(&mut self.failures),
            passed: false,
            started: self.started,
        };
        if self.started {
            r.check(self.scenario, &self.trace);
        }
        r
    }
}
