//! The exit statuses of docs/codes.md, decided in one place.

use std::io::Write;
use std::process::ExitCode;

use ipc_services::open::ServiceError;
use ipc_types::CellError;
use serde_json::json;

use crate::cli::{Format, Global};

/// Why a command did not succeed, and so which exit code it ends with.
#[derive(Debug)]
pub enum Failure {
    /// 1: the operation ran and failed (an evaluated skill failed, ...).
    Failed(anyhow::Error),
    /// 2: bad arguments.
    BadInput(anyhow::Error),
    /// 2, with the cell file's findings.
    BadCell(CellError),
    /// 3: a needed peer (planner, controller, simulator) is not there.
    Unreachable(anyhow::Error),
    /// 4: refused, with the reason (an operator command the planner will not take, a second bridge, a controller
    /// that holds a stop).
    Refused(anyhow::Error),
    /// 5: a resource ran out (a full disk, a quota, memory, open files): named in the error; starting again cannot
    /// help until someone makes room.
    Exhausted(anyhow::Error),
    /// 70: a bug.
    Internal(anyhow::Error),
    /// The command's own document (text or JSON) already says what failed: exit with the inner failure's code
    /// and print nothing more, so that a failure is told once (an evaluated skill that fails prints its outcome,
    /// not an error).
    Shown(Box<Failure>),
}

impl Failure {
    /// A failure that the document the command printed explains.
    pub fn shown(inner: Failure) -> Failure {
        Failure::Shown(Box::new(inner))
    }

    fn code(&self) -> u8 {
        match self {
            Failure::Shown(inner) => inner.code(),
            Failure::Failed(_) => 1,
            Failure::BadInput(_) | Failure::BadCell(_) => 2,
            Failure::Unreachable(_) => 3,
            Failure::Refused(_) => 4,
            Failure::Exhausted(_) => EXHAUSTED,
            Failure::Internal(_) => 70,
        }
    }

    /// Prints the failure (on stderr; with `--format json` also as a document on stdout) and gives its exit code.
    pub fn report(&self, global: &Global) -> ExitCode {
        let message = match self {
            Failure::Shown(_) => return ExitCode::from(self.code()),
            Failure::Failed(e)
            | Failure::BadInput(e)
            | Failure::Unreachable(e)
            | Failure::Refused(e)
            | Failure::Exhausted(e)
            | Failure::Internal(e) => format!("{e:#}"),
            Failure::BadCell(e) => e.to_string(),
        };
        // The error is told on a stderr that may be a file on a full disk: a line that cannot be written is lost,
        // and the exit code still says what happened.
        let mut stderr = std::io::stderr();
        let _ = writeln!(stderr, "error: {message}");
        if let Failure::Internal(_) = self {
            let _ = writeln!(stderr, "this is a bug in twinplan: please report it with the command that caused it");
        }
        if global.format == Format::Json {
            let diagnostics: Vec<_> = match self {
                Failure::BadCell(e) => e
                    .diagnostics()
                    .iter()
                    .map(|d| {
                        json!({"file": d.file, "line": d.line, "column": d.column, "field": d.field,
                               "message": d.message})
                    })
                    .collect(),
                _ => Vec::new(),
            };
            let doc = json!({"error": message, "exit_code": self.code(), "diagnostics": diagnostics});
            // A reader that went away ends the command by SIGPIPE, as every print does; a full disk loses the
            // document, and the exit code still says what failed.
            if let Err(e) = writeln!(std::io::stdout(), "{doc}")
                && e.kind() == std::io::ErrorKind::BrokenPipe
            {
                end_on_broken_pipe();
            }
        }
        ExitCode::from(self.code())
    }
}

/// The exit status of a process that ran out of a resource (docs/codes.md); `run` does not restart a role that
/// ends with it.
pub const EXHAUSTED: u8 = 5;

/// Whether the environment forbids the access: permissions, an immutable file (EPERM), a read-only file system.
pub fn is_refused_by_the_environment(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem)
}

/// Whether `e` comes of a resource that ran out: a full disk or quota, a file grown past its limit, no memory, no
/// file descriptor left.
pub fn is_exhaustion(e: &std::io::Error) -> bool {
    use rustix::io::Errno;
    Errno::from_io_error(e).is_some_and(|n| {
        matches!(n, Errno::NOSPC | Errno::DQUOT | Errno::FBIG | Errno::NOMEM | Errno::MFILE | Errno::NFILE)
    })
}

impl Failure {
    /// A failure the program did not expect: a resource that ran out somewhere under it (exit 5) or a bug (70).
    /// A failure the program did not expect: a resource that ran out somewhere under it (exit 5), a file the
    /// environment will not let it write (an immutable file, a read-only file system, another user's file: exit 2),
    /// or a bug (70).
    pub fn unexpected(e: anyhow::Error) -> Failure {
        let io = |test: fn(&std::io::Error) -> bool| {
            e.chain().any(|cause| cause.downcast_ref::<std::io::Error>().is_some_and(test))
        };
        if io(is_exhaustion) {
            Failure::Exhausted(e)
        } else if io(is_refused_by_the_environment) {
            Failure::BadInput(
                e.context("the environment refused it (permissions, an immutable file, a read-only file system)"),
            )
        } else {
            Failure::Internal(e)
        }
    }

