//! [`SwayObserver`]: the load's sway from the pendulum model, corrected by a sway
//! sensor whose samples arrive late (docs/SWAY.md).
//!
//! The model is the linearised pendulum `θ'' = −ω²θ − a/l` driven by the trolley's
//! acceleration as the drive makes it from the reference: the reference the axis
//! sent, `delay_s` later, times the speed ratio `k` (the learner's effective delay
//! and slip). It runs every control cycle, in closed form per piece of constant
//! acceleration, so the estimate is good between samples and at the control rate.
//!
//! A sensor sample measures the load's offset `l·sin θ` at `t_m = seen − latency`.
//! The observer keeps the reference of the last seconds and snapshots of its state,
//! propagates the state from the last snapshot before `t_m` to `t_m`, and corrects it
//! there with the innovation `e = θ_meas − θ̂(t_m)`: `δθ = g₁·e`, `δθ̇ = g₂·e`. The
//! correction is a free swing of the linear model, so it reaches the present (and
//! every later snapshot) rotated by `ω·(t − t_m)`. The gains place the error's poles
//! at `ω_o` with damping `ζ_o` ([`OBSERVER_OMEGA_RADPS`], [`OBSERVER_ZETA`]), scaled
//! by the time since the last accepted sample.
//!
//! The sensor is trusted (source [`SwaySource::Fused`]) only after
//! [`ACQUIRE_S`] of consistent samples; a sample counter that does not change for the
//! timeout, a NaN, an offset beyond [`PLAUSIBLE_SWAY_RAD`], or [`JUMPS_TO_LOSE`]
//! innovations in a row beyond the gate ([`JUMP_GATE_MIN_RAD`], or a share of the
//! swing) make it [`SwaySource::Lost`]: the model goes on from its last corrected
//! state, never from a stale sample.

/// Standard gravity, m/s² (the planner's `G_MPS2`: this module depends on nothing
/// else in the crate).
pub const G_MPS2: f64 = 9.81;

/// Where the estimate comes from (the contract's `sway_source` codes 0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SwaySource {
    /// No sensor configured: the model alone.
    #[default]
    Model,
    /// The sensor's samples correct the model.
    Fused,
    /// A sensor is configured but lost (or not yet trusted): the model goes on.
    Lost,
}

/// Error poles of the observer, rad/s (the error decays as `e^{−ζ_o·ω_o·t}`).
pub const OBSERVER_OMEGA_RADPS: f64 = 5.0;
/// Damping of the observer's error.
pub const OBSERVER_ZETA: f64 = 0.9;
/// Consistent samples for this long before the sensor is trusted again, s.
pub const ACQUIRE_S: f64 = 1.0;
/// A sensor offset beyond `l·sin` of this is implausible, rad (20°).
pub const PLAUSIBLE_SWAY_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Innovations below this always pass the jump gate, rad (0.5°; ±1 mm of sensor noise
/// is 0.015° at rope 4 m).
pub const JUMP_GATE_MIN_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Beyond the minimum, the gate grows with this share of the swing's amplitude.
pub const JUMP_GATE_SHARE: f64 = 0.3;
/// Gated innovations in a row that make the sensor lost.
pub const JUMPS_TO_LOSE: u32 = 3;
/// The time between two samples the gains are scaled for, at most, s.
const MAX_SAMPLE_GAP_S: f64 = 0.2;

/// References kept (one per control cycle: 5.12 s at 10 ms).
const REFS: usize = 512;
/// State snapshots kept (one per control cycle).
const SNAPS: usize = 256;

/// What the observer knows of the sensor (`[axes.X]` sway_sensor keys).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Age of a sample when the PLC writes it, s.
    pub latency_s: f64,
    /// The sample counter unchanged this long: lost, s.
    pub timeout_s: f64,
}

/// The sway at one instant, angle and rate (load ahead of the trolley positive).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Swing {
    pub theta_rad: f64,
    pub rate_radps: f64,
}

