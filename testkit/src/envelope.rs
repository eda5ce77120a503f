//! The learning envelope of sim/tests/closed_loop.rs: cranes whose configured dead time is
//! wrong, each driven through the same moves with learning on and off, and what
//! counts as a move "worse than today's".

use crane_sim::runner::RunResult;

use crate::closed_loop::{drive, jittered, planner_with_table, run_with};

/// One crane of the envelope: real dead time, lag, slip, and how wrong the configured
/// dead time is (the braking table is commissioned on the crane at 4 m).
#[derive(Debug, Clone, Copy)]
pub struct EnvelopeCrane {
    dead_s: f64,
    lag_s: f64,
    slip: f64,
    config_offset_s: f64,
}

/// Per move: (rope, distance, learning-on result, learning-off result).
pub type EnvelopeRow = (f64, f64, RunResult, RunResult);

/// The same move sequence with learning on and off, on the same plants (seeds).
fn envelope_runs(c: EnvelopeCrane, ropes: &[f64], moves: &[f64], seed: u64) -> Vec<EnvelopeRow> {
    let pp = drive(c.dead_s, c.lag_s, c.slip, seed);
    let configured = (c.dead_s + c.config_offset_s).max(0.0);
    let mut on = planner_with_table(&pp, configured, true);
    let mut off = planner_with_table(&pp, configured, false);
    let mut rows = Vec::new();
    let mut k = 0;
    for &rope in ropes {
        for &d in moves {
            let (from, to) = if k % 2 == 0 {
                (1.0, 1.0 + d)
            } else {
                (1.0 + d, 1.0)
            };
            let s = seed * 1000 + k;
            let r_on = run_with(&mut on, &pp, (from, to), rope, s, &jittered(s));
            let r_off = run_with(&mut off, &pp, (from, to), rope, s, &jittered(s));
            let _ = (on.take_lesson(), off.take_lesson());
            rows.push((rope, d, r_on, r_off));
            k += 1;
        }
    }
    rows
}

/// The envelope grid (dead time 0.10–0.25 s configured ±0.05 s wrong, lag 0–0.1 s,
/// slip 0–3 %), every crane over every rope and move; `sample` keeps every n-th crane.
/// Crane n's plant and moves are seeded from `seed_base + n` (the recorded table: 0).
pub fn envelope(
    sample: usize,
    ropes: &[f64],
    moves: &[f64],
    seed_base: u64,
) -> Vec<(EnvelopeCrane, Vec<EnvelopeRow>)> {
    let mut out = Vec::new();
    let mut i = 0;
    for dead_s in [0.10, 0.175, 0.25] {
        for config_offset_s in [-0.05, 0.05] {
            for lag_s in [0.0, 0.05, 0.1] {
                for slip in [0.0, 0.015, 0.03] {
                    i += 1;
                    if (i - 1) % sample != 0 {
                        continue;
                    }
                    let c = EnvelopeCrane {
                        dead_s,
                        lag_s,
                        slip,
                        config_offset_s,
                    };
                    out.push((c, envelope_runs(c, ropes, moves, seed_base + i as u64)));
                }
            }
        }
    }
    out
}

/// "Worse than today's", numerically: beyond the bar and beyond today's by
/// more than the figure's resolution: the error beyond 5 mm and beyond today's
/// |error| + 1 mm, or the residual sway beyond 0.3° and beyond today's + 0.05°, or
/// not arriving where today's planner arrives.
pub fn worse(on: &RunResult, off: &RunResult) -> bool {
    let e = on.final_error_m.abs();
    let s = on.residual_sway_deg;
    (e > off.final_error_m.abs() + 0.001 && e > 0.005)
        || (s > off.residual_sway_deg + 0.05 && s > 0.3)
        || (!on.arrived && off.arrived)
}

