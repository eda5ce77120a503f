//! One axis of the simulated PLC: its register slots, its plant, the command
//! words it writes and what it read back from the daemon.

use crane_core::contract::{command, CommandResult, Stage};
use crane_sim::plant::Plant;

use super::sway::{added_sway_rad, sway_state};

#[path = "axis_sensor.rs"]
mod sensor;
use super::{SimError, ACK_TIMEOUT_S};
use crate::layout::{Image, Layout, Slot};
use crate::progress::AxisLine;
use crate::report::{AxisReport, CommandRecord, Learned, MoveRecord};
use crate::trace::TraceRow;

/// A manual step's joystick rests this long after the mode switch, s.
pub(super) const ARM_S: f64 = 0.3;

/// `<axis>.stage` values that mean the reference is (or may be) non-zero.
fn stage_moving(stage: u16) -> bool {
    Stage::from_code(stage).is_some_and(Stage::is_moving)
}

struct AxisSlots {
    position: Slot,
    target: Slot,
    command: Slot,
    command_seq: Slot,
    command_ack: Slot,
    command_result: Slot,
    speed_ref: Slot,
    stage: Slot,
    fault: Slot,
    remaining: Slot,
    sway: Slot,
    learned_delay: Slot,
    learned_speed_ratio: Slot,
    learned_moves: Slot,
    /// Manual mode's registers (absent in the map of an older daemon).
    mode: Option<Slot>,
    manual_speed: Option<Slot>,
    /// `<axis>.destination` (absent in the map of an older daemon).
    destination: Option<Slot>,
    /// The sway sensor's registers (absent in the map of an older daemon).
    sway_sensor: Option<Slot>,
    sway_sensor_seq: Option<Slot>,
    sway_source: Option<Slot>,
}

impl AxisSlots {
    fn new(layout: &Layout, axis: &str) -> Result<Self, SimError> {
        let s = |f: &str| layout.slot(&format!("{axis}.{f}"));
        Ok(Self {
            position: s("position")?,
            target: s("target")?,
            command: s("command")?,
            command_seq: s("command_seq")?,
            command_ack: s("command_ack")?,
            command_result: s("command_result")?,
            speed_ref: s("speed_ref")?,
            stage: s("stage")?,
            fault: s("fault")?,
            remaining: s("remaining")?,
            sway: s("sway")?,
            learned_delay: s("learned_delay_s")?,
            learned_speed_ratio: s("learned_speed_ratio")?,
            learned_moves: s("learned_moves")?,
            mode: s("mode").ok(),
            manual_speed: s("manual_speed").ok(),
            destination: s("destination").ok(),
            sway_sensor: s("sway_sensor").ok(),
            sway_sensor_seq: s("sway_sensor_seq").ok(),
            sway_source: s("sway_source").ok(),
        })
    }
}

struct Pending {
    seq: u16,
    issued_t_s: f64,
    record: usize,
    expect_result: Option<u16>,
}

pub(super) struct AxisSim {
    pub(super) name: String,
    slots: AxisSlots,
    plant: Plant,
    initial_position_m: f64,
    // Read from the daemon.
    speed_ref_mps: f64,
    stage: u16,
    fault: u16,
    remaining_m: f64,
    sway_deg: f64,
    sway_source: u16,
    ack: u16,
    result: u16,
    learned: Learned,
    // The PLC's command words.
    /// `<axis>.destination`.
    destination: u16,
    target_m: f64,
    command: u16,
    seq: u16,
    pending: Option<Pending>,
    // Injected laser faults.
    laser_offset_m: f64,
    laser_stuck_m: Option<f64>,
    laser_nan_until_s: Option<f64>,
    last_laser_m: f64,
    // What the drive gets this cycle.
    drive_ref_mps: f64,
    /// The PLC holds this drive at 0 after a link or daemon loss (see `run`).
    inhibit: bool,
    /// The daemon says not moving, the drive has reference 0 and stands still.
    at_rest: bool,
    // Statistics.
    /// The last reference read and when, (s, m/s).
    prev_ref_mps: Option<(f64, f64)>,
    max_ref_step_mps: f64,
    max_speed_ref_mps: f64,
    max_sway_rad: f64,
    faults_seen: Vec<u16>,
    /// The plant's true position and speed when the first fault appeared, (m, m/s).
    at_first_fault: Option<(f64, f64)>,
    /// The plant's true position's extremes over the run, (min m, max m).
    position_range_m: (f64, f64),
    move_target_m: Option<f64>,
    move_started_s: Option<f64>,
    move_time_s: Option<f64>,
    commands: Vec<CommandRecord>,
    moves: Vec<MoveRecord>,
    /// The learned registers when the current move was accepted.
    learned_at_start: Learned,
    /// The load's sway state (θ, θ'/ω) and plant time when it was accepted.
    sway_at_start: (f64, f64, f64),
    /// `<axis>.mode` as written.
    mode: u16,
    /// The scripted joystick: (start s, [[from s, m/s]], release s from the start).
    joystick: Option<(f64, Vec<[f64; 2]>, f64)>,
    /// The joystick request written this cycle, m/s.
    request_mps: f64,
}

