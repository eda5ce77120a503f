//! The sway sensor on the simulated PLC's side: it forwards the camera's value and
//! counter, reads `sway_source`, and injects the sensor's faults and gusts.

use super::AxisSim;
use crate::layout::Image;

impl AxisSim {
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