/// Prints the table (markdown) and every worse move; returns (moves worse than
/// today's at ropes ≥ 2 m, at 1 m, mean residual sway at 1 m on, off).
pub fn print_envelope(cases: &[(EnvelopeCrane, Vec<EnvelopeRow>)]) -> (usize, usize, f64, f64) {
    eprintln!("| dead s | config s | lag s | slip % | worst err on / off mm | worst sway ≥ 2 m on / off ° | worst sway 1 m on / off ° | mean err on / off mm | moves | worse |");
    eprintln!("|---|---|---|---|---|---|---|---|---|---|");
    let (mut worse_long, mut worse_short) = (0, 0);
    let (mut sway1_on, mut sway1_off, mut n1) = (0.0f64, 0.0f64, 0.0f64);
    for (c, rows) in cases {
        let max = |f: &dyn Fn(&EnvelopeRow) -> f64| rows.iter().map(f).fold(0.0f64, f64::max);
        let max_sway = |long: bool, on: bool| {
            rows.iter()
                .filter(|r| (r.0 >= 2.0) == long)
                .map(|r| {
                    if on {
                        r.2.residual_sway_deg
                    } else {
                        r.3.residual_sway_deg
                    }
                })
                .fold(0.0f64, f64::max)
        };
        let mean =
            |f: &dyn Fn(&EnvelopeRow) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
        let n_worse = rows.iter().filter(|r| worse(&r.2, &r.3)).count();
        for r in rows {
            if r.0 < 2.0 {
                sway1_on += r.2.residual_sway_deg;
                sway1_off += r.3.residual_sway_deg;
                n1 += 1.0;
            }
            if !worse(&r.2, &r.3) {
                continue;
            }
            if r.0 < 2.0 {
                worse_short += 1;
            } else {
                worse_long += 1;
            }
            eprintln!(
                "  worse: {c:?} rope {} d {}: on {:+.4} m {:.3}° arrived {}, off {:+.4} m {:.3}° arrived {}",
                r.0, r.1, r.2.final_error_m, r.2.residual_sway_deg, r.2.arrived, r.3.final_error_m, r.3.residual_sway_deg, r.3.arrived
            );
        }
        eprintln!(
            "| {:.3} | {:.3} | {:.2} | {:.1} | {:.1} / {:.1} | {:.2} / {:.2} | {:.2} / {:.2} | {:.1} / {:.1} | {} | {} |",
            c.dead_s,
            (c.dead_s + c.config_offset_s).max(0.0),
            c.lag_s,
            100.0 * c.slip,
            1e3 * max(&|r| r.2.final_error_m.abs()),
            1e3 * max(&|r| r.3.final_error_m.abs()),
            max_sway(true, true),
            max_sway(true, false),
            max_sway(false, true),
            max_sway(false, false),
            1e3 * mean(&|r| r.2.final_error_m.abs()),
            1e3 * mean(&|r| r.3.final_error_m.abs()),
            rows.len(),
            n_worse
        );
    }
    let (m_on, m_off) = (sway1_on / n1.max(1.0), sway1_off / n1.max(1.0));
    eprintln!(
        "worse than today's: {worse_long} moves at ropes ≥ 2 m, {worse_short} at 1 m; mean residual sway at 1 m: on {m_on:.3}°, off {m_off:.3}°"
    );
    let all = || cases.iter().flat_map(|(_, rows)| rows);
    let over_5mm = |r: &RunResult| usize::from(r.final_error_m.abs() > 0.005);
    let n = all().count().max(1) as f64;
    eprintln!(
        "moves beyond 5 mm: on {}, off {}; mean |error|: on {:.2} mm, off {:.2} mm",
        all().map(|r| over_5mm(&r.2)).sum::<usize>(),
        all().map(|r| over_5mm(&r.3)).sum::<usize>(),
        1e3 * all().map(|r| r.2.final_error_m.abs()).sum::<f64>() / n,
        1e3 * all().map(|r| r.3.final_error_m.abs()).sum::<f64>() / n,
    );
    (worse_long, worse_short, m_on, m_off)
}
