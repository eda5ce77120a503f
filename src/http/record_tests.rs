use super::*;

const CYCLE_S: f64 = 0.01;

fn cycle(position_m: f64, speed_ref_mps: f64, stage: Stage, moving: bool) -> AxisCycle {
    AxisCycle {
        values: AxisValues {
            position_m,
            speed_ref_mps,
            stage: stage.code(),
            fault: 0,
            fault_value: 0.0,
            sway_deg: 0.5,
            remaining_m: 0.0,
            learned: Learned {
                delay_s: 0.15,
                speed_ratio: 1.0,
                moves: 0,
                braking: BrakingPreview::default(),
            },
        },
        moving,
        motion: MotionProfile::Paper,
        profile: Some(ProfileKind::Full),
    }
}

/// Axis 1 of 2 moves 1 → 3 m in `moving_cycles`, then rests at `rest_m`.
fn run_move(r: &mut Recorder, t0: f64, moving_cycles: usize, rest_m: f64) -> Vec<FinishedMove> {
    let mut done = Vec::new();
    let idle = cycle(0.0, 0.0, Stage::Idle, false);
    let mut t = t0;
    let accept = [(1, AxisEvent::MoveAccepted { target_m: 3.0 })];
    for k in 0..moving_cycles {
        let x = 1.0 + 2.0 * k as f64 / moving_cycles as f64;
        let ev: &[(usize, AxisEvent)] = if k == 0 { &accept } else { &[] };
        let c = cycle(x, 0.5, Stage::Cruise, true);
        r.record_cycle(t, 4.0, &[idle, c], ev, |m| done.push(m));
        t += CYCLE_S;
    }
    let rest_cycles = (SETTLE_S / CYCLE_S) as usize + 5;
    for _ in 0..rest_cycles {
        let c = cycle(rest_m, 0.0, Stage::Arrived, false);
        r.record_cycle(t, 4.0, &[idle, c], &[], |m| done.push(m));
        t += CYCLE_S;
    }
    done
}

#[test]
fn a_move_is_recorded_with_its_error_after_settling() {
    let mut r = Recorder::new(2);
    let done = run_move(&mut r, 10.0, 300, 3.002);
    assert_eq!(done.len(), 1);
    let m = &done[0];
    assert_eq!((m.id, m.axis), (1, 1));
    assert_eq!((m.from_m, m.to_m), (1.0, 3.0));
    assert!((m.error_m - (-0.002)).abs() < 1e-6, "{}", m.error_m);
    assert!((m.duration_s - 3.0).abs() < 1e-9, "{}", m.duration_s);
    assert_eq!(m.result, MoveResult::Arrived);
    assert_eq!(m.profile, Some(ProfileKind::Full));
    // One row per cycle: the motion plus the settle window.
    let settle = (SETTLE_S / CYCLE_S).round() as usize;
    assert!(m.trace.len() >= 300 + settle, "{}", m.trace.len());
    assert_eq!(m.trace[0].t_s, 0.0);
    assert!(m.trace.windows(2).all(|w| w[1].t_s > w[0].t_s));
    assert!(!m.trace_truncated);
    let live = &r.live().axes[1];
    assert_eq!(live.moves_total, 1);
    assert_eq!(live.last_move.map(|l| l.id), Some(1));
    assert_eq!(r.live().axes[0].moves_total, 0);
    // Constant sway, no rate: the residual amplitude is |θ|.
    assert!((m.residual_sway_deg - 0.5).abs() < 1e-6);
    assert!((m.max_sway_deg - 0.5).abs() < 1e-6);
}

#[test]
fn ids_count_up_and_buffers_are_reused() {
    let mut r = Recorder::new(2);
    let a = run_move(&mut r, 0.0, 100, 3.0);
    let b = run_move(&mut r, 10.0, 100, 3.0);
    assert_eq!((a[0].id, b[0].id), (1, 2));
    assert_eq!(r.live().axes[1].moves_total, 2);
    assert_eq!(r.axes[1].trace.capacity(), TRACE_CAPACITY);
}