impl AxisSim {
    pub(super) fn new(
        layout: &Layout,
        name: &str,
        plant: Plant,
        initial_position_m: f64,
    ) -> Result<Self, SimError> {
        Ok(Self {
            name: name.to_string(),
            slots: AxisSlots::new(layout, name)?,
            plant,
            initial_position_m,
            speed_ref_mps: 0.0,
            stage: 0,
            fault: 0,
            remaining_m: 0.0,
            sway_deg: 0.0,
            sway_source: 0,
            ack: 0,
            result: 0,
            learned: Learned::default(),
            destination: 0,
            target_m: initial_position_m,
            command: 0,
            seq: 0,
            pending: None,
            laser_offset_m: 0.0,
            laser_stuck_m: None,
            laser_nan_until_s: None,
            last_laser_m: initial_position_m,
            drive_ref_mps: 0.0,
            inhibit: false,
            at_rest: true,
            prev_ref_mps: None,
            max_ref_step_mps: 0.0,
            max_speed_ref_mps: 0.0,
            max_sway_rad: 0.0,
            faults_seen: Vec::new(),
            at_first_fault: None,
            position_range_m: (initial_position_m, initial_position_m),
            move_target_m: None,
            move_started_s: None,
            move_time_s: None,
            commands: Vec::new(),
            moves: Vec::new(),
            learned_at_start: Learned::default(),
            sway_at_start: (0.0, 0.0, 0.0),
            mode: 0,
            joystick: None,
            request_mps: 0.0,
        })
    }

    /// Manual mode from `t_s`: mode 1, the joystick at rest for [`ARM_S`] (a
    /// joystick must read 0 to arm the axis after a mode switch), then the script
    /// (see `Step::Manual`). False when the daemon's map has no manual-mode registers.
    pub(super) fn start_manual(&mut self, t_s: f64, speeds: Vec<[f64; 2]>, release_s: f64) -> bool {
        self.mode = 1;
        self.joystick = Some((t_s + ARM_S, speeds, release_s));
        self.slots.mode.is_some() && self.slots.manual_speed.is_some()
    }

    /// The joystick's request at `t_s` (0 without a script, before it, after release).
    fn request_at(&self, t_s: f64) -> f64 {
        let Some((start, speeds, release)) = &self.joystick else {
            return 0.0;
        };
        let t = t_s - start;
        if t < 0.0 || t >= *release {
            return 0.0;
        }
        speeds
            .iter()
            .take_while(|s| s[0] <= t)
            .last()
            .map_or(0.0, |s| s[1])
    }

    /// Every plant of the crane hoists (the hoist is shared).
    pub(super) fn hoist(&mut self, to_m: f64, speed_mps: f64) -> bool {
        self.plant.hoist_to(to_m, speed_mps).is_ok()
    }

    /// The plant's live rope length, m.
    pub(super) fn rope_length_m(&self) -> f64 {
        self.plant.rope_length_m()
    }

    /// The crane moves for `dt_s` with what the drive held since the last cycle.
    pub(super) fn step(&mut self, dt_s: f64) {
        self.plant.step(dt_s, self.drive_ref_mps);
    }

    fn laser_m(&mut self, t_s: Option<f64>) -> f64 {
        let v = if let Some(s) = self.laser_stuck_m {
            s
        } else {
            self.plant.laser_position_m() + self.laser_offset_m
        };
        let nan = matches!((self.laser_nan_until_s, t_s), (Some(until), Some(t)) if t < until);
        self.last_laser_m = if nan { f64::NAN } else { v };
        self.last_laser_m
    }

