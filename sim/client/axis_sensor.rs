//! The sensors on the simulated PLC's side and their injected faults: the laser's
//! (jump, stuck, NaN), the sway sensor's (it forwards the camera's value and counter,
//! reads `sway_source`; a frozen counter, NaN) and gusts on the load.

use super::AxisSim;
use crate::layout::Image;
use crate::report::CommandRecord;
use crane_core::contract::command;

/// Commands whose acceptance starts a recorded move (damping returns to where it
/// found the axis: recorded as a move there).
pub(super) fn starts_a_move(c: u16) -> bool {
    matches!(c, command::MOVE | command::DESTINATION | command::DAMP_SWAY)
}

/// The recorded move's target for an accepted command `rec` (`here_m`: the trolley).
pub(super) fn move_target_of(rec: &CommandRecord, here_m: f64) -> f64 {
    if rec.command == command::DAMP_SWAY {
        here_m
    } else {
        rec.target_m
    }
}

impl AxisSim {
    /// Fault injection: the laser reads `jump_m` further from now on.
    pub(in crate::client) fn laser_jump(&mut self, jump_m: f64) {
        self.laser_offset_m += jump_m;
    }

    /// Fault injection: the laser keeps its current reading.
    pub(in crate::client) fn laser_stick(&mut self) {
        self.laser_stuck_m = Some(self.plant.laser_position_m() + self.laser_offset_m);
    }

    /// Fault injection: the laser sends NaN until `until_s`.
    pub(in crate::client) fn laser_nan_until(&mut self, until_s: f64) {
        self.laser_nan_until_s = Some(until_s);
    }

    /// Write the camera's value and counter as the PLC has them (when both the map and
    /// the plant have a sensor).
    pub(super) fn write_sway_sensor(&self, write: &mut Image) {
        if let (Some(v), Some(q), Some((value, seq))) = (
            self.slots.sway_sensor,
            self.slots.sway_sensor_seq,
            self.plant.sway_sensor(),
        ) {
            write.set_f32(v, value as f32);
            write.set_u16(q, seq);
        }
    }

    /// Take `<axis>.sway_source`; a change is an event.
    pub(super) fn read_sway_source(&mut self, r: &Image, events: &mut Vec<String>) {
        if let Some(src) = self.slots.sway_source {
            let src = r.u16(src);
            if src != self.sway_source {
                events.push(format!("{}: sway_source {src}", self.name));
            }
            self.sway_source = src;
        }
    }

    /// The sensor's value as an angle, degrees (NaN without one or without a reading).
    pub(super) fn sway_sensor_deg(&self) -> f64 {
        self.plant.sway_sensor().map_or(f64::NAN, |(x, _)| {
            (x / self.plant.rope_length_m())
                .clamp(-1.0, 1.0)
                .asin()
                .to_degrees()
        })
    }

    /// Fault injection: the sway sensor's counter stops for `duration_s`.
    pub(in crate::client) fn freeze_sway_sensor(&mut self, duration_s: f64) {
        let until = self.plant.time_s() + duration_s;
        self.plant.freeze_sway_sensor_until(until);
    }

    /// Fault injection: the sway sensor reads NaN for `duration_s`.
    pub(in crate::client) fn sway_sensor_nan(&mut self, duration_s: f64) {
        let until = self.plant.time_s() + duration_s;
        self.plant.sway_sensor_nan_until(until);
    }

    /// A gust on the load for `duration_s`.
    pub(in crate::client) fn gust(&mut self, accel_mps2: f64, duration_s: f64) {
        self.plant.gust(accel_mps2, duration_s);
    }
}
