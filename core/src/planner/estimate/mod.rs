//! Estimation: every fit the planner, the learner and commissioning make from laser
//! samples, as small pure types over numbers.
//!
//! Nothing here knows the planner's state machine (`Stage`, `Planner`): a fit is fed
//! samples and the reference they answer ([`Segment`] values, speeds, rates) and
//! says what they show. The planner decides when to feed which fit; the learner
//! decides what a fit teaches. This module depends on nothing else in the planner,
//! so the profile arithmetic, the learner and the state machine can all use it.
//!
//! | file | what |
//! |---|---|
//! | [`laser_sway`] | [`LaserSway`]: the sway the measured trolley motion gave the load (laser only) |
//! | [`lsq`] | moments of a linear model and the one SPD solve every fit uses (a 2×2 in closed form), with one singularity rule |
//! | [`poly`] | [`Fit`]: line and parabola of position against time (speed, curvature, vertex with its standard error) |
//! | [`sample`] | the fresh-sample rule ([`Fresh`]) and the laser value's stamp and age ([`LaserAge`]) |
//! | [`mod@reference`] | [`Segment`], a constant-acceleration piece of the reference |
//! | [`ramp`] | [`RampFit`]: a ramp's curvature (ratio) and delay ([`DelayFit`]), gated against outliers |
//! | [`ratio`] | [`SpeedRatio`]: measured / commanded speed from cruise, creep and ramp fits; [`RATIO_RANGE`] |
//! | [`segment`] | [`SegmentFit`]: one stage's sums, restarted per stage |
//! | [`creep_slope`], [`ramp_ratio`] | a creep-only or short move's own ratio for its brake |
//! | [`travel`] | [`TravelFit`]: the direct profile's within-move ratio and delay error |
//! | [`braking`] | [`BrakingFit`]: the learned braking-distance model |
//! | [`delay`] | [`DelayFits`]: delay fits fused into the delay in use |
//! | [`settle`] | [`StandstillDetector`]: standstill after the brake |
//! | [`sway_observer`] | [`SwayObserver`]: the pendulum model corrected by a late sway-sensor sample |
//! | [`vertex`] | commissioning's cruise-then-ramp delay test (the daemon's and crane-sim's) |
//! | [`roots`] | [`roots::bisect`] over a monotonic model |

pub mod braking;
pub mod creep_slope;
pub mod delay;
pub mod laser_sway;
pub mod lsq;
pub mod poly;
pub mod ramp;
pub mod ramp_ratio;
pub mod ratio;
pub mod reference;
pub mod roots;
pub mod sample;
pub mod segment;
pub mod settle;
pub mod sway_observer;
pub mod travel;
pub mod vertex;

pub use braking::{BrakeMeasurement, BrakingFit, TableCoast};
pub use creep_slope::CreepSlope;
pub use delay::DelayFits;
pub use laser_sway::{LaserSway, SwayState};
pub use poly::Fit;
pub use ramp::{DelayFit, RampFit};
pub use ramp_ratio::RampRatio;
pub use ratio::{RatioWindow, SpeedRatio, RATIO_RANGE};
pub use reference::Segment;
pub use sample::{Fresh, LaserAge, SeenLaser};
pub use segment::SegmentFit;
pub use settle::{Settle, StandstillDetector};
pub use sway_observer::{SensorParams, SwayObserver, SwaySource, Swing};
pub use travel::TravelFit;

#[cfg(test)]
mod tests {
    /// The module docs' promise: nothing here reaches into the rest of the crate
    /// (the planner's state, the profile, the learner), so nothing can close a
    /// dependency circle through it.
    #[test]
    fn estimate_depends_on_nothing_else_in_the_crate() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/planner/estimate");
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            for (i, line) in text.lines().enumerate() {
                let code = line.trim_start();
                if code.starts_with("//") {
                    continue;
                }
                // Spelled in pieces so that this test does not find itself.
                let needles = [concat!("crate", "::"), concat!("super::", "super")];
                assert!(
                    !needles.iter().any(|n| code.contains(n)),
                    "{}:{}: {line}",
                    path.display(),
                    i + 1
                );
            }
            files += 1;
        }
        assert!(files >= 15, "{files} files in {}", dir.display());
    }
}
