//! `twinplan install --root DIR [--prefix P]`: stages the cell PC's installation under DIR (a package's build
//! root, or `/`): under the prefix (`/usr`, or `/usr/local` for a local install) the binary, the systemd units, the
//! sysusers.d and tmpfiles.d snippets, the reference pages, the man pages and the shell completions; in `/etc` the
//! configuration and the cell. Existing configuration and cell files are kept: an installation never overwrites
//! what an integrator wrote. The state folder `/var/lib/twinplan` is systemd's (`StateDirectory=`), created with
//! the right owner at the first start. `twinplan uninstall` removes what install wrote under the prefix and keeps
//! the configuration and the data.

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

/// The reference pages, installed where the units' `Documentation=` points.
const DOCS: &[(&str, &str)] = &[
    ("README.md", include_str!("../../../README.md")),
    ("commands.md", include_str!("../../../docs/commands.md")),
    ("codes.md", include_str!("../../../docs/codes.md")),
    ("data-folder.md", include_str!("../../../docs/data-folder.md")),
    ("controller.md", include_str!("../../../docs/controller.md")),
    ("ur-protocols.md", include_str!("../../../docs/ur-protocols.md")),
    ("wire.md", include_str!("../../../docs/wire.md")),
];

/// Everything install writes under the prefix, as (path under the root, bytes, mode): one list, so that
/// uninstall removes exactly what install wrote. The units and snippets are written for `/usr`; another prefix is
/// put into their paths.
fn staged(prefix: &Path) -> anyhow::Result<Vec<(PathBuf, Vec<u8>, u32)>> {
    let under = prefix.strip_prefix("/").unwrap_or(prefix).to_path_buf();
    let prefix_text = prefix.display().to_string();
    let relocate = |text: &str| {
        text.replace("/usr/bin/twinplan", &format!("{prefix_text}/bin/twinplan"))
            .replace("file:///usr/share/doc/twinplan", &format!("file://{prefix_text}/share/doc/twinplan"))
    };
    let mut out = Vec::new();
    let binary = std::env::current_exe().context("cannot find this binary")?;
    let bytes = std::fs::read(&binary).with_context(|| format!("cannot read {}", binary.display()))?;
    out.push((under.join("bin/twinplan"), bytes, 0o755));
    for (rel, text, mode) in FILES {
        let rel = rel.strip_prefix("usr/").unwrap_or(rel);
        out.push((under.join(rel), relocate(text).into_bytes(), *mode));
    }
    for (name, text) in DOCS {
        out.push((under.join("share/doc/twinplan").join(name), text.as_bytes().to_vec(), 0o644));
    }
    for (shell, rel) in crate::manuals::SHELLS {
        let rel = rel.strip_prefix("usr/").unwrap_or(rel);
        out.push((under.join(rel), crate::manuals::completion(shell), 0o644));
    }
    for (name, roff) in crate::manuals::man_pages().context("cannot render the man pages")? {
        out.push((under.join("share/man/man1").join(name), roff, 0o644));
    }
    Ok(out)
}

/// The prefix as given: absolute, or refused.
fn prefix(given: &Path) -> Result<&Path, Failure> {
    if given.is_absolute() {
        Ok(given)
    } else {
        Err(Failure::BadInput(anyhow!("--prefix {}: give an absolute path such as /usr/local", given.display())))
    }
}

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
    for (rel, bytes, mode) in staged(prefix(&args.prefix)?).map_err(failed)? {
        let path = root.join(rel);
        write(&path, &bytes, mode).map_err(failed)?;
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

#[derive(Debug, Serialize)]
struct Uninstalled {
    root: String,
    removed: Vec<String>,
    kept: Vec<String>,
}

/// `twinplan uninstall --root DIR [--prefix P]`: removes what install wrote under the prefix; the configuration in
/// `/etc/twinplan` and the data in `/var/lib/twinplan` stay (learned data costs real assemblies).
pub fn uninstall(global: &Global, args: &InstallArgs) -> Outcome {
    let root = &args.root;
    let prefix = prefix(&args.prefix)?;
    let failed = |e: anyhow::Error| Failure::Failed(e);
    let mut removed = Vec::new();
    for (rel, _, _) in staged(prefix).map_err(failed)? {
        let path = root.join(rel);
        match std::fs::remove_file(&path) {
            Ok(()) => removed.push(path.display().to_string()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(failed(anyhow!("cannot remove {}: {e}", path.display()))),
        }
    }
    let _ = std::fs::remove_dir(root.join(prefix.strip_prefix("/").unwrap_or(prefix)).join("share/doc/twinplan"));
    let kept: Vec<String> = ["etc/twinplan", "var/lib/twinplan"]
        .iter()
        .map(|rel| root.join(rel))
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    let doc = Uninstalled { root: root.display().to_string(), removed, kept };
    emit(global, &doc, |d| {
        println!("removed {} files of twinplan under {}", d.removed.len(), d.root);
        for k in &d.kept {
            println!("  kept {k} (configuration and learned data)");
        }
    })
}
