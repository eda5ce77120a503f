//! Profile arithmetic of the five-stage method (paper eq. 4–11) and the choice of
//! profile for a given move.
//!
//! Kept separate from the online state machine so the paper's numbers can be
//! checked directly and the baselines can share the ramp segments.

pub use super::estimate::Segment;
use super::estimate::{roots::bisect, BrakingFit};
use super::{BrakingTable, PlannerParams, G_MPS2};

/// One sway period `t1 = 2π·sqrt(l/g)`, s.
pub fn sway_period_s(rope_length_m: f64) -> f64 {
    2.0 * std::f64::consts::PI * (rope_length_m / G_MPS2).sqrt()
}

/// The steepest ramp the planner itself uses on an axis at this rope length,
/// m/s²: v_max / sway period, or the drive's `a_max` (direct) when larger. A
/// fault ramp is never gentler (`fault_decel_mps2`, `crate::control::stopping`).
pub fn steepest_ramp_mps2(v_max_mps: f64, a_max_mps2: Option<f64>, rope_length_m: f64) -> f64 {
    let ramp = v_max_mps / sway_period_s(rope_length_m);
    a_max_mps2.map_or(ramp, |a| a.max(ramp))
}

/// Distance an axis runs once a ramp to 0 at `decel_mps2` is commanded at
/// `speed_mps`, m: the drive delay at the speed it has, then the ramp.
pub fn stopping_distance_m(speed_mps: f64, delay_s: f64, decel_mps2: f64) -> f64 {
    let v = speed_mps.abs();
    v * delay_s.max(0.0) + v * v / (2.0 * decel_mps2)
}

/// Stage 3 and 5 numbers for a deceleration `a` from `v_c` via `v_min` (paper eq. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageNumbers {
    /// Stage 3 duration `(v_c − v_min)/a`, s.
    pub t3_s: f64,
    /// Stage 3 distance `v_min·t3 + a·t3²/2`, m.
    pub s3_m: f64,
    /// Stage 5 duration `v_min/a`, s.
    pub t5_s: f64,
}

/// Stage 3/5 numbers from (cruise speed, creep speed, deceleration).
pub fn stage_numbers(v_c_mps: f64, v_min_mps: f64, a_mps2: f64) -> StageNumbers {
    let t3_s = ((v_c_mps - v_min_mps) / a_mps2).max(0.0);
    StageNumbers {
        t3_s,
        s3_m: v_min_mps * t3_s + 0.5 * a_mps2 * t3_s * t3_s,
        t5_s: v_min_mps / a_mps2,
    }
}

/// Braking distance at another deceleration than the table's (another rope length or
/// a lower cruise speed): the table's coasting part (delay, lag, brake slide) is kept
/// and only the ramp part `v²/2a` is exchanged:
/// `d_b(v, a) = table(v) − v²/(2·a_table) + v²/(2·a)`, clamped at ≥ 0.
///
/// Once the crane has taught a braking measurement, the learned model
/// ([`BrakingFit`], `k·v²/(2a) + v·(τ_b + γ_b·a) + s_b`) replaces the table everywhere.
///
/// Both predict a brake from steady speed (the creep); a brake commanded at the end
/// of an up-ramp (the short profile's peak) travels [`ramp_in_m`] less.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakingModel {
    pub table: BrakingTable,
    /// Deceleration at which the table was measured, `v_max / t1(l_table)`.
    pub a_table_mps2: f64,
    /// The learned model, when learning is on and the crane has taught one.
    pub learned: Option<BrakingFit>,
}

impl BrakingModel {
    pub fn from_params(p: &PlannerParams) -> Self {
        Self {
            table: p.braking_table().clone(),
            a_table_mps2: p.v_max_mps() / sway_period_s(p.braking_table_rope_length_m()),
            learned: None,
        }
    }

    /// Predicted distance from the brake command at `v_mps` with ramp `a_mps2`.
    pub fn distance_m(&self, v_mps: f64, a_mps2: f64) -> f64 {
        if let Some(fit) = &self.learned {
            return fit.distance_m(v_mps, a_mps2, 1.0);
        }
        let v2 = v_mps * v_mps;
        let d = self.table_coast_m(v_mps) + v2 / (2.0 * a_mps2);
        if d.is_finite() {
            d.max(0.0)
        } else {
            0.0
        }
    }

