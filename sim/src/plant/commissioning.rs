//! Commissioning: what an engineer measures on the real crane to configure the planner,
//! run here against the simulated plant (and by tests, to configure a planner that
//! matches a plant).
//!
//! Every measurement is averaged over [`COMMISSIONING_RUNS`] runs with consecutive seeds,
//! as one would repeat a test on the crane, and uses only the laser.

use super::{pendulum, Plant, PlantError, PlantParams};
use crane_core::planner::estimate::vertex::{deviation_vertex_s, fit_line};

/// Repetitions averaged per measurement.
pub const COMMISSIONING_RUNS: u64 = 5;
/// Control cycle used to issue the braking ramp (the PLC / daemon cycle), s.
pub const COMMISSIONING_CYCLE_S: f64 = 0.01;
/// Step used for the delay test (a multiple of the 2 ms laser period), s.
const DELAY_TEST_STEP_S: f64 = 0.002;
/// Longest simulated time one commissioning run may take, s.
const RUN_LIMIT_S: f64 = 120.0;

fn plant_for_run(params: &PlantParams, run: u64, rope_length_m: f64) -> Result<Plant, PlantError> {
    let mut p = params.clone();
    p.seed = params
        .seed
        .wrapping_add(run.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    p.rope_length_m = rope_length_m;
    Plant::new(p)
}

/// Mean of the laser over `duration_s` (sampled every laser period) with the reference held.
fn laser_mean_m(plant: &mut Plant, speed_ref_mps: f64, duration_s: f64) -> f64 {
    let period_s = 1.0 / plant.params().laser_rate_hz;
    let n = (duration_s / period_s).ceil().max(1.0) as usize;
    let mut sum = 0.0;
    for _ in 0..n {
        plant.step(period_s, speed_ref_mps);
        sum += plant.laser_position_m();
    }
    sum / n as f64
}

/// Braking distance table (paper Table 1) of this plant at `rope_length_m`.
///
/// For each braking speed `v_b` (sign ignored): ramp up with the planner's acceleration
/// `a0 = v_max / t1(l)`, hold `v_b` until steady, then issue the paper's brake ramp
/// `v_b → 0` at `a0` once per control cycle and measure the laser distance from the brake
/// start (one laser reading, as the planner sees it) to standstill (averaged laser after
/// the brake holds). Returns `(v_b, d_b)` in the order given.
pub fn measure_braking_table(
    params: &PlantParams,
    speeds_mps: &[f64],
    rope_length_m: f64,
    v_max_mps: f64,
) -> Result<Vec<(f64, f64)>, PlantError> {
    params.validate()?;
    positive("rope_length_m", rope_length_m)?;
    positive("v_max_mps", v_max_mps)?;
    let a0_mps2 = v_max_mps / pendulum::period_s(rope_length_m);
    speeds_mps
        .iter()
        .map(|&v| {
            Ok((
                v.abs(),
                measure_braking_m(params, v, a0_mps2, rope_length_m)?,
            ))
        })
        .collect()
}

/// Braking distance of this plant from `v_b_mps` (sign ignored) with the reference
/// ramped down at `decel_mps2` once per control cycle, at `rope_length_m`, m: ramp up
/// at the same rate, hold `v_b` until steady, brake, and measure the laser from the
/// brake start (one reading, as the planner sees it) to standstill (averaged laser
/// after the brake holds); the mean over [`COMMISSIONING_RUNS`] seeds.
pub fn measure_braking_m(
    params: &PlantParams,
    v_b_mps: f64,
    decel_mps2: f64,
    rope_length_m: f64,
) -> Result<f64, PlantError> {
    params.validate()?;
    let v_b = v_b_mps.abs();
    if !v_b.is_finite() || v_b == 0.0 {
        return Err(PlantError::InvalidParam {
            name: "speeds_mps",
            why: "braking speeds must be finite and non-zero",
        });
    }
    positive("decel_mps2", decel_mps2)?;
    let mut sum_m = 0.0;
    for run in 0..COMMISSIONING_RUNS {
        let mut plant = plant_for_run(params, run, rope_length_m)?;
        let dt = COMMISSIONING_CYCLE_S;
        // Ramp up, then hold until the drive and the sway have settled enough.
        let mut t = 0.0;
        let t_ramp = v_b / decel_mps2;
        let hold_s = t_ramp + 2.0 * pendulum::period_s(rope_length_m) + 1.0;
        while t < hold_s {
            plant.step(dt, (decel_mps2 * t).min(v_b));
            t += dt;
        }
        sum_m += brake_to_standstill_m(&mut plant, v_b, decel_mps2);
    }
    Ok(sum_m / COMMISSIONING_RUNS as f64)
}

/// Brake `plant` from the reference `v_b_mps` down at `decel_mps2` (one step per
/// [`COMMISSIONING_CYCLE_S`] cycle) and return the laser distance from the brake
/// start (one reading) to standstill (averaged laser after the brake holds), m.
pub fn brake_to_standstill_m(plant: &mut Plant, v_b_mps: f64, decel_mps2: f64) -> f64 {
    let dt = COMMISSIONING_CYCLE_S;
    let start_m = plant.laser_position_m();
    let mut k = 0u32;
    loop {
        let r = (v_b_mps - decel_mps2 * f64::from(k) * dt).max(0.0);
        plant.step(dt, r);
        k += 1;
        if (r == 0.0 && plant.brake_held()) || plant.time_s() > RUN_LIMIT_S {
            break;
        }
    }
    laser_mean_m(plant, 0.0, 0.2) - start_m
}

/// `Ok` for a finite, positive `value`, else the error naming it.
fn positive(name: &'static str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PlantError::InvalidParam {
            name,
            why: "must be finite and > 0",
        })
    }
}

