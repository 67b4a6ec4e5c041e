//! The reference cell compiled into every binary, so that `twinplan run` works with no arguments anywhere.

use std::path::Path;

use super::{CellError, Embedded, LoadedCell, parse};

/// `cells/cranfield/cell.toml`, as it was when this binary was built.
pub const CRANFIELD_TOML: &str = include_str!("../../../../cells/cranfield/cell.toml");

/// Files the reference cell names (it uses no meshes).
const CRANFIELD_FILES: Embedded = Embedded(&[]);

/// The name diagnostics and reports give the embedded file.
pub const CRANFIELD_ORIGIN: &str = "<built-in>/cells/cranfield/cell.toml";

/// The Cranfield reference cell.
pub fn cranfield() -> Result<LoadedCell, CellError> {
    parse(CRANFIELD_TOML, Path::new(CRANFIELD_ORIGIN), &CRANFIELD_FILES)
}

/// The simulation settings of the reference cell, in cell-file syntax, for generated and test cells.
pub const STANDARD_SIMULATION_TOML: &str = r#"[limits]
segment_time = 10.0
settle_time = 1.5

[simulation]
steps_per_second = 240.0
length_unit = 0.01
solver_iterations = 8
gravity = [0.0, 0.0, -9.81]

"#;

/// The reference cell's gripper (a 60 mm parallel gripper with 45 mm fingers), in cell-file syntax, for generated
/// and test cells.
pub const STANDARD_GRIPPER_TOML: &str = r#"[gripper]
name = "parallel gripper, 60 mm stroke, 45 mm fingers"
open_width = 0.060
closed_width = 0.0
actuation_time = 0.35
tool_point = { position = [0.0, 0.0, 0.175] }
finger = { size = [0.020, 0.008, 0.045], tip = 0.0 }
[gripper.palm]
shape = { type = "compound", children = [
  { shape = { type = "box", size = [0.040, 0.090, 0.030] }, pose = { position = [0.0, 0.0, -0.060] } },
  { shape = { type = "cylinder", radius = 0.035, height = 0.055 }, pose = { position = [0.0, 0.0, -0.1025] } },
] }
"#;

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
