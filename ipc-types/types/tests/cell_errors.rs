//! Every kind of broken cell file is rejected, pointed at the line of the change and named by its field.
//!
//! Each test starts from the reference cell, changes one thing in it, and checks the finding: that the cell is
//! rejected, on which line (computed from the edited text, never written down), for which field, and why.

use std::io;
use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, CellFiles, Diagnostic, Directory, Embedded, LoadedCell};

const ORIGIN: &str = "broken.toml";

// ---------------------------------------------------------------------------------------------------------------
// Editing the reference text.

/// 1-based line of a byte offset.
fn line_at(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

/// The offset of `needle`, which must occur exactly once in `text`.
fn unique(text: &str, needle: &str) -> usize {
    let mut found = text.match_indices(needle).map(|(at, _)| at);
    let Some(at) = found.next() else {
        panic!("{needle:?} is not in the text");
    };
    assert!(found.next().is_none(), "{needle:?} occurs more than once");
    at
}

/// The offset of the first `needle` after the unique `anchor` (the anchor itself included).
fn after(text: &str, anchor: &str, needle: &str) -> usize {
    let start = unique(text, anchor);
    match text[start..].find(needle) {
        Some(at) => start + at,
        None => panic!("{needle:?} does not follow {anchor:?}"),
    }
}

/// The offset of the `[[parts]]` header of the part called `name`.
fn part_header(text: &str, name: &str) -> usize {
    let at = unique(text, &format!("name = \"{name}\"\n"));
    match text[..at].rfind("[[parts]]") {
        Some(header) => header,
        None => panic!("part {name:?} has no header"),
    }
}

/// The `[[skills]]` block of the part called `part`, up to and including the `]` that closes its waypoints.
fn skill_block(text: &str, part: &str) -> std::ops::Range<usize> {
    let start = unique(text, &format!("[[skills]]\npart = \"{part}\"\n"));
    match text[start..].find("\n]\n") {
        Some(end) => start..start + end + 3,
        None => panic!("the skill of {part:?} does not end"),
    }
}

/// A changed copy of the reference text, and where in it the change is.
struct Edit {
    text: String,
    at: usize,
}

impl Edit {
    /// Replaces `old`, which must be at `offset` in `text`, by `new`.
    fn replace(text: &str, offset: usize, old: &str, new: &str) -> Edit {
        assert!(text[offset..].starts_with(old), "{old:?} is not at offset {offset}");
        Edit { text: format!("{}{new}{}", &text[..offset], &text[offset + old.len()..]), at: offset }
    }

    /// Replaces the byte range `range` of `text` by `new`.
    fn splice(text: &str, range: std::ops::Range<usize>, new: &str) -> Edit {
        Edit { text: format!("{}{new}{}", &text[..range.start], &text[range.end..]), at: range.start }
    }

    /// Inserts `new` at `offset`.
    fn insert(text: &str, offset: usize, new: &str) -> Edit {
        Edit::splice(text, offset..offset, new)
    }

    /// The line the change starts on.
    fn line(&self) -> usize {
        line_at(&self.text, self.at)
    }

    /// The line of the first `needle` at or after the change.
    fn line_of(&self, needle: &str) -> usize {
        match self.text[self.at..].find(needle) {
            Some(i) => line_at(&self.text, self.at + i),
            None => panic!("{needle:?} does not follow the change"),
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Parsing and looking at the findings.

fn parse_with(text: &str, files: &dyn CellFiles) -> Result<LoadedCell, CellError> {
    cell::parse(text, Path::new(ORIGIN), files)
}

fn render(diagnostics: &[Diagnostic]) -> String {
    let lines: Vec<String> = diagnostics.iter().map(|d| format!("  {d}")).collect();
    lines.join("\n")
}

/// The findings about a cell that must be rejected.
fn rejected_with(text: &str, files: &dyn CellFiles) -> Vec<Diagnostic> {
    match parse_with(text, files) {
        Ok(_) => panic!("the broken cell was accepted"),
        Err(CellError::Invalid { diagnostics }) => {
            assert!(!diagnostics.is_empty(), "rejected without a single finding");
            for d in &diagnostics {
                assert_eq!(d.file, Path::new(ORIGIN), "{d}");
                assert!(d.line >= 1 && d.column >= 1, "no place in the file: {d}");
                assert!(!d.message.is_empty(), "no message: {d}");
            }
            diagnostics
        }
        Err(e) => panic!("expected findings, got {e}"),
    }
}

fn rejected(text: &str) -> Vec<Diagnostic> {
    rejected_with(text, &Embedded(&[]))
}

/// The only finding.
fn only(diagnostics: &[Diagnostic]) -> &Diagnostic {
    assert_eq!(diagnostics.len(), 1, "expected exactly one finding, got:\n{}", render(diagnostics));
    &diagnostics[0]
}

/// The finding about `field`.
fn about<'d>(diagnostics: &'d [Diagnostic], field: &str) -> &'d Diagnostic {
    match diagnostics.iter().find(|d| d.field == field) {
        Some(d) => d,
        None => panic!("no finding about {field:?}, only:\n{}", render(diagnostics)),
    }
}

/// `d` is on `line`, names `field`, and its message says every one of `words`.
fn check(d: &Diagnostic, line: usize, field: &str, words: &[&str]) {
    assert_eq!(d.line, line, "wrong line: {d}");
    assert_eq!(d.field, field, "wrong field: {d}");
    for word in words {
        assert!(d.message.contains(word), "the message does not say {word:?}: {d}");
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Meshes.

/// `path` is `x.obj`-like, written relative to the cell file.
fn mesh_shape(path: &str) -> String {
    format!("shape = {{ type = \"mesh\", path = \"{path}\", scale = 0.001 }}")
}

/// The reference cell with the separator's shape switched to the mesh at `path`.
fn separator_as_mesh(path: &str) -> Edit {
    let start = after(CRANFIELD_TOML, "name = \"separator\"\n", "shape = {");
    let end = start
        + CRANFIELD_TOML[start..].find("] }\n").unwrap_or_else(|| panic!("the separator's shape does not end"))
        + "] }".len();
    Edit::splice(CRANFIELD_TOML, start..end, &mesh_shape(path))
}

/// A folder holding `files`, which the cell file names relative to itself.
fn folder(files: &[(&str, &[u8])]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("no temporary folder: {e}"));
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).unwrap_or_else(|e| panic!("cannot write {name}: {e}"));
    }
    dir
}

fn in_folder(dir: &tempfile::TempDir) -> Directory {
    Directory(dir.path().to_path_buf())
}

const TETRAHEDRON_OBJ: &str = "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";

/// An ASCII STL facet (the normal is not used).
fn facet(vertices: [[f64; 3]; 3]) -> String {
    let mut out = String::from("  facet normal 0 0 0\n    outer loop\n");
    for [x, y, z] in vertices {
        out.push_str(&format!("      vertex {x} {y} {z}\n"));
    }
    out.push_str("    endloop\n  endfacet\n");
    out
}

fn ascii_stl(facets: &[[[f64; 3]; 3]]) -> String {
    let body: String = facets.iter().map(|f| facet(*f)).collect();
    format!("solid test\n{body}endsolid test\n")
}

// ---------------------------------------------------------------------------------------------------------------
// Generated cells.

/// The reference cell with generated parts (and one skill each) added until it has `total` parts.
fn cell_with_parts(total: usize) -> String {
    let mut parts = String::new();
    let mut skills = String::new();
    let mut names = String::new();
    for i in 9..total {
        // Rows of 55 boxes 1 cm apart, 3 cm between rows: all within the robot's reach.
        let x = -0.3 + 0.01 * ((i - 9) % 55) as f64;
        let y = 0.3 - 0.03 * ((i - 9) / 55) as f64;
        parts.push_str(&format!(
            "[[parts]]\nname = \"extra_{i}\"\nmass = 0.01\nfriction = 0.5\nrestitution = 0.0\n\
             colour = \"#123456\"\ninitial = {{ position = [{x}, {y}, 0.0] }}\n\
             goal = {{ position = [{x}, {y}, 0.2] }}\nshape = {{ type = \"box\", size = [0.005, 0.005, 0.005] }}\n\n"
        ));
        skills.push_str(&format!(
            "\n[[skills]]\npart = \"extra_{i}\"\nwaypoints = [\n\
             \x20 {{ position = [{x}, {y}, 0.1], gripper = \"open\" }},\n\
             \x20 {{ position = [{x}, {y}, 0.0025], gripper = \"close\", speed = 0.1, acceleration = 1.0 }},\n\
             \x20 {{ position = [{x}, {y}, 0.2025], gripper = \"open\", speed = 0.1, acceleration = 1.0 }},\n]\n"
        ));
        names.push_str(&format!(" \"extra_{i}\","));
    }
    let with_parts =
        Edit::insert(CRANFIELD_TOML, unique(CRANFIELD_TOML, "# Skills as a worker demonstrates them"), &parts);
    let with_order = Edit::replace(
        &with_parts.text,
        unique(&with_parts.text, "\"faceplate_top\",\n]"),
        "\"faceplate_top\",",
        &format!("\"faceplate_top\",{names}"),
    );
    format!("{}{skills}", with_order.text)
}

// ===============================================================================================================
// The file as written: syntax and schema.

#[test]
fn the_reference_cell_is_valid() {
    let loaded = parse_with(CRANFIELD_TOML, &Embedded(&[])).unwrap();
    assert_eq!(loaded.cell.parts.len(), 9);
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
}

#[test]
fn a_toml_syntax_error_is_rejected_at_its_line_and_column() {
    let offset = after(CRANFIELD_TOML, "name = \"square_peg_right\"\n", "mass = 0.13");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "mass = 0.13", "mass = = 0.13");
    let d = rejected(&edit.text);
    let d = only(&d);
    // Syntax errors come before any tree exists, so they name no field.
    check(d, edit.line(), "", &["TOML syntax error"]);
    assert_eq!(d.column, "mass = =".len(), "the column of the second `=`: {d}");
}

