//! `crane-sim`: a simulated Siemens PLC + crane that drives a `crane-planner`
//! daemon over Modbus/TCP, exactly as the real PLC would (see
//! `docs/PLC.md` for the contract and [`client`] for the PLC cycle).
//!
//! # Layout
//! - [`cli`]: command line; [`scenario`]: scenario files; [`layout`]: the
//!   register layout from the daemon's config, blocks and word codecs.
//! - [`client`]: the PLC emulation — the cycle in `client.rs`, the Modbus link
//!   (reconnect, FC16/FC3) in `client/link.rs`, the scenario executor (steps,
//!   fault injection) in `client/executor.rs`, one simulated axis in
//!   `client/axis.rs`, the heartbeat watchdog and the report beside them;
//!   [`spawn`]: the daemon child process.
//! - [`report`], [`trace`], [`plot`], [`progress`]: outputs.
//! - [`demo`]: the one-command paper demo; [`compare`]: Table 2 and the motion
//!   profiles in-process ([`profile_plot`]: paper vs direct on one figure).

mod cli;
mod client;
mod commission;
mod compare;
mod demo;
mod layout;
mod plot;
mod profile_plot;
mod progress;
mod report;
mod scenario;
mod spawn;
mod trace;

use std::net::SocketAddr;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::Parser;

use crate::cli::{Cli, Command, LinkArgs, RunArgs};
use crate::client::{RunOptions, Sim};
use crate::layout::Layout;
use crate::progress::Progress;
use crate::report::Report;
use crate::scenario::Scenario;
use crate::spawn::DaemonProcess;
use crate::trace::Trace;

