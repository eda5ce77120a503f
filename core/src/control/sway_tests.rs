//! The sway sensor as the PLC sees it (issue 22), on a kinematic axis in simulated time
//! with a pendulum under it: the refusal (8), the reset after it, command 5, a lost
//! sensor.

use super::axis::command;
use crate::config::{from_toml_str, Config};
use crate::contract::{CommandResult, FaultCode, Stage, SwaySource};
use crate::planner::G_MPS2;
use crate::test_support::{KinematicAxis, SimulatedTime};

const T: usize = 1; // trolley
const ROPE_M: f64 = 4.0;
/// The kinematic trolley follows the reference at once: the config says so
/// (`dead_time_s = 0`), and the load sees the same trolley.
const DELAY_S: f64 = 0.0;
/// The sensor: a sample every 50 ms, handed over 60 ms late (the config's default).
const PERIOD_CYCLES: usize = 5;
const LATENCY_CYCLES: usize = 6;

/// The kinematic trolley, a load swinging under it (driven by the trolley's
/// acceleration), and a sensor writing its registers.
struct Crane {
    axis: KinematicAxis,
    theta: f64,
    rate: f64,
    refs: Vec<f64>,
    offsets: Vec<f64>,
    seq: u16,
    sensor_on: bool,
    cycles: usize,
    /// A push on the load, m/s², until a time (s of rig time).
    gust: Option<(f64, f64)>,
}

impl Crane {
    fn new(cfg: &Config, x_m: f64, theta0_deg: f64) -> Self {
        let mut c = Self {
            axis: KinematicAxis::new(cfg, T, x_m, 1.0),
            theta: theta0_deg.to_radians(),
            rate: 0.0,
            refs: Vec::new(),
            offsets: Vec::new(),
            seq: 0,
            sensor_on: true,
            cycles: 0,
            gust: None,
        };
        c.axis.control.inputs.rope_length_m = ROPE_M as f32;
        c
    }

    fn amplitude_deg(&self) -> f64 {
        let w = (G_MPS2 / ROPE_M).sqrt();
        self.theta.hypot(self.rate / w).to_degrees()
    }

    fn command(&mut self, c: u16) {
        let target = self.axis.control.inputs.axes[T].target_m;
        self.axis.control.write_command(T, c, target);
        self.step();
    }

    fn result(&self) -> u16 {
        self.axis.o().command_result
    }
}

impl SimulatedTime for Crane {
    const DT_S: f64 = KinematicAxis::DT_S;

    fn step(&mut self) {
        let dt = Self::DT_S;
        self.cycles += 1;
        if self.sensor_on && self.cycles % PERIOD_CYCLES == 0 {
            let i = self.offsets.len().saturating_sub(LATENCY_CYCLES);
            if let Some(&x) = self.offsets.get(i) {
                self.seq = self.seq.wrapping_add(1);
                let a = &mut self.axis.control.inputs.axes[T];
                a.sway_sensor_m = x as f32;
                a.sway_sensor_seq = self.seq;
            }
        }
        self.axis.step();
        self.refs.push(f64::from(self.axis.o().speed_ref_mps));
        let lag = (DELAY_S / dt).round() as usize;
        let v = |k: usize| {
            self.refs
                .len()
                .checked_sub(k + 1)
                .map_or(0.0, |i| self.refs[i])
        };
        let t = self.cycles as f64 * dt;
        let gust = self
            .gust
            .filter(|&(_, until)| t < until)
            .map_or(0.0, |(g, _)| g);
        let accel = (v(lag) - v(lag + 1)) / dt - gust;
        let n = 20;
        let h = dt / f64::from(n);
        for _ in 0..n {
            self.rate += (-(G_MPS2 * self.theta.sin()) - accel * self.theta.cos()) / ROPE_M * h;
            self.theta += self.rate * h;
        }
        self.offsets.push(ROPE_M * self.theta.sin());
    }
}

/// The embedded default with the trolley on `direct` with a sway sensor, no delay.
fn with_sensor() -> Config {
    let text = include_str!("../config/default.toml")
        .replace(
            "[axes.trolley]\n",
            "[axes.trolley]\nsway_sensor = true\nprofile = \"direct\"\n",
        )
        .replace("dead_time_s = 0.15", "dead_time_s = 0.0");
    from_toml_str(&text).expect("config")
}