    /// The configured table's part beyond the ramp (delay, lag, brake slide):
    /// `table(v) − v²/(2·a_table)`. Below the first table point it scales with v (a
    /// delay travels v·τ), which extrapolates better than the table's end segment.
    pub fn table_coast_m(&self, v_mps: f64) -> f64 {
        let v = v_mps.abs();
        let part = |v: f64| self.table.distance_m(v) - v * v / (2.0 * self.a_table_mps2);
        match self.table.points().first() {
            Some(&(v0, _)) if v < v0 => part(v0) * v / v0,
            _ => part(v),
        }
    }

    /// [`Self::distance_m`] on a drive running at `ratio` × its reference (slip): the
    /// table already holds the ratio for its own ramp, the exchanged ramp part scales.
    pub fn distance_with_ratio_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        match &self.learned {
            Some(fit) => fit.distance_m(v_mps, a_mps2, ratio),
            None => self.table_distance_with_ratio_m(v_mps, a_mps2, ratio),
        }
    }

    /// [`Self::distance_with_ratio_m`] of the configured table (ignoring what was learned).
    pub fn table_distance_with_ratio_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        let v2 = v_mps * v_mps;
        let d = self.table_coast_m(v_mps)
            + v2 / (2.0 * self.a_table_mps2)
            + ratio * (v2 / (2.0 * a_mps2) - v2 / (2.0 * self.a_table_mps2));
        if d.is_finite() {
            d.max(0.0)
        } else {
            0.0
        }
    }

    /// Deceleration whose predicted distance from `v_mps` equals `distance_m` at speed
    /// ratio `ratio` (the inverse of [`Self::distance_with_ratio_m`]); `None` when no
    /// positive one exists.
    pub fn decel_for_distance(&self, v_mps: f64, distance_m: f64, ratio: f64) -> Option<f64> {
        let v2 = v_mps * v_mps;
        if let Some(fit) = &self.learned {
            // The coast depends on `a` only through γ_b·a·v (a few mm at most): a
            // fixed-point iteration from the table's ramp converges in a few steps.
            let mut a = self.a_table_mps2;
            for _ in 0..4 {
                let ramp_m = (distance_m - fit.coast_m(v_mps, a)) / ratio;
                a = v2 / (2.0 * ramp_m);
                if !(ramp_m > 0.0 && a.is_finite() && a > 0.0) {
                    return None;
                }
            }
            return Some(a);
        }
        let table_ramp = v2 / (2.0 * self.a_table_mps2);
        let ramp_m = (distance_m - self.table_coast_m(v_mps) - table_ramp) / ratio + table_ramp;
        let a = v2 / (2.0 * ramp_m);
        (ramp_m > 0.0 && a.is_finite() && a > 0.0).then_some(a)
    }
}

/// Which stage sequence a move uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileKind {
    /// 1 → 2 → 3 → 4 → 5 with cruise `v_c ∈ (v_min, v_max]` (paper).
    Full,
    /// 1 → 4 → 5 with `v_c = v_min`: stage 1 and 5 are full circles on their own, so
    /// the creep may be any length.
    CreepOnly,
    /// 1 → 5 with a peak `< v_min`: accelerate over t1, brake over about t1 (no
    /// constant-speed stage at all).
    Short,
}

/// Everything decided at move start (diagnostics expose it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub kind: ProfileKind,
    /// +1 or −1: the sign of target − start position.
    pub direction: f64,
    pub start_position_m: f64,
    pub target_m: f64,
    /// |target − start|, m.
    pub distance_m: f64,
    pub rope_length_m: f64,
    /// One sway period, s.
    pub t1_s: f64,
    /// Acceleration of stages 1, 3 and 5: `v_c / t1`, m/s².
    pub accel_mps2: f64,
    /// Cruise speed (the peak for `Short`), m/s.
    pub cruise_mps: f64,
    pub v_min_mps: f64,
    pub t3_s: f64,
    /// Stage 2→3 switch: remaining ≤ s3 + s4 + s5 + (v_c − v_min)·τ, m.
    pub switch_distance_m: f64,
    /// Stage 4→5 switch (`Short`: predicted brake distance from the peak), m.
    pub brake_distance_m: f64,
}

impl Plan {
    /// Stage 3 + stage 4 distances `s3 + v_min·t1` of a full profile, m (the part of
    /// the 2→3 threshold before the delay compensation and the brake distance).
    pub fn decel_and_creep_m(&self) -> f64 {
        stage_numbers(self.cruise_mps, self.v_min_mps, self.accel_mps2).s3_m
            + self.v_min_mps * self.t1_s
    }
}

