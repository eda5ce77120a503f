//! The per-cycle trace (`--trace FILE.csv`): one row per axis per PLC cycle.

use std::io::Write;

use serde::Serialize;

/// One axis in one PLC cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TraceRow {
    /// Seconds since the scenario started.
    pub t_s: f64,
    /// Axis index into [`Trace::axes`].
    pub axis: usize,
    /// The daemon's speed reference as read this cycle (0 while the link is
    /// down), m/s.
    pub speed_ref_mps: f64,
    /// The reference actually fed to the drive (0 while the daemon is lost), m/s.
    pub drive_ref_mps: f64,
    /// The plant's true trolley speed, m/s.
    pub speed_mps: f64,
    /// The plant's true position, m.
    pub position_m: f64,
    /// What the sim wrote to `<axis>.position` (laser plus injected faults), m.
    pub laser_m: f64,
    /// The plant's sway angle, rad.
    pub sway_rad: f64,
    /// `<axis>.stage` as read.
    pub stage: u16,
    /// The joystick request written to `<axis>.manual_speed` (0 outside manual), m/s.
    pub request_mps: f64,
    /// The rope length written to `hoist.rope_length`, m.
    pub rope_length_m: f64,
    /// `<axis>.fault` as read (0 none).
    pub fault: u16,
    /// The target of the last accepted move (NaN before the first), m.
    pub target_m: f64,
    /// The daemon's `<axis>.sway` as read (its estimate: model or fused), degrees.
    pub sway_estimate_deg: f64,
    /// The sway sensor's sample as written, as an angle (`asin(offset/l)`), degrees;
    /// NaN without a sensor or without a valid reading.
    pub sway_sensor_deg: f64,
}

/// All rows of a run.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    pub axes: Vec<String>,
    pub rows: Vec<TraceRow>,
}

impl Trace {
    /// `t,axis,speed_ref,speed,position,laser,sway,stage` (+ `drive_ref`, `request`,
    /// `rope_length`, `fault`, `target`, `sway_estimate`, `sway_sensor`; new columns
    /// are appended):
    /// SI units except sway in degrees, to compare with the paper's figures.
    pub fn write_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        writeln!(
            w,
            "t_s,axis,speed_ref_mps,speed_mps,position_m,laser_m,sway_deg,stage,drive_ref_mps,request_mps,rope_length_m,fault,target_m,sway_estimate_deg,sway_sensor_deg"
        )?;
        for r in &self.rows {
            let axis = self.axes.get(r.axis).map(String::as_str).unwrap_or("?");
            writeln!(
                w,
                "{:.4},{},{:.5},{:.5},{:.5},{:.5},{:.4},{},{:.5},{:.5},{:.4},{},{:.5},{:.4},{:.4}",
                r.t_s,
                axis,
                r.speed_ref_mps,
                r.speed_mps,
                r.position_m,
                r.laser_m,
                r.sway_rad.to_degrees(),
                r.stage,
                r.drive_ref_mps,
                r.request_mps,
                r.rope_length_m,
                r.fault,
                r.target_m,
                r.sway_estimate_deg,
                r.sway_sensor_deg
            )?;
        }
        Ok(())
    }

    pub fn save_csv(&self, path: &std::path::Path) -> std::io::Result<()> {
        let f = std::fs::File::create(path)?;
        let mut w = std::io::BufWriter::new(f);
        self.write_csv(&mut w)?;
        w.flush()
    }

    /// Rows of one axis, in time order.
    pub fn axis_rows(&self, axis: usize) -> impl Iterator<Item = &TraceRow> {
        self.rows.iter().filter(move |r| r.axis == axis)
    }

    /// Indices of axes that moved at all (the plots skip the others).
    pub fn moving_axes(&self) -> Vec<usize> {
        (0..self.axes.len())
            .filter(|&a| {
                self.axis_rows(a)
                    .any(|r| r.speed_mps.abs() > 1e-4 || r.speed_ref_mps != 0.0)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_header_and_one_line_per_row() {
        let row = TraceRow {
            t_s: 0.01,
            axis: 1,
            speed_ref_mps: 0.5,
            drive_ref_mps: 0.5,
            speed_mps: 0.4,
            position_m: 1.0,
            laser_m: 1.0,
            sway_rad: 0.01,
            stage: 1,
            request_mps: 0.5,
            rope_length_m: 4.0,
            fault: 0,
            target_m: 5.0,
            sway_estimate_deg: 0.5,
            sway_sensor_deg: f64::NAN,
        };
        let t = Trace {
            axes: vec!["bridge".into(), "trolley".into()],
            rows: vec![row, TraceRow { axis: 0, ..row }],
        };
        let mut out = Vec::new();
        t.write_csv(&mut out).expect("write");
        let s = String::from_utf8(out).expect("utf8");
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0]
            .starts_with("t_s,axis,speed_ref_mps,speed_mps,position_m,laser_m,sway_deg,stage"));
        assert!(lines[1].starts_with("0.0100,trolley,0.50000,"));
        assert_eq!(t.moving_axes(), vec![0, 1]);
    }
}
