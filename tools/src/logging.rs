//! Logs: structured, one line per event, on stderr, so that `--format json` keeps stdout for the document.
//!
//! The level comes from `TWINPLAN_LOG` (a filter in `tracing`'s syntax) when it is set, else from `-v` / `-q`
//! (docs/commands.md, "Logs"). A `TWINPLAN_LOG` that does not parse is refused rather than replaced by a default:
//! an operator who asked for debug logs and gets warnings only would chase the wrong thing. When stderr is the
//! systemd journal (`JOURNAL_STREAM` names the same device and inode), each line starts with the journal's
//! priority (`<4>` for a warning) and carries no timestamp, since the journal stamps every line itself.

use std::fmt;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::FmtContext;
use tracing_subscriber::fmt::format::{self, FormatEvent, FormatFields, Writer};
use tracing_subscriber::registry::LookupSpan;

/// The variable that overrides `-v` / `-q`.
pub const VARIABLE: &str = "TWINPLAN_LOG";

/// The filter for `verbose` (`-v` count) and `quiet`, unless `TWINPLAN_LOG` is set.
pub fn filter(verbose: u8, quiet: bool) -> Result<EnvFilter, String> {
    match std::env::var(VARIABLE) {
        Ok(spec) => EnvFilter::try_new(&spec).map_err(|e| format!("{VARIABLE}={spec:?} is not a log filter: {e}")),
        Err(std::env::VarError::NotUnicode(_)) => Err(format!("{VARIABLE} is not valid UTF-8")),
        Err(std::env::VarError::NotPresent) => {
            let level = match (quiet, verbose) {
                (true, _) => "error",
                (false, 0) => "warn",
                (false, 1) => "info",
                (false, 2) => "debug",
                (false, _) => "trace",
            };
            Ok(EnvFilter::new(level))
        }
    }
}

/// Installs the subscriber for `filter`.
pub fn init(filter: EnvFilter) {
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(|| LossyStderr).with_target(false);
    if stderr_is_the_journal() {
        builder
            .with_ansi(false)
            .event_format(JournalPriority(
                format::Format::default().without_time().with_target(false).with_level(false),
            ))
            .init();
    } else {
        // Colour only for a person at a terminal: logs in files stay plain text.
        builder.with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr())).init();
    }
}

/// stderr for the logs, where a line that cannot be written (a full disk under a log file, a closed pipe) is lost
/// rather than an error: a log must never stop a role, and tracing would report the error on stderr itself, by
/// `eprintln!`, which panics. What the role keeps (journal, outbox) does not go through here and still fails loudly.
struct LossyStderr;

impl std::io::Write for LossyStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = std::io::stderr().write_all(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// Whether stderr is the stream systemd connected to the journal: `JOURNAL_STREAM` is `DEVICE:INODE` of it (a
/// child that inherited the variable but writes elsewhere must not get prefixes).
fn stderr_is_the_journal() -> bool {
    use std::os::unix::fs::MetadataExt;
    let Ok(stream) = std::env::var("JOURNAL_STREAM") else { return false };
    let Some((device, inode)) = stream.split_once(':') else { return false };
    let (Ok(device), Ok(inode)) = (device.parse::<u64>(), inode.parse::<u64>()) else { return false };
    std::fs::metadata("/proc/self/fd/2").is_ok_and(|m| m.dev() == device && m.ino() == inode)
}

/// The journal's priority for a level (syslog's numbers).
pub fn priority(level: &Level) -> u8 {
    match *level {
        Level::ERROR => 3,
        Level::WARN => 4,
        Level::INFO => 6,
        Level::DEBUG | Level::TRACE => 7,
    }
}

/// The usual line, behind `<N>`.
struct JournalPriority<F>(F);

impl<S, N, F> FormatEvent<S, N> for JournalPriority<F>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
    F: FormatEvent<S, N>,
{
    fn format_event(&self, ctx: &FmtContext<'_, S, N>, mut writer: Writer<'_>, event: &Event<'_>) -> fmt::Result {
        write!(writer, "<{}>", priority(event.metadata().level()))?;
        self.0.format_event(ctx, writer, event)
    }
}
