//! `twinplan gen-cell KIND --out DIR`: one of `cell_gen`'s generated cells, its options checked, its text validated
//! like any cell file before it is written; beside the cell the command prints (never writes into the cell) the
//! precedences that the physics of the generated geometry implies, so that a test can hold the twin's map against
//! them.

use std::path::Path;

use anyhow::{Context, anyhow};
use cell_gen::{Coupled, MAX_COUPLED_PARTS, MAX_STRUCTURED_PARTS, MIN_COUPLED_PARTS, Precedence};
use serde::Serialize;

use crate::Outcome;
use crate::cli::{GenCellArgs, GeneratedCell, Global};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct GenReport {
    cell: String,
    path: String,
    parts: usize,
    fingerprint: String,
    groups: Vec<Vec<String>>,
    precedences: Vec<Precedence>,
}

pub fn run(global: &Global, args: &GenCellArgs) -> Outcome {
    let generated = match args.kind {
        GeneratedCell::Pegboard => {
            refuse(args.parts.is_some(), "--parts", "pegboard", "--pegs")?;
            refuse(args.seed.is_some(), "--seed", "pegboard", "--pegs")?;
            refuse(args.rows.is_some(), "--rows", "pegboard", "--pegs")?;
            let pegs = args.pegs.ok_or_else(|| {
                Failure::BadInput(anyhow!("a pegboard needs --pegs K: how many pegs, between 1 and 62"))
            })?;
            if !(1..=62).contains(&pegs) {
                return Err(Failure::BadInput(anyhow!("--pegs must be between 1 and 62, got {pegs}")));
            }
            cell_gen::pegboard_cell(pegs)
        }
        GeneratedCell::Structured => {
            refuse(args.pegs.is_some(), "--pegs", "structured", "--parts")?;
            refuse(args.rows.is_some(), "--rows", "structured", "--parts")?;
            let parts = args.parts.ok_or_else(|| {
                Failure::BadInput(anyhow!(
                    "a structured cell needs --parts N: how many parts, between 1 and {MAX_STRUCTURED_PARTS}"
                ))
            })?;
            if !(1..=MAX_STRUCTURED_PARTS).contains(&parts) {
                return Err(Failure::BadInput(anyhow!(
                    "--parts must be between 1 and {MAX_STRUCTURED_PARTS} (the structured kind is laid out for at \
                     most {MAX_STRUCTURED_PARTS}), got {parts}"
                )));
            }
            cell_gen::structured(parts, args.seed.unwrap_or(0))
        }
        GeneratedCell::Bridged | GeneratedCell::Capped | GeneratedCell::Housed | GeneratedCell::Grid => {
            let (kind, name, row) = match args.kind {
                GeneratedCell::Capped => (Coupled::Capped, "capped", "a row"),
                GeneratedCell::Housed => (Coupled::Housed, "housed", "a row"),
                GeneratedCell::Grid => (Coupled::Grid, "grid", "a grid"),
                _ => (Coupled::Bridged, "bridged", "a row"),
            };
            refuse(args.pegs.is_some(), "--pegs", name, "--parts")?;
            let parts = args.parts.ok_or_else(|| {
                Failure::BadInput(anyhow!(
                    "a {name} cell needs --parts N: how many parts, between {MIN_COUPLED_PARTS} and \
                     {MAX_COUPLED_PARTS}"
                ))
            })?;
            if !(MIN_COUPLED_PARTS..=MAX_COUPLED_PARTS).contains(&parts) {
                return Err(Failure::BadInput(anyhow!(
                    "--parts must be between {MIN_COUPLED_PARTS} (fewer do not chain into one another) and \
                     {MAX_COUPLED_PARTS} (a cell has at most {MAX_COUPLED_PARTS} parts, one bit each of an assembly \
                     state), got {parts}"
                )));
            }
            let rows = args.rows.unwrap_or_else(|| cell_gen::default_rows(kind, parts));
            let most = parts / MIN_COUPLED_PARTS;
            if !(1..=most).contains(&rows) {
                return Err(Failure::BadInput(anyhow!(
                    "--rows must be between 1 and {most} for {parts} parts ({row} has at least \
                     {MIN_COUPLED_PARTS}), got {rows}"
                )));
            }
            cell_gen::coupled(kind, parts, rows, args.seed.unwrap_or(0))
        }
    };
    let path = args.out.join("cell.toml");
    // The generator's output must be a valid cell: a failure here is a bug in the generator.
    let loaded = ipc_types::cell::parse(&generated.text, &path, &ipc_types::cell::Embedded(&[]))
        .map_err(|e| Failure::Internal(anyhow!("the generated cell is not a valid cell:\n{e}")))?;
    write(&args.out, &path, &generated.text).map_err(Failure::Failed)?;
    let report = GenReport {
        cell: loaded.cell.name.clone(),
        path: path.display().to_string(),
        parts: loaded.cell.part_count(),
        fingerprint: loaded.cell.fingerprint.hex16(),
        groups: generated.groups,
        precedences: generated.precedences,
    };
    emit(global, &report, |r| {
        println!(
            "wrote {} ({} parts in {} groups, {} precedences) to {}",
            r.cell,
            r.parts,
            r.groups.len(),
            r.precedences.len(),
            r.path
        )
    })
}

/// A flag that the kind does not take is refused rather than ignored: the cell would not be the one asked for.
fn refuse(given: bool, flag: &str, kind: &str, instead: &str) -> Result<(), Failure> {
    if given {
        return Err(Failure::BadInput(anyhow!("{flag} is not an option of a {kind} cell (it takes {instead})")));
    }
    Ok(())
}

fn write(dir: &Path, path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}
