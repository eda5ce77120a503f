//! `crane-sim compare`: the paper's Table 2 (online five-stage planning vs
//! offline time-based planning, plus PID), then the motion profiles — `paper` vs
//! `direct` vs the zero-sway time bound on issue 10's crane — computed in-process by
//! the library's closed-loop runner (no sockets, no real time). `--plot DIR` draws
//! both profiles of the 8 m move (speed, sway, travel against time).

use std::path::Path;
use std::process::ExitCode;

use crane_sim::compare::{compare_with, CompareConfig};
use crane_sim::compare_profiles::{compare_profiles, headline_cases, profile_traces, ProfileTable};
use crane_sim::plant::PlantParams;

pub fn run(seeds: u32, plot: Option<&Path>) -> anyhow::Result<ExitCode> {
    let cfg = CompareConfig {
        seeds: u64::from(seeds.max(1)),
        ..CompareConfig::default()
    };
    let report = compare_with(&cfg).map_err(|e| anyhow::anyhow!("compare: {e}"))?;
    println!("{report}");
    let plant = PlantParams::default();
    let rows = compare_profiles(&headline_cases(), cfg.seeds, &plant, 1.0, 0.1)
        .map_err(|e| anyhow::anyhow!("compare profiles: {e}"))?;
    println!(
        "Motion profiles on issue 10's crane (0.15 s dead + 0.05 s lag, 1.5 % slip, brake slide <= 1.5 mm), {} seeds, after a 6 m warm-up move; times from the command to standstill, errors on the true position:\n",
        cfg.seeds
    );
    println!("{}", ProfileTable(&rows));
    if let Some(dir) = plot {
        let case = headline_cases()[0];
        let [paper, direct] = profile_traces(&case, &plant, 1.0, 0.1)
            .map_err(|e| anyhow::anyhow!("compare profiles: {e}"))?;
        let title = format!(
            "paper vs direct: {} m at rope {} m",
            case.distance_m, case.rope_length_m
        );
        for f in crate::profile_plot::write_profile_plot(&paper, &direct, dir, &title)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
