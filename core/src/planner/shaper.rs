//! Input shapers (Singer & Seering): a reference convolved with a few positive
//! impulses summing to 1 leaves an undamped pendulum of period `T` at rest.
//!
//! - ZV: `½` at 0, `½` at `T/2` (shortest; exact for the known period).
//! - ZVD: `¼, ½, ¼` at 0, `T/2`, `T` (also zero slope in the period: robust to a
//!   ±10 % period error at the cost of `T/2` more time).
//!
//! The impulses are positive, so a shaped reference never exceeds the peak speed nor the
//! peak acceleration of the unshaped one. [`Shaper::apply`] shapes an analytic profile
//! (the direct planner's); [`StreamingShaper`] shapes a sampled reference cycle by cycle
//! (operator input) with a buffer allocated once.

use super::profile::sway_period_s;

/// Most impulses any shaper here has.
pub const MAX_IMPULSES: usize = 3;

/// Which shaper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShaperKind {
    Zv,
    Zvd,
}

/// Impulse amplitudes and delays for one pendulum period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaper {
    n: usize,
    amp: [f64; MAX_IMPULSES],
    delay_s: [f64; MAX_IMPULSES],
}

impl Shaper {
    /// The shaper for a pendulum of period `period_s` (> 0 and finite, else `None`).
    pub fn new(kind: ShaperKind, period_s: f64) -> Option<Self> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return None;
        }
        let h = 0.5 * period_s;
        Some(match kind {
            ShaperKind::Zv => Self {
                n: 2,
                amp: [0.5, 0.5, 0.0],
                delay_s: [0.0, h, 0.0],
            },
            ShaperKind::Zvd => Self {
                n: 3,
                amp: [0.25, 0.5, 0.25],
                delay_s: [0.0, h, period_s],
            },
        })
    }
    /// The shaper for the live rope length (`None` when it is not positive and finite).
    pub fn for_rope(kind: ShaperKind, rope_length_m: f64) -> Option<Self> {
        if !(rope_length_m.is_finite() && rope_length_m > 0.0) {
            return None;
        }
        Self::new(kind, sway_period_s(rope_length_m))
    }
    /// `(amplitude, delay s)` of each impulse, in delay order.
    pub fn impulses(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.amp[..self.n]
            .iter()
            .copied()
            .zip(self.delay_s[..self.n].iter().copied())
    }
    /// Delay of the last impulse: how much longer a shaped move takes, s.
    pub fn duration_s(&self) -> f64 {
        self.delay_s[self.n - 1]
    }
    /// Amplitude of the last impulse.
    pub fn last_amplitude(&self) -> f64 {
        self.amp[self.n - 1]
    }
    /// Delay of the impulse before the last one, s.
    pub fn second_last_delay_s(&self) -> f64 {
        self.delay_s[self.n - 2]
    }
    /// `Σ A_i · f(t − t_i)`: the shaped value at `t` of a reference `f`.
    pub fn apply(&self, t_s: f64, f: impl Fn(f64) -> f64) -> f64 {
        self.impulses().map(|(a, d)| a * f(t_s - d)).sum()
    }
}

/// Shapes a reference given one sample per control cycle (held until the next). The
/// history buffer is sized once from the longest period and the shortest cycle, so
/// the cycle never allocates; samples older than the buffer are forgotten, which only
/// matters when the cycle is shorter than promised.
#[derive(Debug, Clone)]
pub struct StreamingShaper {
    shaper: Shaper,
    /// Ring of (time, value), oldest at `head`.
    ring: Vec<(f64, f64)>,
    head: usize,
    len: usize,
}