impl Swing {
    /// Amplitude of the free swing at `omega_radps`, rad.
    pub fn amplitude_rad(&self, omega_radps: f64) -> f64 {
        self.theta_rad.hypot(self.rate_radps / omega_radps)
    }
    /// The free swing `dt_s` later (no trolley acceleration).
    fn rotated(self, omega: f64, dt_s: f64) -> Self {
        let (s, c) = (omega * dt_s).sin_cos();
        Self {
            theta_rad: self.theta_rad * c + self.rate_radps / omega * s,
            rate_radps: -self.theta_rad * omega * s + self.rate_radps * c,
        }
    }
    /// `dt_s` of constant trolley acceleration `accel_mps2` (closed form).
    fn driven(self, omega: f64, rope_m: f64, accel_mps2: f64, dt_s: f64) -> Self {
        let centre = -accel_mps2 / (omega * omega * rope_m);
        let free = Swing {
            theta_rad: self.theta_rad - centre,
            rate_radps: self.rate_radps,
        }
        .rotated(omega, dt_s);
        Swing {
            theta_rad: free.theta_rad + centre,
            rate_radps: free.rate_radps,
        }
    }
}

/// A fixed-capacity ring (the control cycle allocates nothing).
#[derive(Debug, Clone, Copy)]
struct Ring<T: Copy + Default, const N: usize> {
    items: [T; N],
    /// Index of the next write; `len` items before it are valid.
    head: usize,
    len: usize,
}

impl<T: Copy + Default, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self {
            items: [T::default(); N],
            head: 0,
            len: 0,
        }
    }
}

impl<T: Copy + Default, const N: usize> Ring<T, N> {
    fn push(&mut self, v: T) {
        self.items[self.head] = v;
        self.head = (self.head + 1) % N;
        self.len = (self.len + 1).min(N);
    }
    /// The `i`-th newest item (0 = newest).
    fn back(&self, i: usize) -> Option<&T> {
        (i < self.len).then(|| &self.items[(self.head + N - 1 - i) % N])
    }
    fn back_mut(&mut self, i: usize) -> Option<&mut T> {
        (i < self.len).then(|| &mut self.items[(self.head + N - 1 - i) % N])
    }
    fn clear(&mut self) {
        self.len = 0;
    }
}

/// The reference speed the axis sent from `t_s` on, m/s.
#[derive(Debug, Clone, Copy, Default)]
struct RefPoint {
    t_s: f64,
    v_mps: f64,
}

/// The state at `t_s`.
#[derive(Debug, Clone, Copy, Default)]
struct Snapshot {
    t_s: f64,
    swing: Swing,
}

/// Sensor bookkeeping: the counter, the last new sample, the acquisition.
#[derive(Debug, Clone, Copy, Default)]
struct Track {
    last_seq: Option<u16>,
    /// When the counter last changed, s.
    last_new_s: f64,
    /// When the last sample was accepted, s (its `t_m`).
    last_accepted_s: Option<f64>,
    /// Consistent samples since this instant, s (`None`: none yet).
    acquiring_since_s: Option<f64>,
    jumps_in_a_row: u32,
    source: SwaySource,
}

/// The fused sway estimate of one axis. See the module docs.
#[derive(Debug, Clone)]
pub struct SwayObserver {
    sensor: Option<SensorParams>,
    rope_m: f64,
    /// The state at `now_s`.
    swing: Swing,
    now_s: Option<f64>,
    /// Effective drive delay and speed ratio the model uses.
    delay_s: f64,
    ratio: f64,
    refs: Ring<RefPoint, REFS>,
    snaps: Ring<Snapshot, SNAPS>,
    track: Track,
}

impl SwayObserver {
    /// A load at rest on `rope_m`; `sensor`: `None` runs the model alone (source 0).
    pub fn new(sensor: Option<SensorParams>, rope_m: f64) -> Self {
        let track = Track {
            source: if sensor.is_some() {
                SwaySource::Lost
            } else {
                SwaySource::Model
            },
            ..Track::default()
        };
        Self {
            sensor,
            rope_m: if rope_m.is_finite() && rope_m > 0.0 {
                rope_m
            } else {
                1.0
            },
            swing: Swing::default(),
            now_s: None,
            delay_s: 0.0,
            ratio: 1.0,
            refs: Ring::default(),
            snaps: Ring::default(),
            track,
        }
    }

