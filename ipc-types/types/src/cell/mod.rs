//! The cell model: one TOML file describes a robot cell, and every process loads it the same way.
//!
//! Loading is three steps: parse the text once into toml's spanned tree (syntax errors stop here), deserialize
//! that tree into the file schema (`file`: unknown, missing and mistyped fields stop here), then `validate` it into
//! the model (`model`) while collecting every semantic finding with its line and field. Fingerprints are computed
//! last, from the model, so they name what the file means rather than how it is written.

pub mod builtin;
mod checker;
mod diagnostic;
mod file;
mod fingerprint;
mod locate;
mod mesh;
mod model;
mod plausible;
pub mod pose;
mod validate;

use std::io;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::de::DeTable;

pub use diagnostic::{CellError, Diagnostic};
pub use model::Fingerprint;
pub use model::*;

use checker::Checker;
use diagnostic::line_column;
use locate::Document;
use validate::validate;

/// Where the files a cell names (meshes) are found, relative to the cell file.
pub trait CellFiles {
    fn read(&self, relative: &str) -> io::Result<Vec<u8>>;
}

/// Files next to a cell file on disk.
#[derive(Debug, Clone)]
pub struct Directory(pub PathBuf);

impl CellFiles for Directory {
    fn read(&self, relative: &str) -> io::Result<Vec<u8>> {
        read_bounded(&self.0.join(relative), MAX_MESH_BYTES)
    }
}

/// The largest cell file read: far beyond any cell (64 parts), small enough that a path to an endless file
/// (`/dev/zero`, a pipe) is refused rather than read until memory runs out.
pub const MAX_CELL_BYTES: u64 = 4 << 20;
/// The largest mesh file read: a fine STL of a few hundred thousand triangles.
pub const MAX_MESH_BYTES: u64 = 64 << 20;

/// The contents of `path`, or an error (`InvalidData`, naming the bound) when it holds more than `limit` bytes; at
/// most `limit + 1` bytes are ever read, whatever the file is.
pub fn read_bounded(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than the {} MiB a file of a cell may hold", limit >> 20),
        ));
    }
    Ok(bytes)
}

/// Files compiled into the binary, as `(relative path, contents)`.
#[derive(Debug, Clone, Copy)]
pub struct Embedded(pub &'static [(&'static str, &'static [u8])]);

impl CellFiles for Embedded {
    fn read(&self, relative: &str) -> io::Result<Vec<u8>> {
        self.0
            .iter()
            .find(|(name, _)| *name == relative)
            .map(|(_, bytes)| bytes.to_vec())
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "not among the embedded cell files"))
    }
}

/// A valid cell and the warnings `check` shows (a waypoint out of reach is allowed, but worth saying).
#[derive(Debug, Clone)]
pub struct LoadedCell {
    pub cell: Cell,
    pub warnings: Vec<Diagnostic>,
}

/// Loads and validates the cell file at `path`, with meshes relative to its folder.
pub fn load(path: &Path) -> Result<LoadedCell, CellError> {
    let read = |source| CellError::Read { path: path.to_path_buf(), source };
    let bytes = read_bounded(path, MAX_CELL_BYTES).map_err(read)?;
    let text = String::from_utf8(bytes).map_err(|e| read(io::Error::new(io::ErrorKind::InvalidData, e)))?;
    let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse(&text, path, &Directory(folder))
}

/// Parses and validates cell text; `origin` names it in diagnostics, `files` supplies the meshes it names.
pub fn parse(text: &str, origin: &Path, files: &dyn CellFiles) -> Result<LoadedCell, CellError> {
    let at = |offset: usize, field: String, message: String| {
        let (line, column) = line_column(text, offset);
        CellError::Invalid {
            diagnostics: vec![Diagnostic { file: origin.to_path_buf(), line, column, field, message }],
        }
    };
    let tree = DeTable::parse(text).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        at(offset, String::new(), format!("TOML syntax error: {}", e.message()))
    })?;
    let doc = Document::new(tree.clone());
    let file = file::CellFile::deserialize(toml::de::Deserializer::from(tree)).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        let mut field = doc.path_at(offset);
        // A missing field (and a shape's field of another type) is pointed at the table that lacks (or holds) it:
        // name the field itself, as every other finding does.
        let named = ["missing field `", "unknown field `"]
            .iter()
            .find_map(|prefix| e.message().strip_prefix(prefix).and_then(|rest| rest.split('`').next()));
        if let Some(name) = named
            && field.rsplit('.').next() != Some(name)
        {
            if !field.is_empty() {
                field.push('.');
            }
            field.push_str(name);
        }
        at(offset, field, e.message().to_string())
    })?;
    let mut checker =
        Checker { file: origin.to_path_buf(), text, doc: &doc, files, errors: Vec::new(), warnings: Vec::new() };
    let cell = validate(&mut checker, &file);
    match cell {
        Some(mut cell) if checker.errors.is_empty() => {
            cell.fingerprint = fingerprint::outcome_fingerprint(&cell);
            cell.motion_fingerprint = fingerprint::motion_fingerprint(&cell);
            Ok(LoadedCell { cell, warnings: checker.warnings })
        }
        _ => {
            let mut diagnostics = checker.errors;
            diagnostics.sort_by_key(|d| (d.line, d.column));
            Err(CellError::Invalid { diagnostics })
        }
    }
}
