//! `crane-planner`: the daemon and its configuration tools.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use crane_core::config::{self, Config};
use crane_core::registers::RegisterMap;

#[derive(Parser)]
#[command(
    name = "crane-planner",
    version,
    about = "Online anti-sway crane positioning, served over Modbus/TCP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve Modbus/TCP and run the control cycle until SIGTERM/SIGINT.
    Run {
        /// TOML config file (default: the embedded configuration).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override `server.listen`: IP:port, or a host name and port
        /// (`localhost:5020`, resolved once at start); "" turns plain
        /// Modbus/TCP off (with `[server.tls]`).
        #[arg(long, value_name = "HOST:PORT", value_parser = parse_plain_listen)]
        listen: Option<HttpListen>,
        /// Override `server.tls.listen` (Modbus/TCP Security; the rest of
        /// `[server.tls]` comes from the config).
        #[arg(long, value_name = "HOST:PORT", value_parser = parse_listen)]
        tls_listen: Option<Resolved>,
        /// Override `http.listen` (the read-only console); "" disables it.
        #[arg(long, value_name = "HOST:PORT", value_parser = parse_http_listen)]
        http: Option<HttpListen>,
        /// Override `learning.state_dir`: where the learned state is kept;
        /// "" = in memory only, as `state_dir = ""`.
        #[arg(long, value_name = "DIR", value_parser = parse_state_dir)]
        state_dir: Option<StateDir>,
    },
    /// Validate a config file: exit 0 when valid, else print every problem.
    CheckConfig { file: PathBuf },
    /// Show or forget what the daemon learned about the crane (the state file).
    Learned {
        #[command(subcommand)]
        action: LearnedAction,
    },
    /// Follow a guided commissioning run (started by the PLC's command 7 on AXIS)
    /// over the running daemon's console and write its config snippet.
    Commission {
        #[arg(long)]
        axis: String,
        /// The daemon's console (`http.listen`).
        #[arg(long, value_name = "URL", default_value = "http://127.0.0.1:9020")]
        console: String,
        /// Write the snippet here (default: stdout).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Take the last finished run instead of waiting for a new one.
        #[arg(long)]
        last: bool,
        /// How long to wait for the PLC to start the run, s.
        #[arg(long, default_value_t = 600)]
        wait_s: u64,
    },
    /// Print the register map the daemon would serve.
    Map {
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = Format::Markdown)]
        format: Format,
    },
}

#[derive(Subcommand)]
enum LearnedAction {
    /// Per axis: the delay, speed ratio and braking distances the next move
    /// would use, moves learned, when, and whether the state fits the config.
    Show {
        #[command(flatten)]
        at: StateAt,
        /// Only this axis.
        #[arg(long)]
        axis: Option<String>,
        #[arg(long, value_enum, default_value_t = ShowFormat::Text)]
        format: ShowFormat,
    },
    /// Forget what was learned (every axis, or one); refused while a daemon runs.
    Reset {
        #[command(flatten)]
        at: StateAt,
        /// Only this axis.
        #[arg(long)]
        axis: Option<String>,
    },
}

