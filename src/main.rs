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
        /// Override `server.listen`.
        #[arg(long)]
        listen: Option<SocketAddr>,
        /// Override `http.listen` (the read-only console); "" disables it.
        #[arg(long, value_name = "HOST:PORT", value_parser = parse_http_listen)]
        http: Option<HttpListen>,
        /// Override `learning.state_dir`: where the learned state is kept.
        #[arg(long, value_name = "DIR")]
        state_dir: Option<PathBuf>,
    },
    /// Validate a config file: exit 0 when valid, else print every problem.
    CheckConfig { file: PathBuf },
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

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Csv,
    Markdown,
}

/// `--http`: an address, or "" for none.
#[derive(Clone, Copy)]
struct HttpListen(Option<SocketAddr>);

fn parse_http_listen(s: &str) -> Result<HttpListen, String> {
    match s.trim() {
        "" => Ok(HttpListen(None)),
        t => t
            .parse()
            .map(|a| HttpListen(Some(a)))
            .map_err(|_| format!("must be HOST:PORT (e.g. 127.0.0.1:9020) or \"\", got {s:?}")),
    }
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
            let map = RegisterMap::from_config(&cfg);
            let span = map.span();
            println!(
                "{}: valid ({} axes, listen {}, console {}, {} fields in registers {}..={})",
                file.display(),
                cfg.axes.len(),
                cfg.server.listen,
                cfg.http
                    .listen
                    .map_or_else(|| "disabled".to_string(), |a| a.to_string()),
                map.fields().len(),
                span.start,
                span.end.saturating_sub(1)
            );
            Ok(ExitCode::SUCCESS)
        }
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
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            config,
            listen,
            http,
            state_dir,
        } => {
            let mut cfg = load(config.as_deref())?;
            if let Some(addr) = listen {
                cfg.server.listen = addr;
            }
            if let Some(HttpListen(addr)) = http {
                cfg.http.listen = addr;
            }
            if let Some(dir) = state_dir {
                anyhow::ensure!(
                    !dir.as_os_str().is_empty(),
                    "--state-dir: must not be empty"
                );
                cfg.learning.state_dir = Some(dir);
                cfg.learning.state_dir_source = config::StateDirSource::CommandLine;
            }
            let log = init_tracing(&cfg.log.level);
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
