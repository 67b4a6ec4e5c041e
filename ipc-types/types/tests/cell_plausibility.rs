//! Plausibility: every length, position and mass has a range that follows from the cell's
//! own robot and gripper. Each test changes one value of the reference cell (the kind of mistake a new user makes:
//! millimetres in a file in metres, grams for kilograms) and checks the finding: error or warning, line, field,
//! and the likely cause.

use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, Diagnostic, Embedded, LoadedCell};

const ORIGIN: &str = "cell.toml";

/// The reference text with the first `old` after the unique `anchor` replaced by `new`, and the edit's line.
fn edited(anchor: &str, old: &str, new: &str) -> (String, usize) {
    let start = CRANFIELD_TOML.find(anchor).unwrap_or_else(|| panic!("{anchor:?} is not in the reference"));
    assert_eq!(CRANFIELD_TOML.matches(anchor).count(), 1, "{anchor:?} is not unique");
    let at = start + CRANFIELD_TOML[start..].find(old).unwrap_or_else(|| panic!("{old:?} does not follow {anchor:?}"));
    let text = format!("{}{new}{}", &CRANFIELD_TOML[..at], &CRANFIELD_TOML[at + old.len()..]);
    let line = text[..at].matches('\n').count() + 1;
    (text, line)
}

fn parse(text: &str) -> Result<LoadedCell, CellError> {
    cell::parse(text, Path::new(ORIGIN), &Embedded(&[]))
}

fn errors(text: &str) -> Vec<Diagnostic> {
    match parse(text) {
        Ok(_) => panic!("the implausible cell was accepted"),
        Err(CellError::Invalid { diagnostics }) => diagnostics,
        Err(e) => panic!("{e}"),
    }
}

fn warnings(text: &str) -> Vec<Diagnostic> {
    parse(text).unwrap_or_else(|e| panic!("refused, should only warn: {e}")).warnings
}

fn only(d: &[Diagnostic]) -> &Diagnostic {
    assert_eq!(d.len(), 1, "one finding, got: {d:#?}");
    &d[0]
}

fn says(d: &Diagnostic, line: usize, field: &str, words: &[&str]) {
    assert_eq!((d.line, d.field.as_str()), (line, field), "{d}");
    for w in words {
        assert!(d.message.contains(w), "{w:?} missing: {d}");
    }
}

const PEG: &str = "name = \"square_peg_left\"";

#[test]
fn the_reference_cells_are_plausible() {
    let loaded = parse(CRANFIELD_TOML).unwrap_or_else(|e| panic!("{e}"));
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    assert_eq!(loaded.cell.robot.payload, Some(5.0), "the UR5e's payload");
}

#[test]
fn a_part_in_millimetres_is_larger_than_the_reach() {
    for mm in ["40.0", "400.0"] {
        let (text, line) = edited(PEG, "size = [0.040, 0.040, 0.080]", &format!("size = [{mm}, {mm}, {mm}]"));
        let d = errors(&text);
        says(
            only(&d),
            line,
            "parts[1].shape.children[0].shape.size[2]",
            &[&format!("the cell is in metres; {mm} m is larger than the robot's reach 0.85 m")],
        );
    }
}

#[test]
fn a_part_no_finger_can_close_on_is_refused() {
    let (text, line) = edited(PEG, "size = [0.040, 0.040, 0.080]", "size = [0.100, 0.120, 0.080]");
    let d = errors(&text);
    says(
        only(&d),
        line,
        "parts[1].shape.children[0].shape.size[2]",
        &["no finger can close on square_peg_left", "0.08 m across", "gripper.open_width 0.06 m"],
    );
}

#[test]
fn a_part_below_the_contact_tolerance_is_refused() {
    let (text, line) = edited(PEG, "size = [0.040, 0.040, 0.080]", "size = [4e-8, 4e-8, 8e-8]");
    let d = errors(&text);
    says(only(&d), line, "parts[1].shape.children[0].shape.size[2]", &["smaller than twice the contact tolerance"]);
}

#[test]
fn a_goal_far_beyond_the_reach_is_an_error_and_just_beyond_it_a_warning() {
    let (text, line) =
        edited(PEG, "goal = { position = [0.09, 0.06, 0.012] }", "goal = { position = [90.0, 60.0, 12.0] }");
    says(only(&errors(&text)), line, "parts[1].goal.position", &["the cell is in metres", "more than twice its reach"]);
    let (text, line) =
        edited(PEG, "goal = { position = [0.09, 0.06, 0.012] }", "goal = { position = [0.9, 0.06, 0.012] }");
    says(only(&warnings(&text)), line, "parts[1].goal.position", &["beyond its reach 0.85"]);
}

#[test]
fn an_initial_pose_or_home_far_beyond_the_reach_is_an_error() {
    let (text, line) =
        edited(PEG, "initial = { position = [-0.25, -0.22, 0.0] }", "initial = { position = [-250.0, -220.0, 0.0] }");
    says(only(&errors(&text)), line, "parts[1].initial.position", &["more than twice its reach"]);
    let (text, line) =
        edited("[robot]", "home = { position = [0.0, -0.25, 0.40]", "home = { position = [0.0, -250.0, 400.0]");
    says(only(&errors(&text)), line, "robot.home.position", &["home is", "more than twice its reach"]);
}

#[test]
fn a_waypoint_far_beyond_the_reach_is_an_error() {
    let anchor = "{ label = \"above goal\", position = [-0.09, 0.0, 0.25]";
    let (text, line) = edited(anchor, "[-0.09, 0.0, 0.25]", "[-90.0, 0.0, 250.0]");
    says(only(&errors(&text)), line, "skills[5].waypoints[4].position", &["the cell is in metres", "more than twice"]);
}

#[test]
fn a_mass_above_the_payload_is_an_error_and_below_a_gram_a_warning() {
    let (text, line) = edited(PEG, "mass = 0.13", "mass = 130.0");
    says(only(&errors(&text)), line, "parts[1].mass", &["the cell is in kilograms", "payload 5.0 kg"]);
    let (text, line) = edited(PEG, "mass = 0.13", "mass = 0.0005");
    says(only(&warnings(&text)), line, "parts[1].mass", &["below a gram"]);
    // Without a payload, a heavy part is the integrator's business.
    let (text, _) = edited(PEG, "mass = 0.13", "mass = 130.0");
    let text = text.replacen("payload = 5.0 ", "", 1).replacen("# kg: the UR5e's; no part may be heavier", "", 1);
    assert!(parse(&text).is_ok(), "no payload, no upper bound");
}

#[test]
fn a_gripper_in_millimetres_is_refused() {
    let (text, line) = edited("[gripper]", "open_width = 0.060", "open_width = 60.0");
    let d = errors(&text);
    says(only(&d), line, "gripper.open_width", &["the cell is in metres; an opening of 60.0 m"]);
    let (text, line) =
        edited("[gripper]", "finger = { size = [0.020, 0.008, 0.045]", "finger = { size = [20.0, 8.0, 45.0]");
    says(&errors(&text)[0], line, "gripper.finger.size[0]", &["a finger 20.0 m long"]);
}

#[test]
fn a_negative_payload_is_refused() {
    let (text, line) = edited("[robot]", "payload = 5.0", "payload = -5.0");
    says(only(&errors(&text)), line, "robot.payload", &["greater than zero"]);
}