impl StreamingShaper {
    /// `max_period_s` bounds the periods [`Self::set_shaper`] will be given;
    /// `min_cycle_s` the shortest cycle. `None` when either is not positive.
    pub fn new(shaper: Shaper, max_period_s: f64, min_cycle_s: f64) -> Option<Self> {
        if !(max_period_s > 0.0 && min_cycle_s > 0.0 && max_period_s.is_finite()) {
            return None;
        }
        let cap = (max_period_s / min_cycle_s).ceil().min(1e6) as usize + 4;
        Some(Self {
            shaper,
            ring: vec![(f64::NEG_INFINITY, 0.0); cap],
            head: 0,
            len: 0,
        })
    }
    /// A new period (the rope length changed); the history stays.
    pub fn set_shaper(&mut self, shaper: Shaper) {
        self.shaper = shaper;
    }
    /// Forget the history: the input has been 0 for good.
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
    }
    /// The input value in force at `t_s` (0 before the first sample).
    fn input_at(&self, t_s: f64) -> f64 {
        let cap = self.ring.len();
        let mut v = 0.0;
        for i in 0..self.len {
            let (t, x) = self.ring[(self.head + i) % cap];
            if t <= t_s {
                v = x;
            } else {
                break;
            }
        }
        v
    }
    /// The current shaper.
    pub fn shaper(&self) -> &Shaper {
        &self.shaper
    }
    /// `Σ A_i ∫_{now−d_i}^{now} input(u) du`: what the shaped output still has to
    /// deliver from the input already given (its integral from `now_s` on if the input
    /// were 0 from now), in input units × s. For a speed reference: the distance the
    /// reference still travels from inputs already taken, m.
    pub fn pending_integral(&self, now_s: f64) -> f64 {
        let cap = self.ring.len();
        let mut total = 0.0;
        for (amp, delay) in self.shaper.impulses() {
            let from = now_s - delay;
            let mut sum = 0.0;
            for i in 0..self.len {
                let (t, x) = self.ring[(self.head + i) % cap];
                let next = if i + 1 < self.len {
                    self.ring[(self.head + i + 1) % cap].0
                } else {
                    now_s
                };
                let (a, b) = (t.max(from), next.min(now_s));
                if b > a {
                    sum += x * (b - a);
                }
            }
            total += amp * sum;
        }
        total
    }
    /// Record `input` from `now_s` on and return the shaped output at `now_s`.
    /// A non-finite input or a clock going backwards is ignored (the output holds).
    pub fn step(&mut self, now_s: f64, input: f64) -> f64 {
        let cap = self.ring.len();
        let last_t = (self.len > 0).then(|| self.ring[(self.head + self.len - 1) % cap].0);
        if input.is_finite() && now_s.is_finite() && last_t.is_none_or(|t| now_s >= t) {
            if self.len == cap {
                self.head = (self.head + 1) % cap;
                self.len -= 1;
            }
            self.ring[(self.head + self.len) % cap] = (now_s, input);
            self.len += 1;
            // Drop samples no impulse can reach any more (keep the one in force).
            let horizon = now_s - self.shaper.duration_s();
            while self.len > 1 && self.ring[(self.head + 1) % cap].0 <= horizon {
                self.head = (self.head + 1) % cap;
                self.len -= 1;
            }
        }
        let t = last_t.map_or(now_s, |l| if now_s.is_finite() { now_s.max(l) } else { l });
        self.shaper.apply(t, |u| self.input_at(u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::sway::SwayModel;

    /// Residual amplitude after a shaped speed step on an ideal pendulum.
    fn residual_after_step(s: &Shaper, rope: f64, period_error: f64) -> f64 {
        let mut m = SwayModel::default();
        let dt = 0.001;
        let mut last = 0.0;
        let mut t = 0.0;
        let l = rope * period_error * period_error;
        while t < s.duration_s() + 1.0 {
            let v = s.apply(t, |u| if u >= 0.0 { 1.0 } else { 0.0 });
            m.step((v - last) / dt, dt, l);
            last = v;
            t += dt;
        }
        m.amplitude_rad(l).to_degrees()
    }

    #[test]
    fn shaped_step_leaves_no_sway_and_zvd_is_robust() {
        let zv = Shaper::for_rope(ShaperKind::Zv, 4.0).unwrap();
        let zvd = Shaper::for_rope(ShaperKind::Zvd, 4.0).unwrap();
        // A 1 m/s step: amplitude Δv·ω/g.
        let unshaped =
            ((crate::planner::G_MPS2 / 4.0).sqrt() / crate::planner::G_MPS2).to_degrees();
        assert!(residual_after_step(&zv, 4.0, 1.0) < 0.01 * unshaped);
        assert!(residual_after_step(&zvd, 4.0, 1.0) < 0.01 * unshaped);
        // 10 % period error: ZVD keeps the residual far below ZV's.
        let zv_err = residual_after_step(&zv, 4.0, 1.1);
        let zvd_err = residual_after_step(&zvd, 4.0, 1.1);
        assert!(zvd_err < 0.3 * zv_err, "zv {zv_err} zvd {zvd_err}");
        assert!((zv.duration_s() - 0.5 * sway_period_s(4.0)).abs() < 1e-12);
        assert!(Shaper::new(ShaperKind::Zv, f64::NAN).is_none());
        assert!(Shaper::for_rope(ShaperKind::Zv, 0.0).is_none());
    }

    #[test]
    fn streaming_matches_analytic_and_never_exceeds_input() {
        let zv = Shaper::for_rope(ShaperKind::Zv, 2.0).unwrap();
        let mut s = StreamingShaper::new(zv, sway_period_s(2.0), 0.01).unwrap();
        let input = |t: f64| if (0.5..3.0).contains(&t) { 0.8 } else { 0.0 };
        for k in 0..600 {
            let t = k as f64 * 0.01;
            let out = s.step(t, input(t));
            let want = zv.apply(t, |u| input((u / 0.01 + 1e-9).floor() * 0.01));
            assert!((out - want).abs() < 1e-9, "t {t}: {out} vs {want}");
            assert!((0.0..=0.8).contains(&out));
        }
        assert_eq!(s.step(f64::NAN, f64::NAN), 0.0);
    }
}