/// Distance of the profile with cruise `v` and no cruise time (dead time ignored,
/// which only leaves a little cruise on a delayed drive).
fn full_distance_m(p: &PlannerParams, brake: &BrakingModel, t1_s: f64, v: f64) -> f64 {
    let a = v / t1_s;
    let n = stage_numbers(v, p.v_min_mps(), a);
    0.5 * v * t1_s + n.s3_m + p.v_min_mps() * t1_s + brake.distance_m(p.v_min_mps(), a)
}

/// Distance of the short profile with peak `v`: stage 1 (measured lagging by
/// `v·τ − a·τ²/2`) plus the predicted brake distance, which starts off the up-ramp.
fn short_distance_m(delay_s: f64, brake: &BrakingModel, t1_s: f64, v: f64) -> f64 {
    let a = v / t1_s;
    let tau = delay_s.min(t1_s);
    0.5 * v * t1_s - v * tau + 0.5 * a * tau * tau + brake.distance_m(v, a) - ramp_in_m(1.0, a, tau)
}

/// How much less a brake travels when it is commanded at the end of an up-ramp of
/// rate `a_in_mps2` than from steady speed, on a drive of effective delay `delay_s`
/// running at `ratio` × its reference: `ratio·a_in·τ²/2`, m. During the delay the
/// trolley still follows the up-ramp, on average `a_in·τ/2` below the peak (a
/// down-ramp, `a_in` < 0, makes it travel more).
/// (A first-order lag τ_l adds `a_in·τ_l²/2` more, which the laser's delay fits cannot
/// separate; it is below 0.2 mm for the short profile's ramps.)
pub fn ramp_in_m(ratio: f64, a_in_mps2: f64, delay_s: f64) -> f64 {
    let d = 0.5 * ratio * a_in_mps2 * delay_s * delay_s;
    if d.is_finite() {
        d
    } else {
        0.0
    }
}

/// Choose the profile for a move (inputs already validated: finite, rope > 0), with
/// the configured dead time.
pub fn plan_move(
    p: &PlannerParams,
    brake: &BrakingModel,
    start_position_m: f64,
    target_m: f64,
    rope_length_m: f64,
) -> Plan {
    plan_move_with_delay(
        p,
        brake,
        p.dead_time_s(),
        start_position_m,
        target_m,
        rope_length_m,
    )
}

