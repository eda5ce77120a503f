//! Learning as the control cycle drives it: lessons become events (log +
//! persist), the learned registers follow the planner, command 4, and the
//! disturbances the shell reports. On the simulated plant (drive delay, lag,
//! slip, laser noise), simulated time.

use crane_core::config::Config;
use crane_core::control::axis::{command, Event};
use crane_core::planner::learn::LearnedState;
use crane_core::test_support::{CycleRig, SimulatedTime};
use crane_sim::plant::{Plant, PlantParams};

const DT: f64 = 0.01;
const T: usize = 1; // trolley

/// A PLC + the simulated crane (trolley; the bridge stands still) around the
/// control cycle ([`CycleRig`]).
struct Rig {
    control: CycleRig,
    plant: Plant,
    events: Vec<(usize, Event)>,
    laser_stuck: Option<f32>,
}

impl Rig {
    fn new(cfg: &Config) -> Rig {
        let plant = Plant::new(PlantParams {
            dead_time_s: 0.15,
            lag_time_constant_s: 0.05,
            load_slip_fraction: 0.015,
            initial_position_m: 1.0,
            ..PlantParams::default()
        })
        .unwrap();
        let mut rig = Rig {
            control: CycleRig::new(cfg, 1.0, 1.0),
            plant,
            events: Vec::new(),
            laser_stuck: None,
        };
        rig.run_for(0.2);
        rig
    }

    fn command(&mut self, cmd: u16, target_m: f32) {
        self.control.write_command(T, cmd, target_m);
        self.step();
    }

    /// Move and wait until arrived plus the standstill watch (3 s).
    fn move_to(&mut self, target_m: f32) {
        self.command(command::MOVE, target_m);
        assert_eq!(self.control.out.axes[T].command_result, 0);
        assert!(
            self.run_until(60.0, |r| r.control.out.axes[T].stage == 6),
            "arrives"
        );
        self.run_for(3.0);
    }

    fn lessons(&self) -> Vec<LearnedState> {
        self.events
            .iter()
            .filter_map(|(i, e)| match e {
                Event::Learned { state, .. } if *i == T => Some(state.clone()),
                _ => None,
            })
            .collect()
    }
}

impl SimulatedTime for Rig {
    const DT_S: f64 = DT;

    fn step(&mut self) {
        self.control.t_s += DT;
        self.plant
            .step(DT, f64::from(self.control.out.axes[T].speed_ref_mps));
        let laser_m = self
            .laser_stuck
            .unwrap_or(self.plant.laser_position_m() as f32);
        let inputs = &mut self.control.inputs;
        inputs.heartbeat = inputs.heartbeat.wrapping_add(1);
        inputs.axes[T].position_m = laser_m;
        self.control.run(&mut self.events);
    }
}

#[test]
fn registers_show_the_config_until_something_is_learned() {
    let rig = Rig::new(&Config::default());
    for a in &rig.control.out.axes {
        assert_eq!(a.learned_delay_s, 0.15);
        assert_eq!(a.learned_speed_ratio, 1.0);
        assert_eq!(a.learned_moves, 0);
    }
}

#[test]
fn a_completed_move_teaches_once_and_the_registers_follow() {
    let mut rig = Rig::new(&Config::default());
    rig.move_to(9.0);
    let lessons = rig.lessons();
    assert_eq!(lessons.len(), 1, "one lesson per move: {:?}", rig.events);
    assert_eq!(lessons[0].moves, 1);
    let o = rig.control.out.axes[T];
    assert_eq!(o.learned_moves, 1);
    // 0.15 s dead time + 0.05 s lag (+ the sampling of a 10 ms cycle).
    assert!(
        (0.17..=0.25).contains(&o.learned_delay_s),
        "delay {}",
        o.learned_delay_s
    );
    assert!(
        (0.95..=1.0).contains(&o.learned_speed_ratio),
        "ratio {}",
        o.learned_speed_ratio
    );
    // The persisted snapshot is what the planner now uses.
    assert_eq!(
        lessons[0],
        rig.control.cycle.axes()[T].learned_state(),
        "the event carries the state to persist"
    );
    // The bridge never moved and learned nothing.
    assert_eq!(rig.control.out.axes[0].learned_moves, 0);
}