    pub fn source(&self) -> SwaySource {
        self.track.source
    }
    /// The estimate now.
    pub fn swing(&self) -> Swing {
        self.swing
    }
    pub fn omega_radps(&self) -> f64 {
        (G_MPS2 / self.rope_m).sqrt()
    }
    pub fn rope_m(&self) -> f64 {
        self.rope_m
    }
    /// Time of the estimate, s (`None` before the first step).
    pub fn now_s(&self) -> Option<f64> {
        self.now_s
    }
    /// Set the state (tests; a commissioning that knows the swing).
    pub fn set_swing(&mut self, swing: Swing) {
        if swing.theta_rad.is_finite() && swing.rate_radps.is_finite() {
            self.swing = swing;
            self.snaps.clear();
        }
    }

    /// One control cycle: the reference the axis sends from `now_s` on, the rope, and
    /// the drive as the learner sees it (`delay_s` ≥ 0 including the reference hold,
    /// `ratio` > 0). Invalid inputs keep the previous ones; time never runs backwards.
    pub fn step(&mut self, now_s: f64, speed_ref_mps: f64, rope_m: f64, delay_s: f64, ratio: f64) {
        if !now_s.is_finite() || self.now_s.is_some_and(|t| now_s < t) {
            return;
        }
        if delay_s.is_finite() && delay_s >= 0.0 {
            self.delay_s = delay_s;
        }
        if ratio.is_finite() && ratio > 0.0 {
            self.ratio = ratio;
        }
        let v = if speed_ref_mps.is_finite() {
            speed_ref_mps
        } else {
            self.refs.back(0).map_or(0.0, |r| r.v_mps)
        };
        // The reference from now on is known before the state reaches now (with no
        // delay it acts at once).
        self.refs.push(RefPoint {
            t_s: now_s,
            v_mps: v,
        });
        if let Some(t0) = self.now_s {
            self.swing = self.propagate(self.swing, t0, now_s);
        }
        if rope_m.is_finite() && rope_m > 0.0 {
            self.rope_m = rope_m;
        }
        self.now_s = Some(now_s);
        self.snaps.push(Snapshot {
            t_s: now_s,
            swing: self.swing,
        });
    }

    /// The reference speed at `t_s` (linear between cycles: the held reference
    /// delayed by half a cycle is in `delay_s`), m/s.
    fn ref_at(&self, t_s: f64) -> f64 {
        let mut newer: Option<RefPoint> = None;
        for i in 0..self.refs.len {
            let Some(&r) = self.refs.back(i) else { break };
            if r.t_s <= t_s {
                return match newer {
                    Some(n) if n.t_s > r.t_s => {
                        r.v_mps + (n.v_mps - r.v_mps) * (t_s - r.t_s) / (n.t_s - r.t_s)
                    }
                    _ => r.v_mps,
                };
            }
            newer = Some(r);
        }
        // Older than the history: the oldest known (at rest before the first).
        newer.map_or(0.0, |r| if self.refs.len < REFS { 0.0 } else { r.v_mps })
    }

    /// The state `from_s` → `to_s` driven by the trolley acceleration the drive made
    /// of the reference: pieces between the delayed reference's points.
    fn propagate(&self, mut swing: Swing, from_s: f64, to_s: f64) -> Swing {
        let (w, l, d, k) = (self.omega_radps(), self.rope_m, self.delay_s, self.ratio);
        let mut t = from_s;
        // Reference points (delayed) strictly inside (from, to), oldest first: walk
        // back to the first one before from − d, then forward.
        let mut idx = 0;
        while let Some(r) = self.refs.back(idx) {
            if r.t_s + d <= from_s {
                break;
            }
            idx += 1;
        }
        loop {
            // Next breakpoint after t.
            let next = (0..=idx)
                .rev()
                .filter_map(|i| self.refs.back(i))
                .map(|r| r.t_s + d)
                .find(|&b| b > t + 1e-12)
                .unwrap_or(f64::INFINITY)
                .min(to_s);
            let h = next - t;
            if h > 0.0 {
                let a = k * (self.ref_at(next - d) - self.ref_at(t - d)) / h;
                swing = swing.driven(w, l, a, h);
            }
            t = next;
            if t >= to_s {
                return swing;
            }
        }
    }

