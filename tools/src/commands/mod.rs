//! One module per subcommand: glue between the command line and the crates that do the work.

pub mod check;

use ipc_types::cell::{LoadedCell, builtin};

use crate::cli::Global;
use crate::exit::Failure;

/// The cell named by `--cell` (or `TWINPLAN_CELL`), else the built-in reference cell.
pub fn load_cell(global: &Global) -> Result<(LoadedCell, String), Failure> {
    match &global.cell {
        Some(path) => Ok((ipc_types::cell::load(path)?, path.display().to_string())),
        None => Ok((builtin::cranfield()?, builtin::CRANFIELD_ORIGIN.to_string())),
    }
}
