//! The `direct` profile's move as a value: the base trapezoid, the ZV-shaped reference
//! in profile time, its final descent, how it is being stopped, and the move's state
//! (profile clock, warp, brake point, the within-move travel fit). Pure; the planner's
//! steps that drive it (`online::direct`) decide when it advances and warps.

use super::direct_dip::Dip;
use crate::planner::estimate::{Fit, Fresh, LaserSway, TravelFit};
use crate::planner::shaper::Shaper;

#[path = "direct_rope.rs"]
mod rope;

/// Largest relative speed-up of the deceleration's clock (ε₊; the accelerations
/// grow by as much, so an `a_max` is planned with this headroom).
pub const WARP_MAX: f64 = 0.01;
/// Sway the warp may add at most, rad (0.2°): the slow-down bound ε₋ is chosen from
/// it and the move's peak speed, `ε₋/(1 − ε₋) = budget·g/(π·v_peak)`, within
/// [`WARP_MAX`, `WARP_DOWN_MAX`].
pub const WARP_SWAY_BUDGET_RAD: f64 = 0.2 * std::f64::consts::PI / 180.0;
/// Largest relative slow-down of the deceleration's clock.
pub const WARP_DOWN_MAX: f64 = 0.05;
/// Time constant of the warp target filter (laser noise), s.
pub(super) const WARP_FILTER_S: f64 = 0.3;
/// The warp moves by at most `WARP_MAX` per this long, s.
pub(super) const WARP_SLEW_S: f64 = 0.5;
/// Warp corrections stop this long (profile time) before the brake point, s.
pub(super) const WARP_HOLD_S: f64 = 0.3;

/// The unshaped reference: up at `a_b` to `v_cap`, and from `decel_at_s` down at `a_b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Base {
    pub(super) a_b: f64,
    pub(super) v_cap: f64,
    pub(super) decel_at_s: Option<f64>,
}

impl Base {
    pub(super) fn t_up_s(&self) -> f64 {
        self.v_cap / self.a_b
    }
    pub(super) fn speed_at_decel(&self, ud: f64) -> f64 {
        (self.a_b * ud.max(0.0)).min(self.v_cap)
    }
    pub(super) fn area_up(&self, u: f64) -> f64 {
        let (u, t_up) = (u.max(0.0), self.t_up_s());
        if u <= t_up {
            0.5 * self.a_b * u * u
        } else {
            self.v_cap * (u - 0.5 * t_up)
        }
    }
    pub(super) fn speed(&self, u: f64) -> f64 {
        if u <= 0.0 {
            return 0.0;
        }
        match self.decel_at_s {
            Some(ud) if u > ud => (self.speed_at_decel(ud) - self.a_b * (u - ud)).max(0.0),
            _ => (self.a_b * u).min(self.v_cap),
        }
    }
    /// `d speed/du` (from the right at a corner).
    pub(super) fn accel(&self, u: f64) -> f64 {
        if u < 0.0 {
            return 0.0;
        }
        match self.decel_at_s {
            Some(ud) if u >= ud && self.speed(u) > 0.0 => -self.a_b,
            Some(ud) if u >= ud => 0.0,
            _ if self.a_b * u < self.v_cap => self.a_b,
            _ => 0.0,
        }
    }
    /// `∫₀ᵘ speed`.
    pub(super) fn area(&self, u: f64) -> f64 {
        match self.decel_at_s {
            Some(ud) if u > ud => {
                let vd = self.speed_at_decel(ud);
                let w = (u - ud).min(vd / self.a_b);
                self.area_up(ud) + vd * w - 0.5 * self.a_b * w * w
            }
            _ => self.area_up(u),
        }
    }
    pub(super) fn end_s(&self) -> f64 {
        self.decel_at_s.map_or(f64::INFINITY, |ud| {
            ud.max(0.0) + self.speed_at_decel(ud) / self.a_b
        })
    }
}

/// The shaped reference in profile time `s` (0 at the move start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ShapedMove {
    pub(super) shaper: Shaper,
    pub(super) base: Base,
    /// Largest acceleration of the shaped reference, m/s².
    pub(super) a_lim_mps2: f64,
    /// A cruise dip that cancels a measured sway ([`super::direct_dip`]).
    pub(super) dip: Option<Dip>,
    /// A short move's trim ([`super::direct_trim`]): the last impulse's copy of the
    /// base starts its deceleration this much later than `base.decel_at_s`, s.
    pub(super) trim_s: f64,
    /// The split of the acceleration that cancels the swing at the start
    /// ([`super::direct_start`]).
    pub(super) start: Option<Dip>,
}

/// Where the final descent (stage 5) starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Brake {
    pub(super) at_s: f64,
    pub(super) v_mps: f64,
    pub(super) decel_mps2: f64,
}