    /// An iceoryx2 service that failed: one the environment refuses (another Unix user's services: exit 2), one that
    /// another live process of this prefix already holds (exit 4), or `None` for a service failing otherwise.
    /// A failure of iceoryx2 that the environment caused (another user's services, a prefix in use), from any error
    /// that names it; otherwise a bug.
    pub fn of_environment(e: &dyn std::fmt::Display) -> Failure {
        let text = e.to_string();
        if text.contains("InsufficientPermissions") || text.contains("PermissionDenied") {
            return Failure::BadInput(anyhow::anyhow!(
                "{text}: its files belong to another Unix user (run as the process set's user, or with another prefix)"
            ));
        }
        if text.contains("ExceedsMaxSupported") {
            return Failure::Refused(anyhow::anyhow!("{text}: another live process on this prefix already holds it"));
        }
        Failure::Internal(anyhow::anyhow!("{text}"))
    }

    pub fn of_service(e: &ServiceError) -> Option<Failure> {
        if e.why.contains("InsufficientPermissions") || e.why.contains("PermissionDenied") {
            return Some(Failure::BadInput(anyhow::anyhow!(
                "{e}: its files belong to another Unix user (run as the process set's user, or with another prefix)"
            )));
        }
        if e.why.contains("ExceedsMaxSupported") {
            return Some(Failure::Refused(anyhow::anyhow!(
                "{e}: another live process on this prefix already holds it (a second planner or `run` on the same prefix?)"
            )));
        }
        None
    }
}

/// A reader that went away (`twinplan check | head -1`) ends the command as it ends `yes`: by SIGPIPE, quietly (a
/// shell reports 141), never with a panic. Rust ignores SIGPIPE, so a write to a closed pipe fails with EPIPE and
/// `println!` panics; this hook, installed first thing in `main`, recognises that panic and ends the process by
/// SIGPIPE's default action instead. Every other panic goes on to the hook before it.
pub fn quiet_on_broken_pipe() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message =
            payload.downcast_ref::<&str>().copied().or_else(|| payload.downcast_ref::<String>().map(String::as_str));
        let message = message.unwrap_or("");
        // std's message for a failed print: "failed printing to stdout: Broken pipe (os error 32)".
        if message.starts_with("failed printing to std") && message.contains("(os error 32)") {
            end_on_broken_pipe();
        }
        // A print to a file on a full disk: the output is lost, which the exit status says; no panic report, which
        // could not be written either.
        if message.starts_with("failed printing to std")
            && [rustix::io::Errno::NOSPC, rustix::io::Errno::DQUOT, rustix::io::Errno::FBIG]
                .iter()
                .any(|n| message.contains(&format!("(os error {})", n.raw_os_error())))
        {
            let _ = writeln!(std::io::stderr(), "error: the output could not be written: {message}");
            std::process::exit(i32::from(EXHAUSTED));
        }
        previous(info)
    }));
}

/// Ends the process as SIGPIPE's default action does.
pub fn end_on_broken_pipe() -> ! {
    let _ = signal_hook::low_level::emulate_default_handler(signal_hook::consts::SIGPIPE);
    // Only reached if the signal could not be raised: the status a shell gives a process SIGPIPE ended.
    std::process::exit(141)
}

/// A failed write of a command's output: a reader that went away ends the process quietly, anything else is a
/// failure.
pub fn output_error(e: std::io::Error) -> Failure {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        end_on_broken_pipe();
    }
    Failure::Failed(anyhow::anyhow!("cannot write the output: {e}"))
}

impl From<CellError> for Failure {
    fn from(e: CellError) -> Failure {
        match e {
            CellError::Read { .. } | CellError::Invalid { .. } => Failure::BadCell(e),
        }
    }
}

/// A command line clap could not take (or a request for help or the version). With `--format json` among the
/// arguments, an error is one JSON error document, as every other failure is; help and version print as text.
pub fn argument_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    let wants_json = {
        let args: Vec<String> = std::env::args().collect();
        args.iter().any(|a| a == "--format=json") || args.windows(2).any(|w| w[0] == "--format" && w[1] == "json")
    };
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) || !wants_json {
        e.exit()
    }
    // clap's rendering without its usage block: the first paragraph says what is wrong, on one line. It may run over
    // several lines (the missing arguments are listed under "were not provided:"), so it ends at the blank line.
    let rendered = e.render().to_string();
    let message = rendered
        .lines()
        .take_while(|line| !line.trim().is_empty())
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" ")
        .trim_start_matches("error: ")
        .to_string();
    println!("{}", json!({"error": message, "exit_code": 2, "diagnostics": []}));
    eprintln!("error: {message}");
    ExitCode::from(2)
}