#[test]
fn an_unterminated_string_is_a_syntax_error_at_its_line() {
    let offset = after(CRANFIELD_TOML, "name = \"shaft\"\n", "colour = \"#8d99ae\"");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "colour = \"#8d99ae\"", "colour = \"#8d99ae");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "", &["TOML syntax error", "string"]);
}

#[test]
fn a_missing_field_is_named_at_its_table() {
    let offset = after(CRANFIELD_TOML, "name = \"square_peg_right\"\n", "mass = 0.13\n");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "mass = 0.13\n", "");
    let d = rejected(&edit.text);
    // The field is not there to point at: the finding points at the header of the part that lacks it.
    check(
        only(&d),
        line_at(&edit.text, part_header(&edit.text, "square_peg_right")),
        "parts[2].mass",
        &["missing field `mass`"],
    );
}

#[test]
fn a_missing_field_of_an_inline_table_is_named_at_its_line() {
    let old = "finger = { size = [0.020, 0.008, 0.045], tip = 0.0 }";
    let edit =
        Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "finger = { size = [0.020, 0.008, 0.045] }");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "gripper.finger.tip", &["missing field `tip`"]);
}

#[test]
fn a_missing_top_level_field_is_named() {
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, "format = 1\n"), "format = 1\n", "");
    let d = rejected(&edit.text);
    // The top-level table has no header: the finding points at the start of the file.
    check(only(&d), 1, "format", &["missing field `format`"]);
}

