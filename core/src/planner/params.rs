//! The per-axis planner parameters, validated once.
//!
//! [`PlannerSettings`] is what a config file, a tool or a test writes;
//! [`PlannerParams::new`] checks every planner rule on it and is the only way to
//! build a [`PlannerParams`], whose fields are private: a planner can never hold
//! invalid parameters. Config validation reports every broken rule at once from
//! [`PlannerSettings::problems`] and maps each to its own key and message.

use super::{BrakingTable, MotionProfile};

/// Largest drive response delay accepted, s. A real drive answers within a few
/// hundred ms; seconds mean a wrong unit (ms written as s) or a broken drive.
pub const DEAD_TIME_MAX_S: f64 = 2.0;

/// The planner's scalar settings as written, not yet checked (the braking table
/// is a [`BrakingTable`], validated by its own constructor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerSettings {
    /// Cruise speed, m/s: finite, > 0 and > `v_min_mps`.
    pub v_max_mps: f64,
    /// Creep speed, m/s: finite, > 0.
    pub v_min_mps: f64,
    /// Drive response delay compensated at the 2→3 switch, s: in [0, [`DEAD_TIME_MAX_S`]].
    pub dead_time_s: f64,
    /// Rope length at which the braking table was measured, m: finite, > 0.
    pub braking_table_rope_length_m: f64,
    /// Motion profile of every move.
    pub profile: MotionProfile,
    /// The drive's acceleration limit, m/s² (`None`: `v_max/T`): finite and > 0,
    /// and only with [`MotionProfile::Direct`] (the paper's ramps are v_max/T, so
    /// with `Paper` it would be ignored).
    pub a_max_mps2: Option<f64>,
}

/// A planner rule that settings break: names the field, the bound and the value.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlannerParamsError {
    #[error("v_max_mps must be finite and > 0, got {0:?}")]
    VMax(f64),
    #[error("v_min_mps must be finite and > 0, got {0:?}")]
    VMin(f64),
    #[error("v_min_mps must be below v_max_mps ({v_max_mps:?}), got {v_min_mps:?}")]
    VMinNotBelowVMax { v_min_mps: f64, v_max_mps: f64 },
    #[error("dead_time_s must be finite and in [0, {DEAD_TIME_MAX_S}] s, got {0:?}")]
    DeadTime(f64),
    #[error("braking_table_rope_length_m must be finite and > 0, got {0:?}")]
    BrakingTableRopeLength(f64),
    #[error("a_max_mps2 must be finite and > 0, got {0:?}")]
    AMax(f64),
    #[error("a_max_mps2 is used by the direct profile only (the paper's ramps are v_max/T)")]
    AMaxWithoutDirect,
}