/// A one-axis recorder and the moves it finished.
struct OneAxis {
    r: Recorder,
    done: Vec<FinishedMove>,
}

impl OneAxis {
    fn new() -> Self {
        Self {
            r: Recorder::new(1),
            done: Vec::new(),
        }
    }

    /// Record axis 0's cycle `c` at `t_s` (rope 4 m) with `events`.
    fn record(&mut self, t_s: f64, c: AxisCycle, events: &[(usize, AxisEvent)]) {
        let done = &mut self.done;
        self.r
            .record_cycle(t_s, 4.0, &[c], events, |m| done.push(m));
    }

    /// Record axis 0's cycle `c` at `t_s` in which a move to `target_m` is accepted.
    fn accept(&mut self, t_s: f64, target_m: f64, c: AxisCycle) {
        self.record(t_s, c, &[(0, AxisEvent::MoveAccepted { target_m })]);
    }
}

#[test]
fn a_fault_during_the_move_is_its_result_and_is_counted() {
    let mut a = OneAxis::new();
    a.accept(0.0, 5.0, cycle(1.0, 0.2, Stage::Accelerate, true));
    let fault = [(0, AxisEvent::Faulted(FaultCode::PositionImplausible))];
    a.record(0.01, cycle(1.1, 0.1, Stage::Faulted, true), &fault);
    let mut t = 0.02;
    while t < 3.0 {
        a.record(t, cycle(1.2, 0.0, Stage::Faulted, false), &[]);
        t += CYCLE_S;
    }
    assert_eq!(a.done.len(), 1);
    assert_eq!(
        a.done[0].result,
        MoveResult::Faulted(FaultCode::PositionImplausible)
    );
    assert_eq!(a.done[0].result.label(), "fault 2");
    assert_eq!(a.r.live().axes[0].faults_total[2], 1);
    // A fault at standstill (a refused command) is counted too, no move.
    let fault = [(0, AxisEvent::Faulted(FaultCode::TargetOutOfLimits))];
    a.record(4.0, cycle(1.2, 0.0, Stage::Faulted, false), &fault);
    assert_eq!(a.r.live().axes[0].faults_total[4], 1);
    assert_eq!(a.done.len(), 1);
}

/// The result is the one the move had when its motion ended: a heartbeat loss
/// 0.5 s after the arrival is counted for the axis, the move stays arrived
/// with its error; a fault in the very cycle the motion ends is that move's.
#[test]
fn a_fault_after_the_arrival_does_not_change_the_arrived_result() {
    let mut a = OneAxis::new();
    a.accept(0.0, 5.0, cycle(1.0, 0.2, Stage::Accelerate, true));
    a.record(0.01, cycle(4.9, 0.1, Stage::Brake, true), &[]);
    let mut t = 0.02;
    a.record(t, cycle(4.998, 0.0, Stage::Arrived, false), &[]);
    let lost = [(0, AxisEvent::Faulted(FaultCode::HeartbeatLost))];
    while t < 3.0 {
        t += CYCLE_S;
        let (stage, ev): (Stage, &[(usize, AxisEvent)]) = if t < 0.5 {
            (Stage::Arrived, &[])
        } else if t < 0.5 + CYCLE_S {
            (Stage::Faulted, &lost)
        } else {
            (Stage::Faulted, &[])
        };
        a.record(t, cycle(4.998, 0.0, stage, false), ev);
    }
    assert_eq!(a.done.len(), 1);
    let m = &a.done[0];
    assert_eq!(m.result, MoveResult::Arrived, "{:?}", m.result);
    assert!((m.error_m - 0.002).abs() < 1e-6, "{}", m.error_m);
    assert!((m.duration_s - 0.02).abs() < 1e-9, "{}", m.duration_s);
    assert_eq!(a.r.live().axes[0].faults_total[1], 1);

    // The fault that ends the motion (same cycle) is the move's result.
    let mut b = OneAxis::new();
    b.accept(0.0, 5.0, cycle(1.0, 0.2, Stage::Accelerate, true));
    b.record(0.01, cycle(1.1, 0.0, Stage::Faulted, false), &lost);
    b.record(2.0, cycle(1.1, 0.0, Stage::Faulted, false), &[]);
    assert_eq!(
        b.done[0].result,
        MoveResult::Faulted(FaultCode::HeartbeatLost)
    );
}