#[test]
fn an_unknown_field_is_rejected() {
    let offset = after(CRANFIELD_TOML, "name = \"square_peg_right\"\n", "mass = 0.13\n") + "mass = 0.13\n".len();
    let edit = Edit::insert(CRANFIELD_TOML, offset, "weight = 0.13\n");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[2].weight", &["unknown field `weight`"]);
}

#[test]
fn an_unknown_field_in_a_waypoint_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"lift\", position = [0.15,", "gripper");
    let edit = Edit::insert(CRANFIELD_TOML, offset, "force = 2.0, ");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[5].waypoints[3].force", &["unknown field `force`"]);
}

#[test]
fn a_value_of_the_wrong_type_is_rejected() {
    let offset = after(CRANFIELD_TOML, "name = \"square_peg_right\"\n", "mass = 0.13");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "mass = 0.13", "mass = \"heavy\"");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[2].mass", &["invalid type", "string", "f64"]);
}

#[test]
fn an_unknown_gripper_action_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"grasp\", position = [0.15,", "\"close\"");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "\"close\"", "\"shut\"");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[5].waypoints[2].gripper", &["unknown variant `shut`"]);
}

// ===============================================================================================================
// Parts and skills.

#[test]
fn a_duplicate_part_name_is_rejected() {
    let old = "name = \"round_peg_right\"";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "name = \"round_peg_left\"");
    let d = rejected(&edit.text);
    // The rename also leaves round_peg_right's skill without a part; the finding about the name is the one here.
    check(
        about(&d, "parts[4].name"),
        edit.line(),
        "parts[4].name",
        &["\"round_peg_left\"", "already used by parts[3]"],
    );
}