/// Which state directory and config `learned` works on.
#[derive(clap::Args)]
struct StateAt {
    /// The daemon's config (default: the embedded one).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The state directory (default: the config's `learning.state_dir`).
    #[arg(long, value_name = "DIR")]
    state_dir: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ShowFormat {
    Text,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Csv,
    Markdown,
}

/// A `HOST:PORT` argument resolved to the address that is bound.
#[derive(Clone)]
struct Resolved {
    addr: SocketAddr,
    /// What was given and what it resolved to, when that was a host name
    /// (logged at start, so it is clear what is bound).
    note: Option<String>,
}

/// `IP:port` as is; `host:port` resolved (IPv4 first: PLCs speak IPv4, and
/// `localhost` often resolves to `::1` first, which an IPv4 client cannot
/// reach).
fn parse_listen(s: &str) -> Result<Resolved, String> {
    let t = s.trim();
    if let Ok(addr) = t.parse::<SocketAddr>() {
        return Ok(Resolved { addr, note: None });
    }
    let bad = || format!("must be HOST:PORT (e.g. 127.0.0.1:5020 or localhost:5020), got {s:?}");
    let (host, port) = t.rsplit_once(':').ok_or_else(bad)?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(bad());
    }
    let mut all: Vec<SocketAddr> = std::net::ToSocketAddrs::to_socket_addrs(t)
        .map_err(|e| format!("cannot resolve {host:?}: {e}"))?
        .collect();
    all.dedup();
    let addr = all
        .iter()
        .find(|a| a.is_ipv4())
        .or_else(|| all.first())
        .copied()
        .ok_or_else(|| format!("{host:?} resolves to no address"))?;
    let others: Vec<String> = all
        .iter()
        .filter(|a| **a != addr)
        .map(ToString::to_string)
        .collect();
    let also = if others.is_empty() {
        String::new()
    } else {
        format!("; not bound: {}", others.join(", "))
    };
    Ok(Resolved {
        addr,
        note: Some(format!("{t} resolves to {addr}, which is bound{also}")),
    })
}

/// `--http`: an address (or host name), or "" for none.
#[derive(Clone)]
struct HttpListen(Option<Resolved>);

fn parse_http_listen(s: &str) -> Result<HttpListen, String> {
    parse_optional_listen(s, "disable the console")
}

fn parse_plain_listen(s: &str) -> Result<HttpListen, String> {
    parse_optional_listen(s, "turn plain Modbus/TCP off")
}

/// An address, or "" for none; a bad one names what "" would do (`off`).
fn parse_optional_listen(s: &str, off: &str) -> Result<HttpListen, String> {
    match s.trim() {
        "" => Ok(HttpListen(None)),
        t => parse_listen(t)
            .map(|r| HttpListen(Some(r)))
            .map_err(|e| format!("{e}, or \"\" to {off}")),
    }
}

/// `--state-dir`: a directory, or "" for in memory only.
#[derive(Clone)]
struct StateDir(Option<PathBuf>);