impl ShapedMove {
    /// The base the last impulse shapes: `base` with the trim on its decelerate start.
    pub(super) fn last_base(&self) -> Base {
        let mut b = self.base;
        if self.trim_s != 0.0 {
            b.decel_at_s = b.decel_at_s.map(|ud| (ud + self.trim_s).max(0.0));
        }
        b
    }
    /// `Σ A_i · f(base_i, s − t_i)`: the shaper over `base`, the last impulse over
    /// [`Self::last_base`].
    fn shaped(&self, s: f64, f: impl Fn(&Base, f64) -> f64) -> f64 {
        if self.trim_s == 0.0 {
            return self.shaper.apply(s, |u| f(&self.base, u));
        }
        let last = self.last_base();
        let last_delay_s = self.shaper.duration_s();
        self.shaper
            .impulses()
            .map(|(a, d)| {
                let b = if d == last_delay_s { &last } else { &self.base };
                a * f(b, s - d)
            })
            .sum()
    }
    pub(super) fn speed(&self, s: f64) -> f64 {
        let dip = self.dip.map_or(0.0, |d| d.speed(s)) + self.start.map_or(0.0, |d| d.speed(s));
        (self.shaped(s, Base::speed) - dip).max(0.0)
    }
    pub(super) fn area(&self, s: f64) -> f64 {
        let dip = self.dip.map_or(0.0, |d| d.area(s)) + self.start.map_or(0.0, |d| d.area(s));
        self.shaped(s, Base::area) - dip
    }
    /// The shaped reference's rate, m/s² (profile time).
    pub(super) fn accel(&self, s: f64) -> f64 {
        let dip = self.dip.map_or(0.0, |d| d.accel(s)) + self.start.map_or(0.0, |d| d.accel(s));
        self.shaped(s, Base::accel) - dip
    }
    pub(super) fn end_s(&self) -> f64 {
        let last = self.shaper.duration_s() + self.last_base().end_s();
        if self.trim_s < 0.0 {
            last.max(self.shaper.second_last_delay_s() + self.base.end_s())
        } else {
            last
        }
    }
    /// End of the shaped acceleration when the base reaches `v_cap` (and the start's
    /// split is over).
    pub(super) fn accel_end_s(&self) -> f64 {
        let shaped = self.shaper.duration_s() + self.base.t_up_s();
        self.start.map_or(shaped, |d| shaped.max(d.end_s()))
    }
    pub(super) fn with_decel_at(&self, s: f64) -> Self {
        let mut m = *self;
        m.base.decel_at_s = Some(s.max(0.0));
        m
    }
    /// The final descent below `v_min` (needs the decel start set). From the last
    /// impulse's deceleration on the shaped speed only falls.
    pub(super) fn brake(&self, v_min_mps: f64) -> Brake {
        let ud = self.last_base().decel_at_s.unwrap_or(0.0);
        let desc = self.shaper.duration_s() + ud;
        let decel = self.shaper.last_amplitude() * self.base.a_b;
        let v_desc = self.speed(desc);
        let (at_s, v_mps) = if v_desc <= v_min_mps {
            (desc, v_desc)
        } else if self.shaper.second_last_delay_s() + self.base.end_s() <= desc + 1e-12 {
            // Only the last impulse is still running: a straight line.
            (desc + (v_desc - v_min_mps) / decel, v_min_mps)
        } else {
            let (mut lo, mut hi) = (desc, self.end_s());
            for _ in 0..48 {
                let mid = 0.5 * (lo + hi);
                if self.speed(mid) > v_min_mps {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (hi, v_min_mps)
        };
        // The constant deceleration with the same reference distance (the overlap of
        // two impulses can make the final descent steeper than one impulse's).
        let rest_m = self.area(self.end_s()) - self.area(at_s);
        let equivalent = v_mps * v_mps / (2.0 * rest_m);
        Brake {
            at_s,
            v_mps,
            decel_mps2: if equivalent.is_finite() && equivalent > 0.0 {
                equivalent
            } else {
                decel
            },
        }
    }
}

/// How a direct move is being stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum StopKind {
    /// Running the planned profile (a stop from stage 2 on just deactivates the laser).
    Planned,
    /// From stage 1: hold `v_mps` until `shift_s`, then replay the acceleration so far
    /// negated, one (or more) whole periods after it began: the two cancel in the pendulum.
    Mirror {
        from_s: f64,
        v_mps: f64,
        shift_s: f64,
    },
    /// Just after the start, below [`STOP_RAMP_BELOW_MPS`]: a straight ramp from
    /// `v_mps` at `decel_mps2`, beginning at profile time `from_s`.
    Ramp {
        from_s: f64,
        v_mps: f64,
        decel_mps2: f64,
    },
}

/// A stop while the reference is below this ramps straight to 0, m/s: a velocity
/// pulse this small leaves at most `v·ω/g` of sway (0.09° at rope 1 m), where the
/// shaped deceleration would run on for up to half a period (a PLC that starts and
/// stops every cycle would wait seconds for each stop).
pub(super) const STOP_RAMP_BELOW_MPS: f64 = 0.005;

/// The state of a direct move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DirectMove {
    pub(super) mv: ShapedMove,
    /// Real time at profile time 0, and of the last step.
    pub(super) last_t_s: f64,
    /// Profile time at `last_t_s`.
    pub(super) s: f64,
    pub(super) warp: f64,
    pub(super) warp_target: f64,
    pub(super) brake: Option<Brake>,
    pub(super) stopping: bool,
    pub(super) stop: StopKind,
    /// `predicted − remaining` for "decelerate now" at the last step (stage 1/2).
    pub(super) last_excess_m: Option<f64>,
    /// This move's fit of the drive, and the last move's result.
    pub(super) fit: TravelFit,
    pub(super) prior: Option<(f64, f64)>,
    /// Profile seconds per real second from the live rope (hoisting; 1 on a fixed rope).
    pub(super) phase_rate: f64,
    /// The sway the laser shows (travel along the move from rest at the start; `None`
    /// once the rope moved), its own fresh-sample rule, and the cruise's line of
    /// travel against time (the trolley's smoothed position and speed for it).
    pub(super) laser_sway: Option<LaserSway>,
    pub(super) sway_fresh: Fresh,
    pub(super) cruise_line: Fit,
    /// The cruise dip was decided (planned or found not to fit): once per move.
    pub(super) dip_decided: bool,
}