#[test]
fn a_part_named_like_a_fixture_is_rejected() {
    let old = "name = \"jig\"";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "name = \"shaft\"");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "fixtures[1].name", &["\"shaft\"", "already used by parts[5]"]);
}

#[test]
fn a_skill_for_an_unknown_part_is_rejected() {
    let old = "part = \"separator\"";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "part = \"spacer\"");
    let d = rejected(&edit.text);
    check(about(&d, "skills[7].part"), edit.line(), "skills[7].part", &["no part called \"spacer\""]);
    // And the separator, whose skill that was, now has none.
    check(
        about(&d, "parts[7]"),
        line_at(&edit.text, part_header(&edit.text, "separator")),
        "parts[7]",
        &["\"separator\" has no skill"],
    );
}

#[test]
fn a_part_without_a_skill_is_rejected() {
    let block = skill_block(CRANFIELD_TOML, "shaft");
    let edit = Edit::splice(CRANFIELD_TOML, block, "");
    let d = rejected(&edit.text);
    // Nothing is left where the skill was: the finding points at the part.
    check(only(&d), line_at(&edit.text, part_header(&edit.text, "shaft")), "parts[5]", &["\"shaft\" has no skill"]);
}

#[test]
fn a_part_with_two_skills_is_rejected() {
    let block = skill_block(CRANFIELD_TOML, "shaft");
    let copy = format!("\n{}", &CRANFIELD_TOML[block]);
    let edit = Edit::insert(CRANFIELD_TOML, CRANFIELD_TOML.len(), &copy);
    let d = rejected(&edit.text);
    check(only(&d), edit.line_of("part = \"shaft\""), "skills[9].part", &["\"shaft\" already has a skill (skills[5])"]);
}

#[test]
fn a_skill_without_a_grasp_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"grasp\", position = [0.15,", "gripper = \"close\"");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "gripper = \"close\"", "gripper = \"keep\"");
    let d = rejected(&edit.text);
    // A grasp that is not there cannot be pointed at: the finding points at the skill's waypoints.
    let waypoints = after(&edit.text, "part = \"shaft\"", "waypoints = [");
    check(only(&d), line_at(&edit.text, waypoints), "skills[5].waypoints", &["no grasp", "gripper = \"close\""]);
}

#[test]
fn a_skill_without_a_release_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"release\", position = [-0.09, 0.0,", "gripper = \"open\"");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "gripper = \"open\"", "gripper = \"keep\"");
    let d = rejected(&edit.text);
    let waypoints = after(&edit.text, "part = \"shaft\"", "waypoints = [");
    check(only(&d), line_at(&edit.text, waypoints), "skills[5].waypoints", &["no release", "\"open\" after the grasp"]);
}

#[test]
fn a_skill_that_grasps_twice_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"lift\", position = [0.15,", "gripper = \"keep\"");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "gripper = \"keep\"", "gripper = \"close\"");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[5].waypoints[3]", &["closes the gripper twice"]);
}

#[test]
fn more_than_128_parts_are_rejected_at_the_129th() {
    let text = cell_with_parts(129);
    let Some((header, _)) = text.match_indices("[[parts]]").nth(128) else {
        panic!("the generated cell does not have 129 parts");
    };
    let d = rejected(&text);
    check(only(&d), line_at(&text, header), "parts[128]", &["at most 128 parts", "128-bit sets", "this one has 129"]);
}

#[test]
fn a_hundred_and_twenty_eight_parts_are_allowed() {
    let loaded = parse_with(&cell_with_parts(128), &Embedded(&[])).unwrap();
    assert_eq!(loaded.cell.parts.len(), 128);
    assert_eq!(loaded.cell.skills.len(), 128);
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
}

// ===============================================================================================================
// The demonstrated order.

