//! The exit codes of CONTRACT.md, decided in one place.

use std::process::ExitCode;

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
    /// 70: a bug.
    Internal(anyhow::Error),
}

impl Failure {
    fn code(&self) -> u8 {
        match self {
            Failure::Failed(_) => 1,
            Failure::BadInput(_) | Failure::BadCell(_) => 2,
            Failure::Unreachable(_) => 3,
            Failure::Refused(_) => 4,
            Failure::Internal(_) => 70,
        }
    }

    /// Prints the failure (on stderr; with `--format json` also as a document on stdout) and gives its exit code.
    pub fn report(&self, global: &Global) -> ExitCode {
        let message = match self {
            Failure::Failed(e)
            | Failure::BadInput(e)
            | Failure::Unreachable(e)
            | Failure::Refused(e)
            | Failure::Internal(e) => format!("{e:#}"),
            Failure::BadCell(e) => e.to_string(),
        };
        eprintln!("error: {message}");
        if let Failure::Internal(_) = self {
            eprintln!("this is a bug in twinplan: please report it with the command that caused it");
        }
        // A failed operation has already printed its own document; the others print an error document.
        if global.format == Format::Json && !matches!(self, Failure::Failed(_)) {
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
            println!("{doc}");
        }
        ExitCode::from(self.code())
    }
}

impl From<CellError> for Failure {
    fn from(e: CellError) -> Failure {
        match e {
            CellError::Read { .. } | CellError::Invalid { .. } => Failure::BadCell(e),
        }
    }
}
