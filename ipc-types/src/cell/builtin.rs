//! The reference cell compiled into every binary, so that `twinplan run` works with no arguments anywhere.

use std::path::Path;

use super::{CellError, Embedded, LoadedCell, parse};

/// `cells/cranfield/cell.toml`, as it was when this binary was built.
pub const CRANFIELD_TOML: &str = include_str!("../../../cells/cranfield/cell.toml");

/// Files the reference cell names (it uses no meshes).
const CRANFIELD_FILES: Embedded = Embedded(&[]);

/// The name diagnostics and reports give the embedded file.
pub const CRANFIELD_ORIGIN: &str = "<built-in>/cells/cranfield/cell.toml";

/// The Cranfield reference cell.
pub fn cranfield() -> Result<LoadedCell, CellError> {
    parse(CRANFIELD_TOML, Path::new(CRANFIELD_ORIGIN), &CRANFIELD_FILES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_cell_loads_with_nine_parts() {
        let loaded = cranfield().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(loaded.cell.parts.len(), 9);
        assert_eq!(loaded.cell.name, "cranfield");
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    }
}