/// A generated file removed when dropped.
pub struct TempFile(pub std::path::PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// A generated directory removed (with its content) when dropped.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    /// A fresh, empty directory in the system temp dir.
    pub fn create(tag: &str) -> std::io::Result<TempDir> {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let p = std::env::temp_dir().join(format!(
            "crane-sim-{}-{}-{tag}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir(&p)?;
        Ok(TempDir(p))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Exit code when the run worked but an expectation failed.
const EXIT_FAILED: u8 = 1;
/// Exit code for errors (bad arguments, unreachable daemon, ...).
const EXIT_ERROR: u8 = 2;
/// How long a SIGTERM'd daemon may take to ramp down and exit.
pub const STOP_TIMEOUT: Duration = Duration::from_secs(20);

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run(args) => run_cmd(args),
        Command::Demo(args) => demo::run(args),
        Command::Compare { seeds, plot } => compare::run(seeds, plot.as_deref()),
        Command::Commission {
            scenario,
            config,
            out,
            cycle_ms,
            keep_dead_time,
            plant,
        } => commission_cmd(
            &scenario,
            config.as_deref(),
            cycle_ms as f64 / 1000.0,
            &out,
            keep_dead_time,
            &plant,
        ),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("crane-sim: {e:#}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}

/// The register layout the daemon serves with `config` (the same loader as the daemon).
pub fn load_layout(config: Option<&Path>) -> anyhow::Result<Layout> {
    let cfg = crane_core::config::load(config).map_err(|e| anyhow::anyhow!("{e}"))?;
    let map = crane_core::registers::RegisterMap::try_from_config(&cfg).map_err(|errs| {
        anyhow::anyhow!(
            "register layout: {}",
            errs.iter()
                .map(|(k, m)| format!("{k}: {m}"))
                .collect::<Vec<_>>()
                .join("; ")
        )
    })?;
    Ok(Layout::from_map(&map)?)
}

pub fn run_options(connect: SocketAddr, link: &LinkArgs) -> anyhow::Result<RunOptions> {
    let tls = match (&link.tls_cert, &link.tls_key, &link.tls_ca) {
        (Some(cert), Some(key), Some(ca)) => Some(client::TlsClient::from_files(cert, key, ca)?),
        _ => None,
    };
    Ok(RunOptions {
        connect,
        cycle: Duration::from_millis(link.cycle_ms),
        daemon_timeout: Duration::from_millis(link.daemon_timeout_ms),
        unit_id: link.unit_id,
        tls,
        zones: Vec::new(),
    })
}

/// Run a scenario on a current-thread runtime (one PLC task; restarts use the
/// blocking pool).
pub fn run_scenario(
    layout: Layout,
    scenario: &Scenario,
    opts: RunOptions,
    daemon: Option<DaemonProcess>,
    progress: &mut Progress,
) -> anyhow::Result<(Report, Trace, Option<DaemonProcess>)> {
    scenario.check_axes(layout.axes())?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    if let Some(d) = &daemon {
        progress.follow(d.feed());
    }
    let sim = Sim::new(layout, scenario, opts, daemon)?;
    Ok(rt.block_on(sim.run(progress)))
}

/// SIGTERM the daemon crane-sim started; a failure to stop with exit 0 fails the run.
pub fn stop_daemon(d: &mut DaemonProcess, report: &mut Report) {
    match d.terminate(STOP_TIMEOUT) {
        Ok(s) if s.success() => {}
        Ok(s) => {
            report
                .failures
                .push(format!("the spawned daemon exited with {s} after SIGTERM"));
            report.passed = false;
        }
        Err(e) => {
            report.failures.push(e.to_string());
            report.passed = false;
        }
    }
}

fn commission_cmd(
    scenario: &Path,
    config: Option<&Path>,
    plc_cycle_s: f64,
    out: &Path,
    keep_dead_time: bool,
    plant: &[String],
) -> anyhow::Result<ExitCode> {
    let mut scenario = Scenario::load(scenario)?;
    scenario.override_plant(plant)?;
    let m = commission::write_config(config, &scenario, plc_cycle_s, out, keep_dead_time)?;
    println!("{}", commission::describe(&m));
    eprintln!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn run_cmd(args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = Scenario::load(&args.scenario)?;
    scenario.override_plant(&args.plant)?;
    // The daemon we start gets a config commissioned on this scenario's crane.
    let commissioned = match (&args.spawn_daemon, args.no_commission) {
        (Some(_), false) => {
            let path = commission::temp_config_path(&scenario.name);
            let m = commission::write_config(
                args.config.as_deref(),
                &scenario,
                args.link.cycle_ms as f64 / 1000.0,
                &path,
                args.commission_keep_dead_time,
            )?;
            if !args.quiet {
                eprintln!(
                    "commissioned on the simulated plant:\n{}",
                    commission::describe(&m)
                );
            }
            Some(TempFile(path))
        }
        _ => None,
    };
    let daemon_config = commissioned
        .as_ref()
        .map(|t| t.0.clone())
        .or(args.config.clone());
    // The scenario's zones and destinations go into the daemon's config.
    let with_sites = match scenario.sites_toml() {
        s if s.is_empty() => None,
        sites => {
            let base = match &daemon_config {
                Some(p) => std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?,
                None => String::new(),
            };
            let path = std::env::temp_dir().join(format!(
                "crane-sim-{}-{}-sites.toml",
                scenario.name,
                std::process::id()
            ));
            std::fs::write(&path, format!("{base}\n{sites}"))
                .with_context(|| format!("writing {}", path.display()))?;
            Some(TempFile(path))
        }
    };
    let daemon_config = with_sites.as_ref().map(|t| t.0.clone()).or(daemon_config);
    let layout = load_layout(daemon_config.as_deref())?;
    let zones = crane_core::config::load(daemon_config.as_deref())
        .map(|c| c.zones)
        .unwrap_or_default();
    // The spawned daemon keeps what it learns in --state-dir, or in a
    // temporary directory for this run (so restart_daemon finds it again).
    let temp_state = match (&args.spawn_daemon, &args.state_dir) {
        (Some(_), None) => Some(TempDir::create(&format!("state-{}", scenario.name))?),
        _ => None,
    };
    let state_dir = args
        .state_dir
        .clone()
        .or_else(|| temp_state.as_ref().map(|t| t.0.clone()));
    if args.state_dir.is_some() && args.spawn_daemon.is_none() {
        anyhow::bail!("--state-dir is for the daemon crane-sim starts: give --spawn-daemon PATH");
    }
    if args.daemon_log.is_some() && args.spawn_daemon.is_none() {
        anyhow::bail!("--daemon-log is for the daemon crane-sim starts: give --spawn-daemon PATH");
    }
    // The daemon's whole log: --daemon-log, else beside the plots.
    let daemon_log = match (&args.daemon_log, &args.plot) {
        (Some(f), _) => Some(f.clone()),
        (None, Some(dir)) if args.spawn_daemon.is_some() => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            Some(dir.join("daemon.log"))
        }
        _ => None,
    };
    let mut daemon = match &args.spawn_daemon {
        Some(exe) => Some(DaemonProcess::spawn(
            exe,
            daemon_config.as_deref(),
            state_dir.as_deref(),
            SocketAddr::from(([127, 0, 0, 1], 0)),
            daemon_log.as_deref(),
        )?),
        None => None,
    };
    let connect = match (&daemon, args.connect) {
        (Some(d), _) => d.addr(),
        (None, Some(a)) => a,
        (None, None) => anyhow::bail!("give --connect HOST:PORT or --spawn-daemon PATH"),
    };
    if scenario.needs_spawned_daemon() && daemon.is_none() {
        anyhow::bail!(
            "scenario {:?} restarts the daemon: run it with --spawn-daemon PATH",
            scenario.name
        );
    }
    let mut progress = Progress::new(!args.quiet);
    let mut opts = run_options(connect, &args.link)?;
    let zones_plot = zones.clone();
    opts.zones = zones;
    let (mut report, trace, back) =
        run_scenario(layout, &scenario, opts, daemon.take(), &mut progress)?;
    if let Some(mut d) = back {
        stop_daemon(&mut d, &mut report);
        progress.flush_feed();
    }
    if let Some(path) = &args.trace {
        trace
            .save_csv(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        let title = format!("crane-sim: {}", scenario.name);
        let mut files = plot::write_plots(&trace, dir, &title)?;
        files.extend(plot::write_path_plot(&trace, &zones_plot, dir, &title)?);
        if !args.quiet {
            for f in files {
                eprintln!("wrote {}", f.display());
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{report}");
    }
    Ok(if !report.started {
        ExitCode::from(EXIT_ERROR)
    } else if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_FAILED)
    })
}