fn parse_state_dir(s: &str) -> Result<StateDir, String> {
    Ok(StateDir((!s.is_empty()).then(|| PathBuf::from(s))))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match real_main(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("crane-planner: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Every problem of the configuration, one line each after a count.
fn load(path: Option<&std::path::Path>) -> anyhow::Result<Config> {
    config::load(path).map_err(|e| {
        let n = e.problems.len();
        let s = if n == 1 { "" } else { "s" };
        anyhow::anyhow!("configuration refused, {n} problem{s}:\n{e}")
    })
}

fn real_main(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::CheckConfig { file } => {
            let cfg = load(Some(&file))?;
            // What the daemon checks at start beyond the config: the key
            // belongs to the certificate, the certificates parse.
            if let Some(tls) = &cfg.server.tls {
                crane_planner::server::tls::server_config(tls)
                    .with_context(|| format!("{}: [server.tls]", file.display()))?;
            }
            let map = RegisterMap::from_config(&cfg);
            print!("{}", check_config_report(&file, &cfg, &map));
            Ok(ExitCode::SUCCESS)
        }
        Command::Learned { action } => learned(action),
        Command::Commission {
            axis,
            console,
            out,
            last,
            wait_s,
        } => {
            let snippet = crane_planner::commission_follow::follow(
                &console,
                &axis,
                last,
                std::time::Duration::from_secs(wait_s),
                |line| eprintln!("crane-planner commission: {line}"),
            )?;
            match out {
                Some(path) => {
                    std::fs::write(&path, &snippet)
                        .with_context(|| format!("writing {}", path.display()))?;
                    eprintln!(
                        "crane-planner commission: snippet written to {}",
                        path.display()
                    );
                }
                None => print!("{snippet}"),
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Map { config, format } => {
            let cfg = load(config.as_deref())?;
            let map = RegisterMap::from_config(&cfg);
            match format {
                Format::Csv => print!("{}", map.to_csv()),
                Format::Markdown => print!("{}", map.to_markdown()),
            }
            // The ids the PLC writes to `<axis>.destination`, and the zones.
            let sites =
                crane_core::zones::listing::markdown(map.axes(), &cfg.destinations, &cfg.zones);
            if !sites.is_empty() {
                match format {
                    Format::Markdown => print!("\n{sites}"),
                    // The CSV stays one table of fields; the lists go to stderr.
                    Format::Csv => eprint!("{sites}"),
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            config,
            listen,
            tls_listen,
            http,
            state_dir,
        } => {
            let mut cfg = load(config.as_deref())?;
            let mut notes = Vec::new();
            if let Some(HttpListen(r)) = listen {
                cfg.server.listen = r.as_ref().map(|r| r.addr);
                notes.extend(r.and_then(|r| r.note).map(|n| format!("--listen {n}")));
            }
            if let Some(r) = tls_listen {
                let tls = cfg.server.tls.as_mut().ok_or_else(|| {
                    anyhow::anyhow!(
                        "--tls-listen: the config has no [server.tls] (cert, key, client_ca)"
                    )
                })?;
                tls.listen = r.addr;
                notes.extend(r.note.map(|n| format!("--tls-listen {n}")));
            }
            anyhow::ensure!(
                cfg.server.listen.is_some() || cfg.server.tls.is_some(),
                "--listen \"\": plain Modbus/TCP off and no [server.tls]: nothing would serve the PLC"
            );
            if let Some(HttpListen(r)) = http {
                cfg.http.listen = r.as_ref().map(|r| r.addr);
                notes.extend(r.and_then(|r| r.note).map(|n| format!("--http {n}")));
            }
            // Port 0 is "any free port": two of them never collide.
            if let Some(plain) = cfg.server.listen {
                anyhow::ensure!(
                    plain.port() == 0 || cfg.http.listen != Some(plain),
                    "--listen and --http: both {plain}; the console needs a port of its own"
                );
            }
            match state_dir {
                Some(StateDir(Some(dir))) => {
                    cfg.learning.state_dir = Some(dir);
                    cfg.learning.state_dir_source = config::StateDirSource::CommandLine;
                }
                // "" means what `state_dir = ""` means: in memory only.
                Some(StateDir(None)) => {
                    cfg.learning.state_dir = None;
                    cfg.learning.state_dir_source = config::StateDirSource::None;
                }
                None => {}
            }
            let log = init_tracing(&cfg.log.level);
            for n in notes {
                tracing::info!("{n}");
            }
            let rt = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .thread_name("daemon")
                .build()
                .context("starting the tokio runtime")?;
            let result = rt.block_on(crane_planner::daemon::run(cfg));
            log.report_dropped();
            result?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `crane-planner learned show | reset` (src/learning/show.rs, reset.rs).
fn learned(action: LearnedAction) -> anyhow::Result<ExitCode> {
    use crane_planner::learning::{reset, show};
    let (at, axis) = match &action {
        LearnedAction::Show { at, axis, .. } | LearnedAction::Reset { at, axis } => (at, axis),
    };
    let cfg = load(at.config.as_deref())?;
    let dir = match &at.state_dir {
        Some(d) if d.as_os_str().is_empty() => anyhow::bail!("--state-dir: must not be empty"),
        Some(d) => d.clone(),
        None => cfg.learning.state_dir.clone().ok_or_else(|| {
            anyhow::anyhow!(
                "no state directory: this config keeps what is learned in memory only                  (give --state-dir DIR, or set learning.state_dir)"
            )
        })?,
    };
    match action {
        LearnedAction::Show { format, .. } => {
            let r = show::report(&cfg, &dir, axis.as_deref())?;
            match format {
                ShowFormat::Text => {
                    let now = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0.0, |d| d.as_secs_f64());
                    print!("{}", show::render_text(&r, now));
                }
                ShowFormat::Json => println!("{}", serde_json::to_string_pretty(&r)?),
            }
        }
        LearnedAction::Reset { .. } => match reset::reset(&dir, axis.as_deref())? {
            reset::Reset::Removed(p) => println!("forgotten: {} removed", p.display()),
            reset::Reset::AxisRemoved(a) => println!("forgotten: axis {a}"),
            reset::Reset::NothingLearned => println!("nothing learned in {}", dir.display()),
        },
    }
    Ok(ExitCode::SUCCESS)
}

/// `n thing` or `n things`.
fn count(n: usize, singular: &str, plural: &str) -> String {
    format!("{n} {}", if n == 1 { singular } else { plural })
}

/// What `check-config` prints for a valid file: one summary line, then every
/// field whose address differs from the default layout (a PLC program mapped
/// to the default map would read or write the wrong field there).
fn check_config_report(file: &std::path::Path, cfg: &Config, map: &RegisterMap) -> String {
    let span = map.span();
    let mut out = format!(
        "{}: valid ({}, listen {}{}, console {}, {} in registers {}..={})\n",
        file.display(),
        count(cfg.axes.len(), "axis", "axes"),
        cfg.server
            .listen
            .map_or_else(|| "off".to_string(), |a| a.to_string()),
        cfg.server
            .tls
            .as_ref()
            .map_or_else(String::new, |t| format!(", TLS {}", t.listen)),
        cfg.http
            .listen
            .map_or_else(|| "disabled".to_string(), |a| a.to_string()),
        count(map.fields().len(), "field", "fields"),
        span.start,
        span.end.saturating_sub(1)
    );
    if !(cfg.destinations.is_empty() && cfg.zones.is_empty()) {
        out += &format!(
            "{} and {} (crane-planner map lists them)\n",
            count(cfg.destinations.len(), "destination", "destinations"),
            count(cfg.zones.len(), "protected zone", "protected zones")
        );
    }
    let base = cfg.registers.base_address;
    if base != 0 {
        out += &format!(
            "registers.base_address = {base}: every default address is {base} above the one it has with base_address = 0\n"
        );
    }
    let moved = map.moved_fields();
    if !moved.is_empty() {
        out += &format!(
            "{} moved by [registers.addresses] (default address -> configured):\n",
            count(moved.len(), "field", "fields")
        );
        for m in &moved {
            out += &format!("  {}: {} -> {}\n", m.name, m.default_address, m.address);
        }
    }
    out
}

/// Logs go to stderr (journald under systemd); colours only on a terminal;
/// no timestamps of our own when journald (`JOURNAL_STREAM`) adds them.
///
/// Through a non-blocking writer: the control thread logs (arrivals, faults,
/// lessons), and a blocked stderr (journald throttling, a full pipe, a reader
/// that stopped reading) must never hold up a control cycle. A line that does
/// not fit the writer's queue is dropped and counted, not waited for.
fn init_tracing(default_level: &str) -> LogWriter {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    let (writer, guard) = tracing_appender::non_blocking(std::io::stderr());
    let dropped = writer.error_counter();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(writer)
        .with_ansi(std::io::stderr().is_terminal())
        // A closed stderr (a reader that went away) must never stop the crane:
        // tracing-subscriber would otherwise report the failed write with
        // `eprintln!`, which panics on EPIPE.
        .log_internal_errors(false);
    if std::env::var_os("JOURNAL_STREAM").is_some() {
        builder.without_time().init();
    } else {
        builder.init();
    }
    LogWriter {
        dropped,
        _flush_on_drop: guard,
    }
}

/// The log writer's thread: flushes what is queued when dropped (at exit).
struct LogWriter {
    dropped: tracing_appender::non_blocking::ErrorCounter,
    _flush_on_drop: tracing_appender::non_blocking::WorkerGuard,
}

impl LogWriter {
    /// One line at exit if the queue ever overflowed.
    fn report_dropped(&self) {
        let n = self.dropped.dropped_lines();
        if n > 0 {
            tracing::warn!(
                dropped_lines = n,
                "log lines dropped: stderr could not keep up"
            );
        }
    }
}
