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
pub mod optimum;
pub mod planner;
pub mod report;
pub mod run;
pub mod runs;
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

/// Where a data folder keeps the cell its run learned (`cell.toml` and the meshes it names): `report` reads it
/// from there, so a run's folder explains itself wherever it is copied.
pub const KEPT_CELL: &str = "cell";

/// Keeps the cell of `global` in `data/cell/` (the file and its meshes), replacing an older copy whole.
/// Holds `NAME.lock` beside the prefix's services for the caller's life: one `role` (a planner, a bridge, a
/// simulator instance) per prefix, whatever its data folder. A second is refused (exit 4) naming the holder's pid.
pub fn hold_prefix_lock(
    global: &Global,
    ipc_root: Option<&str>,
    name: &str,
    role: &'static str,
) -> Result<ipc_services::data_lock::FolderLock, Failure> {
    let path = ipc_services::open::root_folder(ipc_root).join(format!("{}{name}.lock", global.ipc_prefix));
    ipc_services::data_lock::lock(&path, role).map_err(|e| match e {
        ipc_services::data_lock::LockError::Held { holder, .. } => Failure::Refused(anyhow::anyhow!(
            "another {role} (pid {}) runs on the prefix {:?} ({}): one {role} per prefix",
            holder.map_or("not yet written".to_string(), |p| p.to_string()),
            global.ipc_prefix,
            path.display()
        )),
        e => Failure::unexpected(anyhow::anyhow!(e)),
    })
}

pub fn keep_cell(global: &Global, cell: &ipc_types::Cell, data: &std::path::Path) -> Result<(), Failure> {
    let failed =
        |what: &str, e: std::io::Error| Failure::Failed(anyhow::anyhow!("cannot keep the cell in {what}: {e}"));
    let kept = data.join(KEPT_CELL);
    let aside = data.join(format!("{KEPT_CELL}.new"));
    let _ = std::fs::remove_dir_all(&aside);
    std::fs::create_dir_all(&aside).map_err(|e| failed(&aside.display().to_string(), e))?;
    let (text, folder) = match &global.cell {
        Some(path) => (
            std::fs::read_to_string(path).map_err(|e| failed(&path.display().to_string(), e))?,
            path.parent().map(std::path::Path::to_path_buf).unwrap_or_default(),
        ),
        None => (builtin::CRANFIELD_TOML.to_string(), std::path::PathBuf::new()),
    };
    std::fs::write(aside.join("cell.toml"), text).map_err(|e| failed(&aside.display().to_string(), e))?;
    for source in cell.mesh_sources() {
        let to = aside.join(source);
        if let Some(dir) = to.parent() {
            std::fs::create_dir_all(dir).map_err(|e| failed(&dir.display().to_string(), e))?;
        }
        std::fs::copy(folder.join(source), &to).map_err(|e| failed(&to.display().to_string(), e))?;
    }
    let _ = std::fs::remove_dir_all(&kept);
    std::fs::rename(&aside, &kept).map_err(|e| failed(&kept.display().to_string(), e))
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
