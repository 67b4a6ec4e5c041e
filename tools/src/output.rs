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

/// A list for people: the items joined by ", ", or `none` when there are none (never Rust's `["a", "b"]`).
pub fn listed<S: AsRef<str>>(items: impl IntoIterator<Item = S>, none: &str) -> String {
    let items: Vec<S> = items.into_iter().collect();
    if items.is_empty() {
        return none.to_string();
    }
    items.iter().map(AsRef::as_ref).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::listed;

    #[test]
    fn a_list_reads_as_words() {
        assert_eq!(listed(["faceplate_bottom", "shaft"], "nothing"), "faceplate_bottom, shaft");
        assert_eq!(listed(Vec::<String>::new(), "nothing"), "nothing");
        assert_eq!(listed([0u32, 1000].map(|u| u.to_string()), "none"), "0, 1000");
    }
}
