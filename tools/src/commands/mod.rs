//! One module per subcommand: glue between the command line and the crates that do the work.

pub mod bridge;
pub mod check;
pub mod completions;
pub mod controller_sim;
pub mod eval;
pub mod exec_skill;
pub mod experiment;
pub mod feasibility;
pub mod figures;
pub mod gen_cell;
pub mod install;
pub mod journal;
pub mod operator;
pub mod planner;
pub mod report;
pub mod run;
pub mod sim;
pub mod sweep;
pub mod teach;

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

/// Parses a comma-separated list of part names (empty string: none) into ids, in the order given.
pub fn part_list(cell: &ipc_types::Cell, list: &str, option: &str) -> Result<Vec<ipc_types::PartId>, Failure> {
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|name| {
            cell.part_id(name).ok_or_else(|| {
                let known: Vec<&str> = cell.parts.iter().map(|p| p.name.as_str()).collect();
                Failure::BadInput(anyhow::anyhow!(
                    "{option}: there is no part called {name:?} in cell {} (parts: {})",
                    cell.name,
                    known.join(", ")
                ))
            })
        })
        .collect()
}