#[test]
fn a_swing_above_the_limit_refuses_the_move_a_reset_is_accepted_and_command_5_damps_it() {
    let mut c = Crane::new(&with_sensor(), 10.0, 6.0);
    c.run_for(1.5);
    assert_eq!(c.axis.o().sway_source, SwaySource::Fused.code());
    // The fused estimate shows the 6° swing.
    assert!(f64::from(c.axis.o().sway_deg).abs() <= 6.1);
    c.axis.control.inputs.axes[T].target_m = 20.0;
    c.command(command::MOVE);
    assert_eq!(c.result(), FaultCode::SwayTooLarge.code());
    assert_eq!(c.axis.o().fault, FaultCode::SwayTooLarge.code());
    c.run_for(0.5);
    assert_eq!(c.axis.x_m, 10.0, "nothing moves");
    c.command(command::RESET);
    assert_eq!(
        c.result(),
        CommandResult::ACCEPTED,
        "the sway is still there"
    );
    assert_eq!(c.axis.o().fault, 0);
    c.command(command::DAMP_SWAY);
    assert_eq!(c.result(), CommandResult::ACCEPTED);
    assert_eq!(c.axis.o().stage, Stage::Damping.code());
    let back = c.run_until(40.0, |c| c.axis.o().stage == Stage::Arrived.code());
    assert!(back, "stage {}", c.axis.o().stage);
    assert!(c.amplitude_deg() < 0.3, "{}°", c.amplitude_deg());
    assert!((c.axis.x_m - 10.0).abs() < 0.005, "{}", c.axis.x_m);
    assert!(c.axis.max_x_m < 30.0 && c.axis.min_x_m > 0.0);
}

#[test]
fn command_5_needs_a_trusted_sensor_and_standstill() {
    // No sensor configured: refused with 6, latched.
    let mut c = Crane::new(&Config::default(), 10.0, 2.0);
    c.run_for(1.5);
    assert_eq!(c.axis.o().sway_source, SwaySource::Model.code());
    c.command(command::DAMP_SWAY);
    assert_eq!(c.result(), FaultCode::NotAllowed.code());
    // A sensor configured but never heard from: lost, refused.
    let mut c = Crane::new(&with_sensor(), 10.0, 2.0);
    c.sensor_on = false;
    c.run_for(1.5);
    assert_eq!(c.axis.o().sway_source, SwaySource::Lost.code());
    c.command(command::DAMP_SWAY);
    assert_eq!(c.result(), FaultCode::NotAllowed.code());
    // While moving: refused, the move goes on.
    let mut c = Crane::new(&with_sensor(), 10.0, 0.0);
    c.run_for(1.5);
    c.axis.control.inputs.axes[T].target_m = 14.0;
    c.command(command::MOVE);
    c.run_for(1.0);
    c.command(command::DAMP_SWAY);
    assert_eq!(c.result(), FaultCode::NotAllowed.code());
    assert!(c.run_until(20.0, |c| c.axis.o().stage == Stage::Arrived.code()));
}

#[test]
fn a_frozen_sensor_is_reported_lost_without_a_fault() {
    let mut c = Crane::new(&with_sensor(), 10.0, 1.0);
    c.run_for(1.5);
    assert_eq!(c.axis.o().sway_source, SwaySource::Fused.code());
    c.sensor_on = false;
    c.run_for(0.19);
    assert_eq!(c.axis.o().sway_source, SwaySource::Fused.code());
    c.run_for(0.03);
    assert_eq!(c.axis.o().sway_source, SwaySource::Lost.code());
    assert_eq!(c.axis.o().fault, 0);
    // The model goes on with the swing the sensor last corrected.
    c.run_for(2.0);
    let shown = f64::from(c.axis.o().sway_deg);
    let truth = c.theta.to_degrees();
    assert!((shown - truth).abs() < 0.1, "{shown} vs {truth}");
}

#[test]
fn a_move_from_a_measured_swing_leaves_none_on_an_ideal_drive() {
    let mut c = Crane::new(&with_sensor(), 2.0, 2.0);
    c.run_for(1.5);
    c.axis.control.inputs.axes[T].target_m = 12.0;
    c.command(command::MOVE);
    assert_eq!(c.result(), CommandResult::ACCEPTED);
    assert!(c.run_until(30.0, |c| c.axis.o().stage == Stage::Arrived.code()));
    assert!(c.amplitude_deg() < 0.15, "{}°", c.amplitude_deg());
    assert!((c.axis.x_m - 12.0).abs() < 0.005, "{}", c.axis.x_m);
}

#[test]
fn a_gust_while_accelerating_is_taken_out_by_the_cruise_dip() {
    let mut c = Crane::new(&with_sensor(), 2.0, 0.0);
    c.run_for(1.5);
    c.axis.control.inputs.axes[T].target_m = 12.0;
    c.command(command::MOVE);
    c.run_for(1.0);
    c.gust = Some((0.1, c.cycles as f64 * Crane::DT_S + 1.0));
    c.run_for(1.5);
    assert!(
        c.amplitude_deg() > 0.5,
        "the gust swung it: {}°",
        c.amplitude_deg()
    );
    assert!(c.run_until(30.0, |c| c.axis.o().stage == Stage::Arrived.code()));
    assert!(c.amplitude_deg() < 0.15, "{}°", c.amplitude_deg());
}