fn finite_positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl PlannerSettings {
    /// The embedded default config's axis (the paper's crane, docs/PLC.md): v_max
    /// 1 m/s, v_min 0.1 m/s, dead time 0.15 s, braking table measured at a 4 m
    /// rope, the `paper` profile, no `a_max_mps2`. The start of every other
    /// settings value (`paper_defaults().with_dead_time_s(0.0)…`), so a new field
    /// gets its default in one place.
    pub const fn paper_defaults() -> Self {
        Self {
            v_max_mps: 1.0,
            v_min_mps: 0.1,
            dead_time_s: 0.15,
            braking_table_rope_length_m: 4.0,
            profile: MotionProfile::Paper,
            a_max_mps2: None,
        }
    }
    /// These settings with another cruise speed, m/s (checked by [`Self::problems`]).
    pub const fn with_v_max_mps(self, v_max_mps: f64) -> Self {
        Self { v_max_mps, ..self }
    }
    /// These settings with another creep speed, m/s.
    pub const fn with_v_min_mps(self, v_min_mps: f64) -> Self {
        Self { v_min_mps, ..self }
    }
    /// These settings with another drive response delay, s.
    pub const fn with_dead_time_s(self, dead_time_s: f64) -> Self {
        Self {
            dead_time_s,
            ..self
        }
    }
    /// These settings with the braking table measured at another rope length, m.
    pub const fn with_braking_table_rope_length_m(self, braking_table_rope_length_m: f64) -> Self {
        Self {
            braking_table_rope_length_m,
            ..self
        }
    }
    /// These settings with another motion profile (`a_max_mps2` is kept: with
    /// `Paper` a set one is a problem).
    pub const fn with_profile(self, profile: MotionProfile) -> Self {
        Self { profile, ..self }
    }
    /// These settings with another acceleration limit, m/s² (`None`: `v_max/T`).
    pub const fn with_a_max_mps2(self, a_max_mps2: Option<f64>) -> Self {
        Self { a_max_mps2, ..self }
    }

    /// Every rule these settings break, in field order (empty: valid). The
    /// relation `v_min < v_max` is checked only when both speeds are valid.
    pub fn problems(&self) -> Vec<PlannerParamsError> {
        use PlannerParamsError as E;
        let mut out = Vec::new();
        let (v_max, v_min) = (self.v_max_mps, self.v_min_mps);
        if !finite_positive(v_max) {
            out.push(E::VMax(v_max));
        }
        if !finite_positive(v_min) {
            out.push(E::VMin(v_min));
        }
        if finite_positive(v_max) && finite_positive(v_min) && v_min >= v_max {
            out.push(E::VMinNotBelowVMax {
                v_min_mps: v_min,
                v_max_mps: v_max,
            });
        }
        if !(self.dead_time_s.is_finite() && (0.0..=DEAD_TIME_MAX_S).contains(&self.dead_time_s)) {
            out.push(E::DeadTime(self.dead_time_s));
        }
        if !finite_positive(self.braking_table_rope_length_m) {
            out.push(E::BrakingTableRopeLength(self.braking_table_rope_length_m));
        }
        if let Some(a) = self.a_max_mps2 {
            if !finite_positive(a) {
                out.push(E::AMax(a));
            }
            if self.profile != MotionProfile::Direct {
                out.push(E::AMaxWithoutDirect);
            }
        }
        out
    }
}

/// Validated per-axis planner parameters: built only by [`PlannerParams::new`],
/// so every rule of [`PlannerSettings`] holds.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerParams {
    settings: PlannerSettings,
    braking_table: BrakingTable,
}

impl PlannerParams {
    /// Check every planner rule; the first broken one (in field order) is the error.
    pub fn new(
        settings: PlannerSettings,
        braking_table: BrakingTable,
    ) -> Result<Self, PlannerParamsError> {
        match settings.problems().first() {
            Some(&e) => Err(e),
            None => Ok(Self {
                settings,
                braking_table,
            }),
        }
    }

    /// The settings these parameters were built from (to derive a variant and
    /// validate it again with [`PlannerParams::new`]).
    pub fn settings(&self) -> PlannerSettings {
        self.settings
    }
    /// The same braking table with other settings, validated.
    pub fn with_settings(self, settings: PlannerSettings) -> Result<Self, PlannerParamsError> {
        Self::new(settings, self.braking_table)
    }
    /// The same parameters with another drive delay (e.g. a measured one), validated.
    pub fn with_dead_time_s(self, dead_time_s: f64) -> Result<Self, PlannerParamsError> {
        let settings = self.settings.with_dead_time_s(dead_time_s);
        self.with_settings(settings)
    }
    /// The same parameters with another motion profile, validated (`a_max_mps2`
    /// needs `Direct`).
    pub fn with_profile(self, profile: MotionProfile) -> Result<Self, PlannerParamsError> {
        let settings = self.settings.with_profile(profile);
        self.with_settings(settings)
    }
    /// The same parameters with another braking table (a valid table fits any settings).
    pub fn with_braking_table(self, braking_table: BrakingTable) -> Self {
        Self {
            braking_table,
            ..self
        }
    }