impl DirectMove {
    /// `mv` about to start at `now_s`: profile time 0, no warp, no fit, no prior, no
    /// laser sway yet (the caller sets what it knows).
    pub(super) fn at_start(mv: ShapedMove, now_s: f64) -> Self {
        Self {
            mv,
            last_t_s: now_s,
            s: 0.0,
            warp: 1.0,
            warp_target: 1.0,
            brake: None,
            stopping: false,
            stop: StopKind::Planned,
            last_excess_m: None,
            fit: TravelFit::default(),
            prior: None,
            phase_rate: 1.0,
            laser_sway: None,
            sway_fresh: Fresh::default(),
            cruise_line: Fit::default(),
            dip_decided: false,
        }
    }

    /// This move's travel fit of the drive: a short move's
    /// ([`TravelFit::short_travel`]) when it is trimmed ([`super::direct_trim`]).
    pub(super) fn travel(&self) -> Option<crate::planner::estimate::travel::Travel> {
        if self.trims() {
            self.fit.short_travel()
        } else {
            self.fit.travel()
        }
    }
    pub(super) fn max_accel_mps2(&self) -> f64 {
        self.mv.a_lim_mps2 * (1.0 + WARP_MAX)
    }
    /// ε₋ for this move (see [`WARP_SWAY_BUDGET_RAD`]), from the base speed at the
    /// decelerate start: the most the shaped speed can change after it.
    pub(super) fn warp_down_max(&self) -> f64 {
        let ud = self.mv.base.decel_at_s.unwrap_or(self.s);
        let peak = self.mv.base.speed_at_decel(ud);
        let x =
            WARP_SWAY_BUDGET_RAD * crate::planner::G_MPS2 / (std::f64::consts::PI * peak.max(1e-3));
        (x / (1.0 + x)).clamp(WARP_MAX, WARP_DOWN_MAX)
    }
    /// Largest acceleration of the planned (unwarped) reference, m/s².
    pub(super) fn accel_mps2(&self) -> f64 {
        self.mv.a_lim_mps2
    }
    pub(super) fn period_s(&self) -> f64 {
        2.0 * self.mv.shaper.duration_s()
    }
    pub(super) fn peak_mps(&self) -> f64 {
        self.mv.base.v_cap
    }
    pub(super) fn speed(&self) -> f64 {
        match self.stop {
            StopKind::Planned => self.mv.speed(self.s),
            StopKind::Mirror {
                from_s,
                v_mps,
                shift_s,
            } => {
                if self.s <= shift_s {
                    v_mps
                } else {
                    (v_mps - self.mv.speed((self.s - shift_s).min(from_s))).max(0.0)
                }
            }
            StopKind::Ramp {
                from_s,
                v_mps,
                decel_mps2,
            } => (v_mps - decel_mps2 * (self.s - from_s).max(0.0)).max(0.0),
        }
    }
    pub(super) fn end_s(&self) -> f64 {
        match self.stop {
            StopKind::Planned => self.mv.end_s(),
            StopKind::Mirror {
                from_s, shift_s, ..
            } => shift_s + from_s,
            StopKind::Ramp {
                from_s,
                v_mps,
                decel_mps2,
            } => from_s + v_mps / decel_mps2,
        }
    }
}
