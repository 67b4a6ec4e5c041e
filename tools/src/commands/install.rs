//! `twinplan install --root DIR`: stages the cell PC's installation under DIR (a package's build root, or `/`):
//! the binary, the systemd units, the sysusers.d and tmpfiles.d snippets, the configuration and the cell, and the
//! state folder. Existing configuration and cell files are kept: an installation never overwrites what an
//! integrator wrote.

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use serde::Serialize;

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, InstallArgs};
use crate::exit::Failure;
use crate::output::emit;

/// Every file of `deploy/`, embedded so that the binary can install itself.
const FILES: &[(&str, &str, u32)] = &[
    ("usr/lib/systemd/system/twinplan.target", include_str!("../../../deploy/systemd/twinplan.target"), 0o644),
    (
        "usr/lib/systemd/system/twinplan-planner.service",
        include_str!("../../../deploy/systemd/twinplan-planner.service"),
        0o644,
    ),
    (
        "usr/lib/systemd/system/twinplan-bridge.service",
        include_str!("../../../deploy/systemd/twinplan-bridge.service"),
        0o644,
    ),
    (
        "usr/lib/systemd/system/twinplan-sim@.service",
        include_str!("../../../deploy/systemd/twinplan-sim@.service"),
        0o644,
    ),
    ("usr/lib/sysusers.d/twinplan.conf", include_str!("../../../deploy/sysusers.d/twinplan.conf"), 0o644),
    ("usr/lib/tmpfiles.d/twinplan.conf", include_str!("../../../deploy/tmpfiles.d/twinplan.conf"), 0o644),
];

const ENV_FILE: (&str, &str) = ("etc/twinplan/twinplan.env", include_str!("../../../deploy/twinplan.env"));

#[derive(Debug, Serialize)]
struct Installed {
    root: String,
    written: Vec<String>,
    kept: Vec<String>,
}

fn write(path: &Path, bytes: &[u8], mode: u32) -> anyhow::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let aside = path.with_extension("twinplan-new");
    std::fs::write(&aside, bytes).with_context(|| format!("cannot write {}", aside.display()))?;
    std::fs::set_permissions(&aside, std::fs::Permissions::from_mode(mode))
        .with_context(|| format!("cannot set the mode of {}", aside.display()))?;
    std::fs::rename(&aside, path).with_context(|| format!("cannot put {} in place", path.display()))
}

/// Copies the files of `from` (recursively, the cell file itself aside) into `to`, keeping what is there.
fn copy_beside(
    from: &Path,
    to: &Path,
    cell: Option<&Path>,
    written: &mut Vec<String>,
    kept: &mut Vec<String>,
) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(from).with_context(|| format!("cannot read {}", from.display()))? {
        let path = entry?.path();
        let target = to.join(path.file_name().unwrap_or_default());
        if path.is_dir() {
            copy_beside(&path, &target, cell, written, kept)?;
        } else if Some(path.as_path()) != cell {
            if target.exists() {
                kept.push(target.display().to_string());
            } else {
                let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
                write(&target, &bytes, 0o644)?;
                written.push(target.display().to_string());
            }
        }
    }
    Ok(())
}

pub fn run(global: &Global, args: &InstallArgs) -> Outcome {
    // The cell must load before it is installed.
    let (loaded, _) = load_cell(global)?;
    let root = &args.root;
    let failed = |e: anyhow::Error| Failure::Failed(e);
    let mut written = Vec::new();
    let mut kept = Vec::new();
    let binary = std::env::current_exe().context("cannot find this binary").map_err(failed)?;
    let bytes = std::fs::read(&binary).with_context(|| format!("cannot read {}", binary.display())).map_err(failed)?;
    let target = root.join("usr/bin/twinplan");
    write(&target, &bytes, 0o755).map_err(failed)?;
    written.push(target.display().to_string());
    for (rel, text, mode) in FILES {
        let path = root.join(rel);
        write(&path, text.as_bytes(), *mode).map_err(failed)?;
        written.push(path.display().to_string());
    }
    // The integrator's files: the configuration and the cell, only where there are none yet.
    let cell_text = match &global.cell {
        Some(path) => std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))
            .map_err(|e| Failure::BadInput(anyhow!(e)))?,
        None => ipc_types::cell::builtin::CRANFIELD_TOML.to_string(),
    };
    let _ = &loaded;
    // A cell's meshes are named relative to its file: the folder around it comes along.
    if let Some(dir) = global.cell.as_ref().and_then(|c| c.parent()).filter(|d| !d.as_os_str().is_empty()) {
        copy_beside(dir, &root.join("etc/twinplan"), global.cell.as_deref(), &mut written, &mut kept)
            .map_err(failed)?;
    }
    for (rel, text, mode) in [(ENV_FILE.0, ENV_FILE.1, 0o644), ("etc/twinplan/cell.toml", cell_text.as_str(), 0o644)] {
        let path: PathBuf = root.join(rel);
        if path.exists() {
            kept.push(path.display().to_string());
        } else {
            write(&path, text.as_bytes(), mode).map_err(failed)?;
            written.push(path.display().to_string());
        }
    }
    // Completions and man pages, generated from this binary's own command line.
    let mut generated: Vec<(String, Vec<u8>)> = crate::manuals::SHELLS
        .iter()
        .map(|(shell, rel)| (rel.to_string(), crate::manuals::completion(*shell)))
        .collect();
    let pages = crate::manuals::man_pages().context("cannot render the man pages").map_err(failed)?;
    generated.extend(pages.into_iter().map(|(name, roff)| (format!("usr/share/man/man1/{name}"), roff)));
    for (rel, bytes) in generated {
        let path = root.join(rel);
        write(&path, &bytes, 0o644).map_err(failed)?;
        written.push(path.display().to_string());
    }
    let state = root.join("var/lib/twinplan");
    std::fs::create_dir_all(&state).with_context(|| format!("cannot create {}", state.display())).map_err(failed)?;
    let doc = Installed { root: root.display().to_string(), written, kept };
    emit(global, &doc, |d| {
        println!("staged twinplan under {}", d.root);
        for f in &d.written {
            println!("  wrote {f}");
        }
        for f in &d.kept {
            println!("  kept  {f} (already there)");
        }
        println!(
            "then: systemd-sysusers, systemd-tmpfiles --create, systemctl daemon-reload, systemctl enable --now twinplan.target"
        );
    })
}
