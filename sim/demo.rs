//! `crane-sim demo`: the paper's 8 m move, end to end over Modbus/TCP, in one
//! command from a fresh clone.
//!
//! It starts `crane-planner run --listen 127.0.0.1:0` from the same folder as
//! this executable. `cargo run --bin crane-sim` builds only `crane-sim`, so
//! when that binary is missing and we were started by Cargo (`CARGO` is set
//! in the environment of `cargo run`), the demo builds it with the same Cargo
//! and profile first; otherwise it asks the user to `cargo build --release`.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{bail, Context};

use crate::cli::DemoArgs;
use crate::progress::Progress;
use crate::scenario::Scenario;
use crate::spawn::DaemonProcess;

/// The built-in scenario: trolley 8 m with a 4 m rope, as in section 4.
const PAPER_8M: &str = include_str!("scenarios/paper_8m.toml");

fn daemon_name() -> String {
    format!("crane-planner{}", std::env::consts::EXE_SUFFIX)
}

/// Find (or, under `cargo run`, build) the daemon binary next to our executable.
fn find_daemon() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the crane-sim executable")?;
    let daemon = exe.with_file_name(daemon_name());
    if daemon.is_file() {
        return Ok(daemon);
    }
    if let Some(cargo) = std::env::var_os("CARGO") {
        // target/<profile>/crane-sim → <profile>; "debug" is Cargo's "dev".
        let profile_dir = exe
            .parent()
            .and_then(Path::file_name)
            .and_then(|s| s.to_str())
            .unwrap_or("debug")
            .to_string();
        let profile = if profile_dir == "debug" {
            "dev".to_string()
        } else {
            profile_dir
        };
        eprintln!("crane-sim demo: {} is missing; building it (cargo build --profile {profile} -p crane-planner)", daemon.display());
        let mut cmd = Command::new(cargo);
        cmd.args([
            "build",
            "--profile",
            &profile,
            "-p",
            "crane-planner",
            "--bin",
            "crane-planner",
        ]);
        if let Ok(dir) = std::env::var("CARGO_MANIFEST_DIR") {
            cmd.current_dir(dir);
        }
        let status = cmd.status().context("running cargo build")?;
        if status.success() && daemon.is_file() {
            return Ok(daemon);
        }
    }
    bail!(
        "the daemon binary {} is missing: build both binaries first with `cargo build --release` \
         (then run target/release/crane-sim demo), or pass --daemon PATH",
        daemon.display()
    )
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let scenario = match &args.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::from_toml(PAPER_8M)?,
    };
    let exe = match &args.daemon {
        Some(p) => p.clone(),
        None => find_daemon()?,
    };
    // stderr: what crane-sim does (progress, files, the daemon's warnings);
    // stdout: the report, at the end.
    eprintln!(
        "crane-sim demo: {} — {}",
        scenario.name,
        scenario.description.trim()
    );
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // Commission the simulated crane like a real one: its drive brakes
    // differently from the paper's (see commission.rs).
    let config = if args.no_commission {
        None
    } else {
        let path = args.out.join("commissioned.toml");
        let m = crate::commission::write_config(
            None,
            &scenario,
            args.link.cycle_ms as f64 / 1000.0,
            &path,
            false,
        )?;
        eprintln!(
            "commissioned the simulated crane ({}):\n{}",
            path.display(),
            crate::commission::describe(&m)
        );
        Some(path)
    };
    let layout = crate::load_layout(config.as_deref())?;
    let log = args.out.join("daemon.log");
    let daemon = DaemonProcess::spawn(
        &exe,
        config.as_deref(),
        None,
        SocketAddr::from(([127, 0, 0, 1], 0)),
        Some(&log),
    )?;
    eprintln!(
        "started {} run, listening on {}, its log in {}",
        exe.display(),
        daemon.addr(),
        log.display()
    );
    let opts = crate::run_options(daemon.addr(), &args.link)?;
    let mut progress = Progress::new(true);
    let (mut report, trace, back) =
        crate::run_scenario(layout, &scenario, opts, Some(daemon), &mut progress)?;
    match back {
        Some(mut d) => {
            crate::stop_daemon(&mut d, &mut report);
            progress.flush_feed();
            if report.passed {
                eprintln!("daemon stopped with SIGTERM: exit status 0");
            }
        }
        None => {
            report
                .failures
                .push("the daemon process was lost during the run".into());
            report.passed = false;
        }
    }

    let csv = args.out.join("trace.csv");
    trace
        .save_csv(&csv)
        .with_context(|| format!("writing {}", csv.display()))?;
    let mut files = vec![csv];
    files.extend(crate::plot::write_plots(
        &trace,
        &args.out,
        &format!("crane-sim demo: {}", scenario.name),
    )?);
    for f in &files {
        eprintln!("wrote {}", f.display());
    }
    println!("{report}");
    Ok(if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