#[test]
fn a_new_move_during_settling_finishes_the_previous_one() {
    let mut a = OneAxis::new();
    a.accept(0.0, 2.0, cycle(1.0, 0.1, Stage::Creep, true));
    a.record(0.5, cycle(2.0, 0.0, Stage::Arrived, false), &[]);
    assert!(a.done.is_empty());
    a.accept(0.6, 2.0, cycle(2.0, 0.1, Stage::Accelerate, true));
    assert_eq!(a.done.len(), 1);
    assert_eq!(a.done[0].trace.len(), 2);
    assert!((a.done[0].duration_s - 0.5).abs() < 1e-9);
}

#[test]
fn a_trace_longer_than_the_buffer_is_truncated_not_grown() {
    let mut a = OneAxis::new();
    let c = cycle(1.0, 0.1, Stage::Creep, true);
    a.accept(0.0, 2.0, c);
    for k in 1..TRACE_CAPACITY + 10 {
        a.record(k as f64 * CYCLE_S, c, &[]);
    }
    assert_eq!(a.r.axes[0].trace.capacity(), TRACE_CAPACITY);
    let end = (TRACE_CAPACITY + 10) as f64 * CYCLE_S;
    for k in 0..200 {
        a.record(
            end + k as f64 * CYCLE_S,
            cycle(2.0, 0.0, Stage::Arrived, false),
            &[],
        );
    }
    assert_eq!(a.done.len(), 1);
    assert!(a.done[0].trace_truncated);
    assert_eq!(a.done[0].trace.len(), TRACE_CAPACITY);
}

#[test]
fn lateness_buckets_and_snapshot_copy() {
    let mut l = Lateness::default();
    for late_s in [0.0, 40e-6, 150e-6, 3e-3, 1.0] {
        l.record(late_s);
    }
    let b = l.buckets();
    assert_eq!(b.len(), LATENESS_BUCKETS_S.len() + 1);
    assert_eq!(b[0], (50e-6, 2));
    assert_eq!(b[2], (200e-6, 1));
    assert_eq!(b[6], (5e-3, 1));
    assert_eq!(b.last().copied(), Some((f64::INFINITY, 1)));
    assert_eq!(l.count, 5);

    let r = Recorder::new(2);
    let mut dst = LiveSnapshot::default();
    r.live().copy_into(&mut dst);
    let cap = dst.axes.capacity();
    r.live().copy_into(&mut dst);
    assert_eq!(dst.axes.len(), 2);
    assert_eq!(dst.axes.capacity(), cap);
    assert_eq!(&dst, r.live());
}

/// The learned values' last change is stamped with the uptime of the cycle
/// whose move count differs from the one before; the first cycle (a state
/// restored at start) is not a change.
#[test]
fn the_learned_change_is_stamped_when_the_move_count_changes() {
    let mut a = OneAxis::new();
    let with_moves = |moves: u16| {
        let mut c = cycle(1.0, 0.0, Stage::Idle, false);
        c.values.learned.moves = moves;
        c
    };
    a.record(0.0, with_moves(5), &[]);
    a.record(0.01, with_moves(5), &[]);
    assert_eq!(a.r.live().axes[0].learned_changed_s, None);
    a.record(0.02, with_moves(6), &[]);
    a.record(0.03, with_moves(6), &[]);
    assert_eq!(a.r.live().axes[0].learned_changed_s, Some(0.02));
    // Command 4: back to 0.
    a.record(0.04, with_moves(0), &[]);
    assert_eq!(a.r.live().axes[0].learned_changed_s, Some(0.04));
}
