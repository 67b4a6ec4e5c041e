//! Printing results: one JSON document on stdout with `--format json`, readable text otherwise.

use serde::Serialize;

use crate::cli::{Format, Global};
use crate::exit::Failure;

/// Prints `doc` as JSON, or calls `text` to print it for people.
pub fn emit<T: Serialize>(global: &Global, doc: &T, text: impl FnOnce(&T)) -> Result<(), Failure> {
    match global.format {
        Format::Json => {
            let rendered = serde_json::to_string_pretty(doc).map_err(|e| Failure::Internal(e.into()))?;
            println!("{rendered}");
        }
        Format::Text => text(doc),
    }
    Ok(())
}