    /// Take the daemon's acks as the command words' baseline (a PLC coming
    /// up, so that its first write does not look like a new command).
    pub(super) fn adopt_acks(&mut self, read: &Image) {
        self.seq = read.u16(self.slots.command_ack);
        self.ack = self.seq;
    }

    /// Change the command words: target (for a move), command, then a new
    /// seq; returns the event to log.
    pub(super) fn issue(
        &mut self,
        command: u16,
        target_m: Option<f64>,
        expect_result: Option<u16>,
        t_s: f64,
    ) -> String {
        if let Some(tg) = target_m {
            self.target_m = tg;
        }
        self.command = command;
        self.seq = self.seq.wrapping_add(1);
        self.commands.push(CommandRecord {
            t_s,
            command,
            seq: self.seq,
            target_m: self.target_m,
            result: None,
        });
        self.pending = Some(Pending {
            seq: self.seq,
            issued_t_s: t_s,
            record: self.commands.len() - 1,
            expect_result,
        });
        match command {
            command::MOVE => format!(
                "{}: move to {:.3} m (seq {})",
                self.name, self.target_m, self.seq
            ),
            command::STOP => format!("{}: controlled stop (seq {})", self.name, self.seq),
            command::RESET => format!("{}: reset fault (seq {})", self.name, self.seq),
            command::FORGET => format!("{}: forget what was learned (seq {})", self.name, self.seq),
            command::COMMISSION => {
                format!("{}: guided commissioning (seq {})", self.name, self.seq)
            }
            command::DESTINATION => format!(
                "{}: move to destination {} (seq {})",
                self.name, self.destination, self.seq
            ),
            command::DAMP_SWAY => format!("{}: damp sway (seq {})", self.name, self.seq),
            c => format!("{}: command {c} (seq {})", self.name, self.seq),
        }
    }

    /// A command is waiting for its `command_ack`.
    pub(super) fn awaiting_ack(&self) -> bool {
        self.pending.is_some()
    }

    /// The daemon's acks match our command words and nothing is pending.
    pub(super) fn in_step(&self) -> bool {
        self.ack == self.seq && self.pending.is_none()
    }

    /// The last command issued was accepted (result 0).
    pub(super) fn last_accepted(&self) -> bool {
        self.commands.last().and_then(|c| c.result) == Some(CommandResult::ACCEPTED)
    }

    /// Write this axis's part of the PLC block: the laser and the command words.
    pub(super) fn compose(&mut self, write: &mut Image, t_s: f64) {
        let laser = self.laser_m(Some(t_s)) as f32;
        write.set_f32(self.slots.position, laser);
        write.set_f32(self.slots.target, self.target_m as f32);
        write.set_u16(self.slots.command, self.command);
        write.set_u16(self.slots.command_seq, self.seq);
        self.request_mps = self.request_at(t_s);
        if let (Some(m), Some(v)) = (self.slots.mode, self.slots.manual_speed) {
            write.set_u16(m, self.mode);
            write.set_f32(v, self.request_mps as f32);
        }
        if let Some(d) = self.slots.destination {
            write.set_u16(d, self.destination);
        }
        self.write_sway_sensor(write);
    }

    /// Set `<axis>.destination` (written from the next cycle on); false when
    /// the daemon's map has no such register.
    pub(super) fn set_destination(&mut self, id: u16) -> bool {
        self.destination = id;
        self.slots.destination.is_some()
    }

    /// Where the load hangs along this axis: the true trolley position plus
    /// the rope's horizontal offset `l·sin θ`, m.
    pub(super) fn load_position_m(&self) -> f64 {
        self.plant.true_position_m() + self.plant.rope_length_m() * self.plant.sway_rad().sin()
    }

    /// The link is gone: no reference from the daemon until it is back.
    pub(super) fn reference_lost(&mut self) {
        self.prev_ref_mps = None;
        self.speed_ref_mps = 0.0;
    }