#[test]
fn command_4_is_refused_while_moving_and_forgets_at_standstill() {
    let mut rig = Rig::new(&Config::default());
    rig.move_to(9.0);
    assert_eq!(rig.control.out.axes[T].learned_moves, 1);
    rig.command(command::MOVE, 3.0);
    rig.run_for(2.0);
    let stage = rig.control.out.axes[T].stage;
    rig.command(command::FORGET, 3.0);
    let o = rig.control.out.axes[T];
    assert_eq!(o.command_result, 6, "refused while moving");
    assert_eq!(o.fault, 0, "a refusal never latches while moving");
    assert_eq!(o.stage, stage, "the move goes on");
    assert_eq!(o.learned_moves, 1, "nothing forgotten");
    assert!(rig.run_until(60.0, |r| r.control.out.axes[T].stage == 6));
    rig.run_for(3.0);
    assert_eq!(
        rig.control.out.axes[T].learned_moves, 1,
        "the move with a refused command in it did not teach"
    );
    rig.events.clear();
    rig.command(command::FORGET, 3.0);
    let o = rig.control.out.axes[T];
    assert_eq!((o.command_result, o.fault), (0, 0));
    assert_eq!(o.learned_moves, 0);
    assert_eq!(o.learned_delay_s, 0.15);
    // (learned_speed_ratio keeps showing the last move's within-move slip
    // estimate until the next move: the planner's, not the shell's, behaviour.)
    let forgotten: Vec<&LearnedState> = rig
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            Event::Forgotten { state } => Some(state),
            _ => None,
        })
        .collect();
    assert_eq!(forgotten.len(), 1);
    assert_eq!(forgotten[0].moves, 0);
    assert_eq!(forgotten[0].delay_s, None);
    assert_eq!(forgotten[0].speed_ratio, None);
    assert_eq!(forgotten[0].braking, None);
}

#[test]
fn a_target_changed_mid_move_does_not_teach() {
    let mut rig = Rig::new(&Config::default());
    rig.command(command::MOVE, 9.0);
    rig.run_for(3.0);
    // The PLC writes a new target without a new command_seq: not taken, but
    // the move no longer goes where the PLC wants.
    rig.control.inputs.axes[T].target_m = 6.0;
    assert!(rig.run_until(60.0, |r| r.control.out.axes[T].stage == 6));
    rig.run_for(3.0);
    assert!(rig.lessons().is_empty(), "{:?}", rig.events);
    assert_eq!(rig.control.out.axes[T].learned_moves, 0);
}

#[test]
fn a_laser_stuck_briefly_does_not_fault_but_does_not_teach() {
    let mut rig = Rig::new(&Config::default());
    rig.command(command::MOVE, 9.0);
    rig.run_for(5.0);
    rig.laser_stuck = Some(rig.plant.laser_position_m() as f32);
    rig.run_for(0.4);
    rig.laser_stuck = None;
    assert!(rig.run_until(60.0, |r| r.control.out.axes[T].stage == 6));
    assert_eq!(
        rig.control.out.axes[T].fault, 0,
        "shorter than the fault-3 timeout"
    );
    rig.run_for(3.0);
    assert!(rig.lessons().is_empty(), "{:?}", rig.events);
}

#[test]
fn learning_disabled_keeps_the_configured_values() {
    let mut cfg = Config::default();
    cfg.learning.enabled = false;
    let mut rig = Rig::new(&cfg);
    rig.move_to(9.0);
    assert!(rig.lessons().is_empty());
    let o = rig.control.out.axes[T];
    assert_eq!((o.learned_delay_s, o.learned_moves), (0.15, 0));
    // The within-move slip estimate predates learning and stays on.
    assert!((0.95..=1.0).contains(&o.learned_speed_ratio));
}

#[test]
fn a_restored_state_is_published_and_an_implausible_one_refused_whole() {
    let mut rig = Rig::new(&Config::default());
    let good = LearnedState {
        delay_s: Some(0.2),
        speed_ratio: Some(0.985),
        braking: None,
        moves: 4,
    };
    rig.control.cycle.restore_learned(T, good).unwrap();
    rig.step();
    let o = rig.control.out.axes[T];
    assert_eq!(o.learned_delay_s, 0.2);
    assert_eq!(o.learned_moves, 4);
    let bad = LearnedState {
        delay_s: Some(5.0),
        speed_ratio: Some(0.985),
        braking: None,
        moves: 9,
    };
    assert!(rig.control.cycle.restore_learned(0, bad).is_err());
    assert!(rig
        .control
        .cycle
        .restore_learned(
            7,
            LearnedState {
                delay_s: None,
                speed_ratio: None,
                braking: None,
                moves: 0
            }
        )
        .is_err());
    rig.step();
    assert_eq!(rig.control.out.axes[0].learned_moves, 0, "refused whole");
    assert_eq!(rig.control.out.axes[0].learned_delay_s, 0.15);
}

/// How the laser value travels PLC → daemon in the link tests.
#[derive(Debug, Clone, Copy)]
struct Link {
    /// Delivery latency: `latency_s` + uniform [0, `jitter_s`), FIFO.
    latency_s: f64,
    jitter_s: f64,
    /// The PLC's cycle is 10 ms · (1 + `drift`) (its own clock).
    drift: f64,
    /// Extra uniform [0, `cycle_jitter_s`) on each PLC cycle.
    cycle_jitter_s: f64,
    /// The drive holds the reference the PLC read at its cycle.
    hold_ref: bool,
}