#[test]
fn a_demonstrated_order_missing_a_part_is_rejected() {
    let offset = after(CRANFIELD_TOML, "demonstrated_order = [", "\"separator\", ");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "\"separator\", ", "");
    let d = rejected(&edit.text);
    // An absent name cannot be pointed at: the finding points at the list.
    check(
        only(&d),
        line_at(&edit.text, unique(&edit.text, "demonstrated_order = [")),
        "demonstrated_order",
        &["every part once", "missing: separator"],
    );
}

#[test]
fn a_demonstrated_order_naming_a_part_twice_is_rejected() {
    let old = "\"faceplate_top\",\n]";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "\"faceplate_top\", \"shaft\",\n]");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "demonstrated_order[9]", &["\"shaft\" appears twice"]);
}

#[test]
fn a_demonstrated_order_naming_an_unknown_part_is_rejected() {
    let old = "\"faceplate_top\",\n]";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "\"faceplate_top\", \"spacer\",\n]");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "demonstrated_order[9]", &["no part called \"spacer\""]);
}

// ===============================================================================================================
// Numbers and rotations.

#[test]
fn a_nan_is_rejected() {
    let offset = after(CRANFIELD_TOML, "name = \"pendulum\"\n", "mass = 0.05");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "mass = 0.05", "mass = nan");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[6].mass", &["finite", "nan"]);
}

#[test]
fn an_infinity_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"lift\", position = [0.15,", "speed = 0.25");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "speed = 0.25", "speed = inf");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[5].waypoints[3].speed", &["finite", "inf"]);
}

#[test]
fn a_negative_infinity_in_an_array_is_rejected() {
    let old = "gravity = [0.0, 0.0, -9.81]";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "gravity = [0.0, 0.0, -inf]");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "simulation.gravity[2]", &["finite"]);
}

#[test]
fn a_number_too_large_for_a_float_is_rejected() {
    let old = "reach = 0.85";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "reach = 1e400");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "robot.reach", &["overflow"]);
}

#[test]
fn a_zero_quaternion_on_a_goal_is_rejected() {
    let old = "goal = { position = [-0.09, 0.0, 0.042] }";
    let edit = Edit::replace(
        CRANFIELD_TOML,
        unique(CRANFIELD_TOML, old),
        old,
        "goal = { position = [-0.09, 0.0, 0.042], quaternion_wxyz = [0.0, 0.0, 0.0, 0.0] }",
    );
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[6].goal.quaternion_wxyz", &["quaternion is zero"]);
}

#[test]
fn a_zero_quaternion_on_a_waypoint_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"grasp\", position = [0.27,", "rpy_deg = [180.0, 0.0, 90.0]");
    let edit =
        Edit::replace(CRANFIELD_TOML, offset, "rpy_deg = [180.0, 0.0, 90.0]", "quaternion_wxyz = [0.0, 0.0, 0.0, 0.0]");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[7].waypoints[2].quaternion_wxyz", &["quaternion is zero"]);
}

#[test]
fn a_quaternion_that_is_not_unit_is_rejected() {
    let old = "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }";
    let edit = Edit::replace(
        CRANFIELD_TOML,
        unique(CRANFIELD_TOML, old),
        old,
        "home = { position = [0.0, -0.25, 0.40], quaternion_wxyz = [0.0, 2.0, 0.0, 0.0] }",
    );
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "robot.home.quaternion_wxyz", &["norm 2"]);
}

#[test]
fn a_zero_mass_is_rejected() {
    let offset = after(CRANFIELD_TOML, "name = \"pendulum\"\n", "mass = 0.05");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "mass = 0.05", "mass = 0.0");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[6].mass", &["greater than zero", "got 0"]);
}

#[test]
fn a_negative_speed_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"lift\", position = [0.15,", "speed = 0.25");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "speed = 0.25", "speed = -0.25");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[5].waypoints[3].speed", &["greater than zero", "got -0.25"]);
}

#[test]
fn a_zero_acceleration_is_rejected() {
    let offset = after(CRANFIELD_TOML, "label = \"descend\", position = [0.36,", "acceleration = 1.2");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "acceleration = 1.2", "acceleration = 0.0");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "skills[8].waypoints[1].acceleration", &["greater than zero", "got 0"]);
}

#[test]
fn a_negative_tolerance_is_rejected() {
    let old = "penetration = 0.0005";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "penetration = -0.0005");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "tolerances.penetration", &["greater than zero", "got -0.0005"]);
}