    /// Take this axis's part of the controller block; events to log and
    /// failed expectations are appended.
    pub(super) fn decode(
        &mut self,
        r: &Image,
        t_s: f64,
        events: &mut Vec<String>,
        failures: &mut Vec<String>,
    ) {
        let speed_ref = f64::from(r.f32(self.slots.speed_ref));
        // A non-finite reference would be a daemon bug; a PLC takes it as 0.
        let speed_ref = if speed_ref.is_finite() {
            speed_ref
        } else {
            0.0
        };
        if let Some((t_prev, prev)) = self.prev_ref_mps {
            let step = crane_sim::ramp_step::per_cycle(speed_ref - prev, t_s - t_prev);
            self.max_ref_step_mps = self.max_ref_step_mps.max(step);
        }
        self.prev_ref_mps = Some((t_s, speed_ref));
        self.speed_ref_mps = speed_ref;
        self.max_speed_ref_mps = self.max_speed_ref_mps.max(speed_ref.abs());
        let stage = r.u16(self.slots.stage);
        let fault = r.u16(self.slots.fault);
        if fault != 0 && fault != self.fault {
            events.push(format!(
                "{}: fault {fault} latched (stage {stage})",
                self.name
            ));
            if !self.faults_seen.contains(&fault) {
                self.faults_seen.push(fault);
            }
            self.at_first_fault
                .get_or_insert((self.plant.true_position_m(), self.plant.trolley_speed_mps()));
        }
        self.stage = stage;
        self.fault = fault;
        self.remaining_m = f64::from(r.f32(self.slots.remaining));
        self.sway_deg = f64::from(r.f32(self.slots.sway));
        self.read_sway_source(r, events);
        self.ack = r.u16(self.slots.command_ack);
        self.result = r.u16(self.slots.command_result);
        self.learned = Learned {
            delay_s: f64::from(r.f32(self.slots.learned_delay)),
            speed_ratio: f64::from(r.f32(self.slots.learned_speed_ratio)),
            moves: r.u16(self.slots.learned_moves),
        };
        self.check_ack(t_s, events, failures);
    }

    /// Settle the pending command once its ack arrives (or it times out).
    fn check_ack(&mut self, t_s: f64, events: &mut Vec<String>, failures: &mut Vec<String>) {
        let Some(p) = &self.pending else {
            return;
        };
        if self.ack == p.seq {
            let result = self.result;
            let here_m = self.plant.true_position_m();
            if let Some(rec) = self.commands.get_mut(p.record) {
                rec.result = Some(result);
                if result == CommandResult::ACCEPTED && rec.command == command::DESTINATION {
                    // The destination's coordinate, as the daemon reports it.
                    rec.target_m = self.last_laser_m + self.remaining_m;
                }
                if result == CommandResult::ACCEPTED && sensor::starts_a_move(rec.command) {
                    self.move_target_m = Some(sensor::move_target_of(rec, here_m));
                    self.move_started_s = Some(p.issued_t_s);
                    self.move_time_s = None;
                    self.learned_at_start = self.learned;
                    let (th, w) = sway_state(&self.plant);
                    self.sway_at_start = (th, w, self.plant.time_s());
                }
            }
            events.push(format!(
                "{}: seq {} acknowledged, result {result}{}",
                self.name,
                p.seq,
                if result == CommandResult::ACCEPTED {
                    " (accepted)"
                } else {
                    " (rejected)"
                }
            ));
            if let Some(want) = p.expect_result {
                if want != result {
                    failures.push(format!(
                        "{}: command seq {} answered {result}, expected {want}",
                        self.name, p.seq
                    ));
                }
            }
            self.pending = None;
        } else if t_s - p.issued_t_s > ACK_TIMEOUT_S {
            failures.push(format!(
                "{}: no command_ack for seq {} within {ACK_TIMEOUT_S} s",
                self.name, p.seq
            ));
            events.push(format!("{}: seq {} never acknowledged", self.name, p.seq));
            self.pending = None;
        }
    }

    /// Decide what the drive gets this cycle: the daemon's reference, or 0
    /// while the PLC holds it after a link or daemon loss (`followable` =
    /// linked and the daemon alive).
    pub(super) fn drive(&mut self, followable: bool) {
        if !followable {
            // The PLC stopped this drive itself; it follows the daemon
            // again only once the daemon's reference is back at 0, so a
            // reference still ramping down (or a stale one) never
            // restarts a crane that has already stopped.
            self.inhibit = true;
        } else if self.inhibit
            && (self.speed_ref_mps == 0.0
                || (self.fault == 0
                    && stage_moving(self.stage)
                    && self.stage != Stage::Stopping.code()))
        {
            // Back: follow again once the reference is 0, or at once
            // when the daemon is still running the move normally (a
            // short blip the online planner absorbs).
            self.inhibit = false;
        }
        self.drive_ref_mps = if self.inhibit {
            0.0
        } else {
            self.speed_ref_mps
        };
    }