impl Link {
    /// `DIAG_LAT`, `DIAG_JIT`, `DIAG_PLC_DRIFT`, `DIAG_PLC_JIT` (s), `DIAG_HOLD_REF`
    /// override the fields (for diagnosis).
    fn with_env(self) -> Link {
        let v = |k: &str, d: f64| {
            std::env::var(k)
                .ok()
                .and_then(|s| s.parse::<f64>().ok())
                .unwrap_or(d)
        };
        Link {
            latency_s: v("DIAG_LAT", self.latency_s),
            jitter_s: v("DIAG_JIT", self.jitter_s),
            drift: v("DIAG_PLC_DRIFT", self.drift),
            cycle_jitter_s: v("DIAG_PLC_JIT", self.cycle_jitter_s),
            hold_ref: self.hold_ref || std::env::var_os("DIAG_HOLD_REF").is_some(),
        }
    }
}

/// The 8 m move of learn_delay_8m through `link`, 10 seeds: how many learned
/// the delay (0.17–0.25 s) on this first move.
fn first_moves_learning_the_delay(link: Link) -> usize {
    use rand::{Rng, SeedableRng};
    let link = link.with_env();
    let mut learned = 0;
    for seed in 0..10u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rig = Rig::new(&Config::default());
        let mut queue: std::collections::VecDeque<(f64, f32)> = Default::default();
        let mut next_sample = rig.control.t_s + 0.0037;
        let mut seen = rig.plant.laser_position_m() as f32;
        let mut drive_ref = 0.0;
        let rand =
            |rng: &mut rand_chacha::ChaCha8Rng, max: f64| rng.random_range(0.0..max.max(1e-9));
        rig.command(command::MOVE, 9.0);
        for _ in 0..4000 {
            // The plant at 1 ms; the PLC samples on its own cycle.
            for _ in 0..10 {
                let r = if link.hold_ref {
                    drive_ref
                } else {
                    f64::from(rig.control.out.axes[T].speed_ref_mps)
                };
                rig.plant.step(0.001, r);
                rig.control.t_s += 0.001;
                if rig.control.t_s >= next_sample {
                    next_sample += 0.01 * (1.0 + link.drift) + rand(&mut rng, link.cycle_jitter_s);
                    drive_ref = f64::from(rig.control.out.axes[T].speed_ref_mps);
                    let lat = link.latency_s + rand(&mut rng, link.jitter_s);
                    queue.push_back((rig.control.t_s + lat, rig.plant.laser_position_m() as f32));
                }
            }
            while let Some(&(ta, v)) = queue.front() {
                if ta > rig.control.t_s {
                    break;
                }
                seen = v;
                queue.pop_front();
            }
            rig.control.inputs.heartbeat = rig.control.inputs.heartbeat.wrapping_add(1);
            rig.control.inputs.axes[T].position_m = seen;
            rig.control.run(&mut rig.events);
        }
        let o = rig.control.out.axes[T];
        eprintln!(
            "seed {seed}: stage {} delay {:.3} moves {}",
            o.stage, o.learned_delay_s, o.learned_moves
        );
        assert_eq!(o.stage, 6, "arrived");
        if (0.17..=0.25).contains(&o.learned_delay_s) {
            learned += 1;
        }
    }
    eprintln!("{link:?}: learned the delay in {learned}/10");
    learned
}

/// The laser value reaches the daemon as over Modbus: sampled by the PLC
/// every 10 ms at its own phase and delivered 5–25 ms later, so the daemon
/// now and then sees a value twice or skips one. The stage-1 delay fit must
/// still find the delay (0.20 s + the link's latency). With learn-core
/// e11c356: 0/10 (a constant latency: 10/10); since 0576b8f: 10/10.
#[test]
fn stage1_delay_is_learned_through_a_jittery_plc_link() {
    let n = first_moves_learning_the_delay(Link {
        latency_s: 0.005,
        jitter_s: 0.02,
        drift: 0.0,
        cycle_jitter_s: 0.0,
        hold_ref: false,
    });
    assert!(n >= 9, "learned the delay in {n}/10 runs");
}

/// Over loopback the delivery takes well under a millisecond, but the PLC's
/// 10 ms clock is not the daemon's: a 0.1 % drift moves the value's age
/// slowly across a control-cycle boundary during stage 1 (a one-cycle step
/// in the age, not noise). Measured with learn-core 86c63d0: 0/10 (0.02 %:
/// 10/10; 0.1 % with 5–25 ms random delivery: 10/10; the stage-1 fit read
/// 0.258 s). Since the lesson's delay comes from the stage-3 fit (session 4):
/// 10/10 at 0.205 s.
#[test]
fn stage1_delay_is_learned_when_the_plc_clock_drifts() {
    let n = first_moves_learning_the_delay(Link {
        latency_s: 0.003,
        jitter_s: 0.0,
        drift: 0.001,
        cycle_jitter_s: 0.0,
        hold_ref: true,
    });
    assert!(n >= 9, "learned the delay in {n}/10 runs");
}