#[test]
fn a_waypoint_out_of_reach_is_a_warning_not_an_error() {
    let offset = after(CRANFIELD_TOML, "label = \"above goal\", position = [-0.09, 0.0, 0.25]", "[-0.09, 0.0, 0.25]");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "[-0.09, 0.0, 0.25]", "[-0.09, 0.6, 0.25]");
    let loaded = parse_with(&edit.text, &Embedded(&[])).unwrap();
    check(
        only(&loaded.warnings),
        edit.line(),
        "skills[5].waypoints[4].position",
        &["beyond its reach of 0.850 m", "waypoint_timeout"],
    );
}

// ===============================================================================================================
// Meshes.

#[test]
fn a_closed_mesh_is_accepted() {
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[("x.obj", TETRAHEDRON_OBJ.as_bytes())]);
    let loaded = parse_with(&edit.text, &in_folder(&dir)).unwrap();
    let separator = loaded.cell.part_id("separator").unwrap();
    let cell::Shape::Mesh(mesh) = &loaded.cell.part(separator).shape else {
        panic!("the separator is not a mesh");
    };
    assert_eq!(mesh.triangles.len(), 4);
}

#[test]
fn a_missing_mesh_file_is_rejected() {
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["cannot read mesh file \"x.obj\""]);
}

#[test]
fn an_empty_mesh_file_is_rejected() {
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[("x.obj", b"")]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.obj\"", "empty"]);
}

#[test]
fn a_mesh_with_a_degenerate_triangle_is_rejected() {
    // The first triangle's three corners lie on one line.
    let flat = "v 0 0 0\nv 10 0 0\nv 20 0 0\nv 0 0 10\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[("x.obj", flat.as_bytes())]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.obj\"", "triangle 0 is degenerate"]);
}

#[test]
fn a_mesh_that_is_not_closed_is_rejected() {
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]);
    // A tetrahedron whose last face has a corner moved off the solid: the surface has a hole.
    let stl = ascii_stl(&[[o, y, x], [o, x, z], [x, y, z], [o, z, [5.0, 5.0, 5.0]]]);
    let edit = separator_as_mesh("x.stl");
    let dir = folder(&[("x.stl", stl.as_bytes())]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.stl\"", "not closed"]);
}

#[test]
fn a_closed_ascii_stl_is_accepted() {
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]);
    let stl = ascii_stl(&[[o, y, x], [o, x, z], [x, y, z], [o, z, y]]);
    let edit = separator_as_mesh("x.stl");
    let dir = folder(&[("x.stl", stl.as_bytes())]);
    parse_with(&edit.text, &in_folder(&dir)).unwrap();
}

/// Files served from memory, so that one test can hand the loader any bytes.
struct OneFile(&'static str, Vec<u8>);

impl CellFiles for OneFile {
    fn read(&self, relative: &str) -> io::Result<Vec<u8>> {
        if relative == self.0 {
            Ok(self.1.clone())
        } else {
            Err(io::Error::new(io::ErrorKind::NotFound, "no such file"))
        }
    }
}

#[test]
fn a_mesh_in_an_unknown_format_is_rejected() {
    let edit = separator_as_mesh("x.ply");
    let d = rejected_with(&edit.text, &OneFile("x.ply", b"ply\n".to_vec()));
    check(only(&d), edit.line(), "parts[7].shape.path", &[".stl or .obj"]);
}

// ===============================================================================================================
// Inside shapes (read in place, so that what is wrong inside a compound is found on its own line).

#[test]
fn a_wrong_type_inside_a_compound_shape_is_rejected_at_its_line() {
    let offset = after(CRANFIELD_TOML, "name = \"faceplate_bottom\"\n", "size = [0.248, 0.195, 0.012]");
    let edit = Edit::replace(CRANFIELD_TOML, offset, "size = [0.248, 0.195, 0.012]", "size = [0.248, 0.195, \"thin\"]");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[0].shape.children[0].shape.size[2]", &["invalid type", "f64"]);
}

#[test]
fn a_child_shape_without_its_size_is_rejected_at_its_line() {
    let old = "{ shape = { type = \"box\", size = [0.095, 0.024, 0.010] }";
    let edit = Edit::replace(CRANFIELD_TOML, unique(CRANFIELD_TOML, old), old, "{ shape = { type = \"box\" }");
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[6].shape.children[4].shape.size", &["missing field `size`"]);
}

#[test]
fn a_field_of_another_shape_type_is_rejected() {
    let old = "shape = { type = \"box\", size = [1.2, 0.8, 0.04] }";
    let edit = Edit::replace(
        CRANFIELD_TOML,
        unique(CRANFIELD_TOML, old),
        old,
        "shape = { type = \"box\", size = [1.2, 0.8, 0.04], radius = 0.1 }",
    );
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "fixtures[0].shape.radius", &["unknown field `radius`"]);
}