/// A braking table and drive delay measured on the plant, as the controller sees them
/// through a PLC exchanging every `plc_cycle_s`. The link adds one PLC cycle between
/// the controller's reference and the laser value that answers it: the value the
/// controller reads is up to one cycle old, and the reference it answers with waits
/// for the rest of that cycle until the PLC takes it, whatever the phase between the
/// two cycles. So: the delay plus one cycle, each `d_b` plus `v_b`·cycle (the brake
/// command reaches the drive that much later than the reading it was decided on).
pub fn through_plc_link(
    table: &[(f64, f64)],
    dead_time_s: f64,
    plc_cycle_s: f64,
) -> (Vec<(f64, f64)>, f64) {
    let table = table
        .iter()
        .map(|&(v, d)| (v, d + v.abs() * plc_cycle_s))
        .collect();
    (table, dead_time_s + plc_cycle_s)
}

/// Equivalent drive delay for ramp references, s: what the planner must compensate.
///
/// Test: cruise steadily at 0.2 m/s, then ramp the reference up at 0.25 m/s² for 1.6 s.
/// The laser's deviation from the extrapolated cruise line is, once the lag has settled,
/// a parabola `c (t − t0 − D)² + K` whose vertex is the delay `D` (dead time plus the lag
/// time constant; slip and the constant K do not move the vertex). A least-squares
/// parabola over the part of the deviation well above the laser noise gives `D`.
/// With no lag this is the pure dead time. The fits are the core's
/// ([`crane_core::planner::estimate::vertex`]), the same the daemon's guided commissioning uses.
pub fn measure_dead_time(params: &PlantParams) -> Result<f64, PlantError> {
    params.validate()?;
    const V1_MPS: f64 = 0.2;
    const A_MPS2: f64 = 0.25;
    const RAMP_S: f64 = 1.6;
    let dt = DELAY_TEST_STEP_S;
    let mut sum_s = 0.0;
    for run in 0..COMMISSIONING_RUNS {
        let mut plant = plant_for_run(params, run, params.rope_length_m)?;
        // Ramp to V1 and cruise until steady (sway does not affect the trolley speed).
        let t0 = V1_MPS / A_MPS2 + params.dead_time_s + 10.0 * params.lag_time_constant_s + 3.0;
        let mut cruise = Vec::new();
        while plant.time_s() < t0 - 1e-9 {
            let mid = plant.time_s() + 0.5 * dt;
            plant.step(dt, (A_MPS2 * mid).min(V1_MPS));
            if plant.time_s() > t0 - 2.0 {
                cruise.push((plant.time_s() - t0, plant.laser_position_m()));
            }
        }
        let (c0, c1) = fit_line(&cruise);
        let t_end = RAMP_S + params.dead_time_s;
        let mut dev = Vec::new();
        while plant.time_s() < t0 + t_end {
            let mid = plant.time_s() + 0.5 * dt - t0;
            plant.step(dt, V1_MPS + A_MPS2 * mid.clamp(0.0, RAMP_S));
            let t = plant.time_s() - t0;
            dev.push((t, plant.laser_position_m() - (c0 + c1 * t)));
        }
        // Fit only where the deviation is well established (lag transient decayed),
        // relative to the deviation at the end of the test (after the ramp).
        let peak = dev.last().map_or(0.0, |d| d.1);
        sum_s += deviation_vertex_s(&dev, peak, RAMP_S).unwrap_or(0.0);
    }
    Ok((sum_s / COMMISSIONING_RUNS as f64).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_time_of_a_pure_delay_drive() {
        let p = PlantParams {
            lag_time_constant_s: 0.0,
            ..PlantParams::default()
        };
        let d = measure_dead_time(&p).expect("measure");
        assert!((d - 0.15).abs() < 0.006, "measured {d}");
    }

    #[test]
    fn dead_time_with_lag_is_dead_time_plus_lag() {
        let p = PlantParams::default();
        let d = measure_dead_time(&p).expect("measure");
        let want = p.dead_time_s + p.lag_time_constant_s;
        assert!((d - want).abs() < 0.01, "measured {d}, want {want}");
        let p2 = PlantParams {
            dead_time_s: 0.1,
            ..p
        };
        let d2 = measure_dead_time(&p2).expect("measure");
        assert!((d - d2 - 0.05).abs() < 0.01, "{d} vs {d2}");
    }

    #[test]
    fn braking_table_is_monotonic_and_plausible() {
        let p = PlantParams::default();
        let speeds = [0.08, 0.1, 0.12, 0.15];
        let t = measure_braking_table(&p, &speeds, 4.0, 1.0).expect("measure");
        assert_eq!(t.len(), 4);
        for w in t.windows(2) {
            assert!(w[1].1 > w[0].1, "not monotonic: {t:?}");
        }
        // Ideal ramp distance v²/(2 a0) plus roughly v × delay, plus < 2 mm slide.
        let a0 = 1.0 / pendulum::period_s(4.0);
        for &(v, d) in &t {
            let ideal = v * v / (2.0 * a0);
            assert!(d > ideal && d < ideal + v * 0.4 + 0.003, "{v}: {d}");
        }
    }

    #[test]
    fn braking_table_of_ideal_plant_is_the_ramp_distance() {
        let p = PlantParams::ideal(4.0);
        let t = measure_braking_table(&p, &[0.1], 4.0, 1.0).expect("measure");
        let a0 = 1.0 / pendulum::period_s(4.0);
        let ideal = 0.1 * 0.1 / (2.0 * a0);
        // The 10 ms staircase adds half a cycle of speed: 0.1 × 0.005 m.
        assert!((t[0].1 - ideal).abs() < 0.001, "{t:?} vs {ideal}");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let p = PlantParams::default();
        assert!(measure_braking_table(&p, &[0.0], 4.0, 1.0).is_err());
        assert!(measure_braking_table(&p, &[0.1], -1.0, 1.0).is_err());
        assert!(measure_braking_table(&p, &[0.1], 4.0, f64::NAN).is_err());
    }
}