    /// Cruise speed, m/s (> v_min_mps).
    pub fn v_max_mps(&self) -> f64 {
        self.settings.v_max_mps
    }
    /// Creep speed, m/s (> 0).
    pub fn v_min_mps(&self) -> f64 {
        self.settings.v_min_mps
    }
    /// Drive response delay compensated at the 2→3 switch, s (in [0, [`DEAD_TIME_MAX_S`]]).
    pub fn dead_time_s(&self) -> f64 {
        self.settings.dead_time_s
    }
    /// Measured braking distance table (paper Table 1).
    pub fn braking_table(&self) -> &BrakingTable {
        &self.braking_table
    }
    /// Rope length at which the braking table was measured, m (> 0).
    pub fn braking_table_rope_length_m(&self) -> f64 {
        self.settings.braking_table_rope_length_m
    }
    /// Motion profile of every move.
    pub fn profile(&self) -> MotionProfile {
        self.settings.profile
    }
    /// The drive's acceleration limit, m/s² (`None`: `v_max/T`); only with the
    /// `direct` profile, which never exceeds it.
    pub fn a_max_mps2(&self) -> Option<f64> {
        self.settings.a_max_mps2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PlannerParamsError as E;

    /// Valid settings, the start of every case.
    const OK: PlannerSettings = PlannerSettings::paper_defaults();
    fn table() -> BrakingTable {
        BrakingTable::new(vec![(0.1, 0.02)]).unwrap()
    }
    fn new(s: PlannerSettings) -> Result<PlannerParams, PlannerParamsError> {
        PlannerParams::new(s, table())
    }

    #[test]
    fn the_builder_changes_one_field_at_a_time() {
        let d = PlannerSettings::paper_defaults();
        assert!(d.problems().is_empty());
        assert_eq!((d.v_max_mps, d.v_min_mps, d.dead_time_s), (1.0, 0.1, 0.15));
        assert_eq!(d.braking_table_rope_length_m, 4.0);
        assert_eq!((d.profile, d.a_max_mps2), (MotionProfile::Paper, None));
        let s = d
            .with_v_max_mps(2.0)
            .with_v_min_mps(0.2)
            .with_dead_time_s(0.3)
            .with_braking_table_rope_length_m(6.0)
            .with_profile(MotionProfile::Direct)
            .with_a_max_mps2(Some(0.5));
        assert_eq!((s.v_max_mps, s.v_min_mps, s.dead_time_s), (2.0, 0.2, 0.3));
        assert_eq!(s.braking_table_rope_length_m, 6.0);
        assert_eq!(
            (s.profile, s.a_max_mps2),
            (MotionProfile::Direct, Some(0.5))
        );
        // each setter touches its own field only
        assert_eq!(d.with_dead_time_s(0.3).with_dead_time_s(0.15), d);
    }

    #[test]
    fn valid_settings_are_kept_as_given() {
        let p = new(OK).unwrap();
        assert_eq!(p.settings(), OK);
        assert_eq!(
            (p.v_max_mps(), p.v_min_mps(), p.dead_time_s()),
            (1.0, 0.1, 0.15)
        );
        assert_eq!(p.braking_table_rope_length_m(), 4.0);
        assert_eq!((p.profile(), p.a_max_mps2()), (MotionProfile::Paper, None));
        assert_eq!(p.braking_table(), &table());
    }

    #[test]
    fn speeds_must_be_finite_positive_and_ordered() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = new(OK.with_v_max_mps(bad));
            assert_eq!(e.map_err(|e| e.to_string()), Err(E::VMax(bad).to_string()));
            let e = new(OK.with_v_min_mps(bad));
            assert_eq!(e.map_err(|e| e.to_string()), Err(E::VMin(bad).to_string()));
        }
        let equal = OK.with_v_min_mps(1.0);
        let rule = E::VMinNotBelowVMax {
            v_min_mps: 1.0,
            v_max_mps: 1.0,
        };
        assert_eq!(new(equal), Err(rule));
        assert!(rule.to_string().contains("below v_max_mps (1.0)"), "{rule}");
        // just below is fine; a bad v_max hides the relation (it names the cause)
        assert!(new(OK.with_v_min_mps(0.999_999)).is_ok());
        let s = OK.with_v_max_mps(-1.0).with_v_min_mps(0.5);
        assert_eq!(s.problems(), vec![E::VMax(-1.0)]);
    }

    #[test]
    fn dead_time_is_in_zero_to_two_seconds() {
        for good in [0.0, 1e-9, 0.15, DEAD_TIME_MAX_S] {
            let p = new(OK.with_dead_time_s(good));
            assert_eq!(p.map(|p| p.dead_time_s()), Ok(good));
        }
        for bad in [-1e-9, -0.1, 2.000_001, 2.5, f64::INFINITY] {
            let e = new(OK.with_dead_time_s(bad));
            assert_eq!(e, Err(E::DeadTime(bad)));
        }
        let nan = new(OK.with_dead_time_s(f64::NAN));
        assert!(matches!(nan, Err(E::DeadTime(v)) if v.is_nan()));
        assert!(E::DeadTime(3.0).to_string().contains("[0, 2] s, got 3.0"));
    }

    #[test]
    fn braking_table_rope_length_must_be_finite_positive() {
        for bad in [0.0, -4.0, f64::INFINITY] {
            let e = new(OK.with_braking_table_rope_length_m(bad));
            assert_eq!(e, Err(E::BrakingTableRopeLength(bad)));
        }
        assert!(new(OK.with_braking_table_rope_length_m(1e-3)).is_ok());
    }

    #[test]
    fn a_max_is_finite_positive_and_direct_only() {
        let direct = |a| OK.with_profile(MotionProfile::Direct).with_a_max_mps2(a);
        assert_eq!(new(direct(Some(0.4))).unwrap().a_max_mps2(), Some(0.4));
        assert!(new(direct(None)).is_ok());
        for bad in [0.0, -0.4, f64::INFINITY] {
            assert_eq!(new(direct(Some(bad))), Err(E::AMax(bad)));
        }
        let paper = OK.with_a_max_mps2(Some(0.4));
        assert_eq!(new(paper), Err(E::AMaxWithoutDirect));
        // both rules at once are both reported
        let both = OK.with_a_max_mps2(Some(-1.0));
        assert_eq!(both.problems(), vec![E::AMax(-1.0), E::AMaxWithoutDirect]);
    }

    #[test]
    fn every_broken_rule_is_listed_and_new_returns_the_first() {
        let s = OK
            .with_v_max_mps(0.5)
            .with_v_min_mps(0.8)
            .with_dead_time_s(3.0)
            .with_braking_table_rope_length_m(0.0)
            .with_a_max_mps2(Some(0.4));
        let all = s.problems();
        assert_eq!(
            all,
            vec![
                E::VMinNotBelowVMax {
                    v_min_mps: 0.8,
                    v_max_mps: 0.5
                },
                E::DeadTime(3.0),
                E::BrakingTableRopeLength(0.0),
                E::AMaxWithoutDirect,
            ]
        );
        assert_eq!(new(s), Err(all[0]));
        assert!(OK.problems().is_empty());
    }

    #[test]
    fn with_methods_validate_again() {
        let p = new(OK).unwrap();
        assert_eq!(
            p.clone().with_dead_time_s(0.3).map(|p| p.dead_time_s()),
            Ok(0.3)
        );
        assert_eq!(p.clone().with_dead_time_s(-0.1), Err(E::DeadTime(-0.1)));
        let other = BrakingTable::new(vec![(0.2, 0.05)]).unwrap();
        let q = p.with_braking_table(other.clone());
        assert_eq!(q.braking_table(), &other);
        assert_eq!(q.settings(), OK);
        let direct = OK
            .with_profile(MotionProfile::Direct)
            .with_a_max_mps2(Some(0.3));
        let d = q.clone().with_settings(direct).unwrap();
        assert_eq!((d.settings(), d.braking_table()), (direct, &other));
        assert_eq!(
            d.clone().with_profile(MotionProfile::Paper),
            Err(E::AMaxWithoutDirect)
        );
        let paper = direct
            .with_profile(MotionProfile::Paper)
            .with_a_max_mps2(None);
        let p = q.clone().with_profile(MotionProfile::Direct).unwrap();
        assert_eq!(p.profile(), MotionProfile::Direct);
        assert_eq!(
            p.with_profile(MotionProfile::Paper).unwrap().settings(),
            paper
        );
        let bad = OK.with_v_max_mps(0.0);
        assert_eq!(q.with_settings(bad), Err(E::VMax(0.0)));
    }
}