    /// This cycle's sensor registers, read at `now_s` (after [`Self::step`]): the
    /// offset `offset_m` (NaN: no valid reading) and the sample counter `seq`.
    pub fn sensor(&mut self, now_s: f64, offset_m: f64, seq: u16) {
        let Some(p) = self.sensor else { return };
        if !now_s.is_finite() {
            return;
        }
        if self.track.last_seq.is_none() {
            // The counter found at start-up is a baseline: its value may be stale.
            self.track.last_seq = Some(seq);
            self.track.last_new_s = now_s;
            return;
        }
        let new = self.track.last_seq != Some(seq);
        if !new {
            if now_s - self.track.last_new_s > p.timeout_s {
                self.lose();
            }
            return;
        }
        self.track.last_seq = Some(seq);
        self.track.last_new_s = now_s;
        let l = self.rope_m;
        let plausible = offset_m.is_finite() && offset_m.abs() <= l * PLAUSIBLE_SWAY_RAD.sin();
        if !plausible {
            self.lose();
            return;
        }
        let t_m = now_s - p.latency_s;
        let Some(at_m) = self.state_at(t_m) else {
            // Older than the history: no use.
            return;
        };
        let theta_m = (offset_m / l).asin();
        let e = theta_m - at_m.theta_rad;
        let w = self.omega_radps();
        let trusted = self.track.source == SwaySource::Fused;
        let gate = JUMP_GATE_MIN_RAD + JUMP_GATE_SHARE * at_m.amplitude_rad(w);
        if trusted && e.abs() > gate {
            self.track.jumps_in_a_row += 1;
            if self.track.jumps_in_a_row >= JUMPS_TO_LOSE {
                self.lose();
            }
            return;
        }
        self.track.jumps_in_a_row = 0;
        let h = self
            .track
            .last_accepted_s
            .map_or(MAX_SAMPLE_GAP_S, |t| (t_m - t).clamp(0.0, MAX_SAMPLE_GAP_S));
        self.track.last_accepted_s = Some(t_m);
        let wo = OBSERVER_OMEGA_RADPS;
        let g1 = (2.0 * OBSERVER_ZETA * wo * h).min(1.0);
        let g2 = (wo * wo - w * w).max(0.0) * h;
        let delta = Swing {
            theta_rad: g1 * e,
            rate_radps: g2 * e,
        };
        self.apply(t_m, delta);
        let since = *self.track.acquiring_since_s.get_or_insert(t_m);
        if t_m - since >= ACQUIRE_S {
            self.track.source = SwaySource::Fused;
        }
    }

    fn lose(&mut self) {
        if self.sensor.is_some() {
            self.track.source = SwaySource::Lost;
            self.track.acquiring_since_s = None;
            self.track.last_accepted_s = None;
            self.track.jumps_in_a_row = 0;
        }
    }

    /// The state at `t_s` from the newest snapshot not after it; `None` when `t_s`
    /// is older than every snapshot.
    pub fn state_at(&self, t_s: f64) -> Option<Swing> {
        let now = self.now_s?;
        if t_s >= now {
            return Some(self.propagate(self.swing, now, t_s));
        }
        (0..self.snaps.len).find_map(|i| {
            let s = self.snaps.back(i)?;
            (s.t_s <= t_s).then(|| self.propagate(s.swing, s.t_s, t_s))
        })
    }

    /// Add the correction `delta` made at `t_m` to every snapshot from `t_m` on and
    /// to the present, as the free swing it is.
    fn apply(&mut self, t_m: f64, delta: Swing) {
        let w = self.omega_radps();
        let add = |s: Swing, t: f64| {
            let d = delta.rotated(w, t - t_m);
            Swing {
                theta_rad: s.theta_rad + d.theta_rad,
                rate_radps: s.rate_radps + d.rate_radps,
            }
        };
        for i in 0..self.snaps.len {
            match self.snaps.back_mut(i) {
                Some(s) if s.t_s >= t_m => s.swing = add(s.swing, s.t_s),
                _ => break,
            }
        }
        if let Some(now) = self.now_s {
            self.swing = add(self.swing, now);
        }
    }
}

#[cfg(test)]
#[path = "sway_observer_tests.rs"]
mod tests;