    /// Note whether the axis is at rest; the first rest after an accepted
    /// move records the move and returns the event to log.
    pub(super) fn note_rest(&mut self, t_s: Option<f64>) -> Option<String> {
        let at_rest =
            !stage_moving(self.stage) && self.drive_ref_mps == 0.0 && self.plant.at_standstill();
        let mut event = None;
        if let (Some(start), None, true, Some(t)) =
            (self.move_started_s, self.move_time_s, at_rest, t_s)
        {
            self.move_time_s = Some(t - start);
            let pos = self.plant.true_position_m();
            self.moves.push(MoveRecord {
                n: self.moves.len() + 1,
                target_m: self.move_target_m.unwrap_or(f64::NAN),
                error_mm: self
                    .move_target_m
                    .map_or(f64::NAN, |tg| (pos - tg).abs() * 1000.0),
                residual_sway_deg: self.plant.residual_sway_rad().to_degrees(),
                added_sway_deg: added_sway_rad(&self.plant, self.sway_at_start).to_degrees(),
                time_s: t - start,
                final_stage: self.stage,
                learned_before: self.learned_at_start,
            });
            event = Some(format!(
                "{}: at rest, stage {} after {:.2} s",
                self.name,
                self.stage,
                t - start
            ));
        }
        self.at_rest = at_rest;
        event
    }

    /// The daemon says not moving, the drive has reference 0 and it stands still.
    pub(super) fn at_rest(&self) -> bool {
        self.at_rest
    }

    /// The drive has reference 0 and the trolley stands still.
    pub(super) fn stopped(&self) -> bool {
        self.drive_ref_mps == 0.0 && self.plant.at_standstill()
    }

    /// This cycle's trace row (and the sway statistics).
    pub(super) fn trace_row(&mut self, axis: usize, t_s: f64) -> TraceRow {
        self.max_sway_rad = self.max_sway_rad.max(self.plant.sway_rad().abs());
        let x = self.plant.true_position_m();
        self.position_range_m = (
            self.position_range_m.0.min(x),
            self.position_range_m.1.max(x),
        );
        TraceRow {
            t_s,
            axis,
            speed_ref_mps: self.speed_ref_mps,
            drive_ref_mps: self.drive_ref_mps,
            speed_mps: self.plant.trolley_speed_mps(),
            position_m: self.plant.true_position_m(),
            laser_m: self.last_laser_m,
            sway_rad: self.plant.sway_rad(),
            stage: self.stage,
            request_mps: self.request_mps,
            rope_length_m: self.plant.rope_length_m(),
            fault: self.fault,
            target_m: self.move_target_m.unwrap_or(f64::NAN),
            sway_estimate_deg: self.sway_deg,
            sway_sensor_deg: self.sway_sensor_deg(),
        }
    }

    /// This cycle's progress line.
    pub(super) fn progress_line(&self) -> AxisLine {
        AxisLine {
            axis: self.name.clone(),
            stage: self.stage,
            fault: self.fault,
            position_m: self.plant.true_position_m(),
            speed_mps: self.plant.trolley_speed_mps(),
            sway_deg: self.plant.sway_rad().to_degrees(),
            remaining_m: self.remaining_m,
        }
    }

    /// What this axis reports at the end of the run.
    pub(super) fn report(&self) -> AxisReport {
        let pos = self.plant.true_position_m();
        AxisReport {
            axis: self.name.clone(),
            target_m: self.move_target_m,
            initial_position_m: self.initial_position_m,
            final_position_m: pos,
            final_error_mm: self.move_target_m.map(|t| (pos - t).abs() * 1000.0),
            final_laser_m: self.last_laser_m,
            residual_sway_deg: self.plant.residual_sway_rad().to_degrees(),
            max_sway_deg: self.max_sway_rad.to_degrees(),
            move_time_s: self.move_time_s,
            faults_seen: self.faults_seen.clone(),
            position_at_first_fault_m: self.at_first_fault.map(|f| f.0),
            speed_at_first_fault_mps: self.at_first_fault.map(|f| f.1),
            min_position_m: self.position_range_m.0,
            max_position_m: self.position_range_m.1,
            final_fault: self.fault,
            final_stage: self.stage,
            max_ref_step_mps: self.max_ref_step_mps,
            max_speed_ref_mps: self.max_speed_ref_mps,
            stopped: self.stopped(),
            commands: self.commands.clone(),
            learned: self.learned,
            moves: self.moves.clone(),
        }
    }
}
