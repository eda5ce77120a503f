//! Command line of `crane-sim`.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "crane-sim",
    version,
    about = "Simulated Siemens PLC + crane: drives a crane-planner daemon over Modbus/TCP"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run one scenario against a daemon and report; exit 1 when an expectation fails.
    Run(RunArgs),
    /// Start the daemon, run the paper's 8 m move, write trace and plots, stop the daemon.
    Demo(DemoArgs),
    /// Measure each axis's braking table and drive delay on the scenario's
    /// plant and write a daemon config with them (what `--spawn-daemon` does
    /// automatically; use it to configure a daemon you start yourself).
    Commission {
        #[arg(long)]
        scenario: PathBuf,
        /// Base config to extend (default: the embedded one).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Where to write the commissioned config.
        #[arg(long)]
        out: PathBuf,
        /// The PLC's cycle, ms (sets the position-jump margin).
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
        cycle_ms: u64,
        /// Measure the braking table only; keep the base config's dead_time_s.
        #[arg(long)]
        keep_dead_time: bool,
        /// Override a plant parameter of the scenario's crane, e.g.
        /// `--plant dead_time_s=0.15 --plant lag_time_constant_s=0.05`.
        #[arg(long, value_name = "KEY=VALUE")]
        plant: Vec<String>,
    },
    /// In-process (no sockets): the paper's Table 2, online vs offline planning.
    Compare {
        /// Seeds (runs) per travel distance.
        #[arg(long, default_value_t = 3)]
        seeds: u32,
        /// Also draw paper vs direct (speed, sway, travel) into DIR.
        #[arg(long, value_name = "DIR")]
        plot: Option<std::path::PathBuf>,
    },
}

#[derive(Args, Debug, Clone)]
pub struct LinkArgs {
    /// PLC cycle, ms.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub cycle_ms: u64,
    /// PLC-side watchdog: `controller.heartbeat` unchanged this long → drives stopped, ms.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(10..=60_000))]
    pub daemon_timeout_ms: u64,
    /// Modbus unit id (an S7 MB_CLIENT sends 255).
    #[arg(long, default_value_t = 255)]
    pub unit_id: u8,
    /// Modbus/TCP Security: this PLC's certificate (PEM, with the role
    /// extension); with --tls-key and --tls-ca, the link is TLS to the
    /// daemon's `server.tls.listen` (give that port to --connect).
    #[arg(long, value_name = "FILE.pem", requires_all = ["tls_key", "tls_ca"])]
    pub tls_cert: Option<PathBuf>,
    /// This PLC's private key (PEM).
    #[arg(long, value_name = "FILE.key", requires_all = ["tls_cert", "tls_ca"])]
    pub tls_key: Option<PathBuf>,
    /// The CA the daemon's certificate must chain to (PEM); the daemon's
    /// certificate must name the --connect IP address (subjectAltName).
    #[arg(long, value_name = "FILE.pem", requires_all = ["tls_cert", "tls_key"])]
    pub tls_ca: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Daemon to drive (HOST:PORT).
    #[arg(
        long,
        required_unless_present = "spawn_daemon",
        conflicts_with = "spawn_daemon"
    )]
    pub connect: Option<SocketAddr>,
    /// Start this daemon binary on a free loopback port (needed for restart_daemon).
    #[arg(long, value_name = "PATH")]
    pub spawn_daemon: Option<PathBuf>,
    /// Scenario TOML (see sim/scenarios/).
    #[arg(long)]
    pub scenario: PathBuf,
    /// The daemon's config: the register layout is read from it (default: the embedded one).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the report as JSON (stdout carries only the report; progress,
    /// files written and the daemon's warnings go to stderr).
    #[arg(long)]
    pub json: bool,
    /// Write the per-cycle trace as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,
    /// Write speed_sway.svg and speed_sway.png into DIR (with --spawn-daemon
    /// also the daemon's log, DIR/daemon.log, unless --daemon-log says otherwise).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// With --spawn-daemon: write the daemon's whole log to FILE (its
    /// warnings and errors are shown on stderr in any case).
    #[arg(long, value_name = "FILE")]
    pub daemon_log: Option<PathBuf>,
    /// No live progress (the daemon's warnings are still shown on stderr).
    #[arg(long, short)]
    pub quiet: bool,
    /// With --spawn-daemon: start the daemon with the config as given, without
    /// first commissioning each axis (braking table, drive delay) on the plant.
    #[arg(long)]
    pub no_commission: bool,
    /// With --spawn-daemon: commission the braking table only and keep the
    /// config's dead_time_s (a table measured on site, the drive's nominal delay).
    #[arg(long, conflicts_with = "no_commission")]
    pub commission_keep_dead_time: bool,
    /// Override a plant parameter of the scenario's crane (repeatable): the
    /// simulated crane then differs from the daemon's config, e.g.
    /// `--plant dead_time_s=0.15 --plant lag_time_constant_s=0.05 --plant load_slip_fraction=0.015`.
    #[arg(long, value_name = "KEY=VALUE")]
    pub plant: Vec<String>,
    /// With --spawn-daemon: the daemon's `--state-dir` (what it learns survives
    /// this run and `restart_daemon`). Default: a fresh temporary directory,
    /// removed at the end.
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    #[command(flatten)]
    pub link: LinkArgs,
}

#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output folder for trace.csv, speed_sway.svg/.png, commissioned.toml and daemon.log.
    #[arg(long, default_value = "crane-sim-demo")]
    pub out: PathBuf,
    /// Another scenario instead of the built-in paper_8m.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// The daemon binary (default: `crane-planner` next to this executable).
    #[arg(long, value_name = "PATH")]
    pub daemon: Option<PathBuf>,
    /// Run the daemon with the paper's braking table instead of commissioning it on the plant.
    #[arg(long)]
    pub no_commission: bool,
    #[command(flatten)]
    pub link: LinkArgs,
}