/// [`plan_move`] with the drive delay `delay_s` in use instead of the configured one
/// (the learned delay, see [`super::learn`]).
pub fn plan_move_with_delay(
    p: &PlannerParams,
    brake: &BrakingModel,
    delay_s: f64,
    start_position_m: f64,
    target_m: f64,
    rope_length_m: f64,
) -> Plan {
    let delta = target_m - start_position_m;
    let distance_m = delta.abs();
    let t1_s = sway_period_s(rope_length_m);
    let v_min = p.v_min_mps();
    let (kind, v_c) = if full_distance_m(p, brake, t1_s, p.v_max_mps()) <= distance_m {
        (ProfileKind::Full, p.v_max_mps())
    } else if full_distance_m(p, brake, t1_s, v_min) <= distance_m {
        let v = bisect(v_min, p.v_max_mps(), distance_m, 60, |v| {
            full_distance_m(p, brake, t1_s, v)
        });
        (ProfileKind::Full, v)
    } else if 0.5 * v_min * t1_s + brake.distance_m(v_min, v_min / t1_s) <= distance_m {
        (ProfileKind::CreepOnly, v_min)
    } else {
        let v = bisect(0.0, v_min, distance_m, 60, |v| {
            short_distance_m(delay_s, brake, t1_s, v)
        });
        (ProfileKind::Short, v.max(1e-6))
    };
    // A cruise indistinguishable from the creep speed is the creep-only profile.
    let kind = if kind == ProfileKind::Full && v_c - v_min < 1e-9 {
        ProfileKind::CreepOnly
    } else {
        kind
    };
    let a = v_c / t1_s;
    let n = stage_numbers(v_c, v_min, a);
    let (brake_distance_m, switch_distance_m) = match kind {
        ProfileKind::Short => {
            let d = brake.distance_m(v_c, a);
            (d, d)
        }
        _ => {
            let s5 = brake.distance_m(v_min, a);
            let comp = (v_c - v_min).max(0.0) * delay_s;
            (s5, n.s3_m + v_min * t1_s + s5 + comp)
        }
    };
    Plan {
        kind,
        direction: if delta < 0.0 { -1.0 } else { 1.0 },
        start_position_m,
        target_m,
        distance_m,
        rope_length_m,
        t1_s,
        accel_mps2: a,
        cruise_mps: v_c,
        v_min_mps: v_min,
        t3_s: n.t3_s,
        switch_distance_m,
        brake_distance_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_params() -> PlannerParams {
        PlannerParams::new(
            crate::planner::PlannerSettings::paper_defaults().with_dead_time_s(0.0),
            BrakingTable::new(vec![
                (0.08, 0.017),
                (0.10, 0.020),
                (0.12, 0.024),
                (0.15, 0.030),
            ])
            .unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn paper_t1_and_a0() {
        let t1 = sway_period_s(4.0);
        assert!((t1 - 4.012).abs() < 0.001, "t1 = {t1}");
        let plan = plan_move(
            &paper_params(),
            &BrakingModel::from_params(&paper_params()),
            0.0,
            8.0,
            4.0,
        );
        assert_eq!(plan.kind, ProfileKind::Full);
        assert_eq!(plan.cruise_mps, 1.0);
        assert!((plan.accel_mps2 - 1.0 / t1).abs() < 1e-12);
        assert!((plan.t3_s - 0.9 * t1).abs() < 1e-9);
    }

    #[test]
    fn paper_stage_numbers_with_a0_quarter() {
        let n = stage_numbers(1.0, 0.1, 0.25);
        assert!((n.t3_s - 3.6).abs() < 1e-12);
        assert!((n.t5_s - 0.4).abs() < 1e-12);
        assert!((n.s3_m - 1.98).abs() < 1e-12);
        // s3 + s4 + s5 with t1 = 4 s and s5 = 0.02 m: deceleration starts 2.4 m out.
        let s = n.s3_m + 0.1 * 4.0 + 0.02;
        assert!((s - 2.4).abs() < 1e-12);
        // The table at v_min is the paper's s5.
        assert!((paper_params().braking_table().distance_m(0.1) - 0.02).abs() < 1e-12);
    }

    #[test]
    fn braking_model_keeps_table_at_table_decel_and_scales_ramp_part() {
        let p = paper_params();
        let m = BrakingModel::from_params(&p);
        assert!((m.distance_m(0.1, m.a_table_mps2) - 0.02).abs() < 1e-12);
        let half = m.distance_m(0.1, 0.5 * m.a_table_mps2);
        let ramp = 0.01 / (2.0 * m.a_table_mps2);
        assert!((half - (0.02 + ramp)).abs() < 1e-12);
        let a = m.decel_for_distance(0.1, half, 1.0).unwrap();
        assert!((m.distance_with_ratio_m(0.1, a, 1.0) - half).abs() < 1e-12);
        let slow = m.distance_with_ratio_m(0.1, a, 0.98);
        assert!((slow - (half - 0.02 * ramp)).abs() < 1e-12);
        assert!((a - 0.5 * m.a_table_mps2).abs() < 1e-9);
    }

    #[test]
    fn dead_time_moves_the_switch_point_earlier() {
        let p = paper_params();
        let m = BrakingModel::from_params(&p);
        let base = plan_move(&p, &m, 0.0, 8.0, 4.0).switch_distance_m;
        let p = p.with_dead_time_s(0.15).unwrap();
        let comp = plan_move(&p, &m, 0.0, 8.0, 4.0).switch_distance_m;
        assert!((comp - base - 0.9 * 0.15).abs() < 1e-12);
    }

    #[test]
    fn short_moves_shrink_the_profile() {
        let p = paper_params();
        let m = BrakingModel::from_params(&p);
        let four = plan_move(&p, &m, 10.0, 6.0, 4.0);
        assert_eq!(four.kind, ProfileKind::Full);
        assert_eq!(four.direction, -1.0);
        assert!(four.cruise_mps > 0.1 && four.cruise_mps < 1.0);
        let total = 0.5 * four.cruise_mps * four.t1_s + four.switch_distance_m;
        assert!((total - 4.0).abs() < 1e-6, "{total}");
        assert_eq!(
            plan_move(&p, &m, 0.0, 0.6, 4.0).kind,
            ProfileKind::CreepOnly
        );
        let tiny = plan_move(&p, &m, 0.0, 0.1, 4.0);
        assert_eq!(tiny.kind, ProfileKind::Short);
        assert!(tiny.cruise_mps < 0.1);
    }

    #[test]
    fn segment_ramps_and_holds() {
        let s = Segment::ramp(1.0, 0.5, -0.25, 2.0);
        assert_eq!(s.speed_at(0.0), 0.5);
        assert!((s.speed_at(2.0) - 0.25).abs() < 1e-12);
        assert_eq!(s.speed_at(5.0), 0.0);
        assert!(s.is_done(3.0) && !s.is_done(2.9));
        assert_eq!(Segment::constant(0.0, 0.1).speed_at(1e9), 0.1);
    }
}