#[test]
fn an_unknown_field_in_a_child_shape_is_rejected_at_its_line() {
    let old = "{ shape = { type = \"box\", size = [0.025, 0.040, 0.010] }";
    let edit = Edit::replace(
        CRANFIELD_TOML,
        unique(CRANFIELD_TOML, old),
        old,
        "{ shape = { type = \"box\", size = [0.025, 0.040, 0.010], colour = \"#ffffff\" }",
    );
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "parts[6].shape.children[5].shape.colour", &["unknown field `colour`"]);
}

#[test]
fn an_unknown_shape_type_is_rejected() {
    let old = "shape = { type = \"box\", size = [1.2, 0.8, 0.04] }";
    let edit = Edit::replace(
        CRANFIELD_TOML,
        unique(CRANFIELD_TOML, old),
        old,
        "shape = { type = \"sphere\", size = [1.2, 0.8, 0.04] }",
    );
    let d = rejected(&edit.text);
    check(only(&d), edit.line(), "fixtures[0].shape.type", &["unknown variant `sphere`"]);
}

// What used to pass or be refused wrongly: a mesh vertex that is not a number, minus zero, a flipped triangle, and
// files that never end.

#[test]
fn a_mesh_vertex_that_is_not_a_number_is_rejected_with_its_index() {
    let nan = "v 0 0 0\nv 10 0 0\nv 0 nan 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[("x.obj", nan.as_bytes())]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.obj\"", "is not a finite number", "triangle 0"]);
}

#[test]
fn minus_zero_and_zero_are_one_vertex() {
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]);
    // The closed tetrahedron, one facet naming the origin as (-0, -0, 0).
    let stl = ascii_stl(&[[o, y, x], [[-0.0, -0.0, 0.0], x, z], [x, y, z], [o, z, y]]);
    assert!(stl.contains("vertex -0 -0 0"), "{stl}");
    let edit = separator_as_mesh("x.stl");
    let dir = folder(&[("x.stl", stl.as_bytes())]);
    parse_with(&edit.text, &in_folder(&dir)).unwrap();
}

#[test]
fn a_mesh_triangle_with_flipped_winding_is_rejected_with_its_index() {
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]);
    // The closed tetrahedron with its third facet wound the other way.
    let stl = ascii_stl(&[[o, y, x], [o, x, z], [x, z, y], [o, z, y]]);
    let edit = separator_as_mesh("x.stl");
    let dir = folder(&[("x.stl", stl.as_bytes())]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.stl\"", "triangle 2 is wound against"]);
    // Every facet reversed: consistent, but inside out.
    let inward = ascii_stl(&[[o, x, y], [o, z, x], [x, z, y], [o, y, z]]);
    let dir = folder(&[("x.stl", inward.as_bytes())]);
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["\"x.stl\"", "normals inwards"]);
}

#[test]
fn a_mesh_path_to_an_endless_file_is_refused_at_the_bound() {
    let edit = separator_as_mesh("x.obj");
    let dir = folder(&[]);
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("x.obj")).unwrap_or_else(|e| panic!("symlink: {e}"));
    let d = rejected_with(&edit.text, &in_folder(&dir));
    check(only(&d), edit.line(), "parts[7].shape.path", &["cannot read mesh file \"x.obj\"", "larger than the 64 MiB"]);
}

#[test]
fn a_cell_file_that_never_ends_is_refused_at_the_bound() {
    let e = cell::load(std::path::Path::new("/dev/zero")).err().unwrap_or_else(|| panic!("/dev/zero is no cell"));
    let message = e.to_string();
    assert!(message.contains("/dev/zero") && message.contains("larger than the 4 MiB"), "{message}");
}
