//! The fingerprints name what a cell file means, not how it is written.
//!
//! Layout (comments, whitespace, line endings, key and table order) and the way a rotation is written change
//! neither fingerprint. A tolerance changes what an evaluation concludes but no execution time: only the cell
//! fingerprint changes. A waypoint speed changes both.

use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, Embedded, Fingerprint};

#[derive(Debug, PartialEq, Eq)]
struct Fingerprints {
    cell: Fingerprint,
    motion: Fingerprint,
}

fn fingerprints(text: &str) -> Fingerprints {
    match cell::parse(text, Path::new("edited.toml"), &Embedded(&[])) {
        Ok(loaded) => Fingerprints { cell: loaded.cell.fingerprint, motion: loaded.cell.motion_fingerprint },
        Err(e) => panic!("the edited cell does not load:\n{e}"),
    }
}

/// `text` with `old`, which must occur exactly `count` times, replaced by `new` everywhere.
fn replace(text: &str, old: &str, new: &str, count: usize) -> String {
    assert_eq!(text.matches(old).count(), count, "{old:?} does not occur {count} times");
    text.replace(old, new)
}

/// The text of `text` from the line starting with `from` up to (not including) the line starting with `to`.
fn block<'t>(text: &'t str, from: &str, to: &str) -> &'t str {
    let Some(start) = text.find(from) else {
        panic!("{from:?} is not in the text");
    };
    let Some(end) = text[start..].find(to) else {
        panic!("{to:?} does not follow {from:?}");
    };
    &text[start..start + end]
}

/// Removes every comment: `#` outside a string to the end of its line.
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_string = false;
        let mut cut = line.len();
        for (i, c) in line.char_indices() {
            match c {
                '"' => in_string = !in_string,
                '#' if !in_string => {
                    cut = i;
                    break;
                }
                _ => {}
            }
        }
        out.push_str(line[..cut].trim_end());
        out.push('\n');
    }
    out
}

#[test]
fn comments_whitespace_and_key_order_change_no_fingerprint() {
    let reference = fingerprints(CRANFIELD_TOML);

    // No comments at all.
    let mut text = strip_comments(CRANFIELD_TOML);
    assert!(!text.contains("# The Cranfield"), "the comments are still there");

    // New comments and blank lines.
    text = replace(&text, "format = 1\n", "format = 1 # the only format there is\n\n\n# A note.\n", 1);

    // Keys of a table in another order, with other spacing.
    let tolerances = block(&text, "[tolerances]\n", "[limits]\n").to_string();
    text = replace(
        &text,
        &tolerances,
        "[tolerances]\nrest_angular_speed_deg   =   3.0\n\trest_speed=0.005\npenetration = 0.0005\n\
         goal_angle_deg = 1.0\ngoal_position = 0.001\n\n",
        1,
    );

    // Tables in another order: [limits] after [simulation].
    let limits = block(&text, "[limits]\n", "[simulation]\n").to_string();
    text = replace(&text, &limits, "", 1);
    text = replace(&text, "[robot]\n", &format!("{limits}[robot]\n"), 1);

    // Keys of an inline table in another order, without spaces.
    text = replace(
        &text,
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }",
        "home={rpy_deg=[180.0,0.0,0.0],position=[0.0,-0.25,0.40]}",
        1,
    );

    // Keys of a waypoint in another order.
    text = replace(
        &text,
        "{ label = \"lift\", position = [0.15, -0.22, 0.25], rpy_deg = [180.0, 0.0, 0.0], gripper = \"keep\", \
         speed = 0.25, acceleration = 1.2 }",
        "{ acceleration = 1.2, speed = 0.25, gripper = \"keep\", rpy_deg = [180.0, 0.0, 0.0], \
         position = [0.15, -0.22, 0.25], label = \"lift\" }",
        1,
    );

    // Other indentation inside the multi-line arrays.
    text = text.replace("\n  { ", "\n        { ");

    assert_ne!(text, CRANFIELD_TOML);
    assert_eq!(fingerprints(&text), reference, "edited text:\n{text}");

    // Windows line endings.
    let crlf = CRANFIELD_TOML.replace('\n', "\r\n");
    assert_eq!(fingerprints(&crlf), reference);
}

/// `text` with every `rpy_deg = [roll, pitch, yaw]` for which `write` gives a quaternion (w, x, y, z, written
/// out) rewritten as that `quaternion_wxyz`, and how many were rewritten.
fn rewrite_rotations(text: &str, write: impl Fn([f64; 3], [f64; 4]) -> Option<String>) -> (String, usize) {
    const KEY: &str = "rpy_deg = [";
    let mut out = String::with_capacity(text.len());
    let mut rewritten = 0;
    let mut rest = text;
    while let Some(start) = rest.find(KEY) {
        let Some(len) = rest[start..].find(']') else {
            panic!("an rpy_deg does not end");
        };
        let angles: Vec<f64> = rest[start + KEY.len()..start + len]
            .split(',')
            .map(|a| a.trim().parse().unwrap_or_else(|e| panic!("{a:?} is not an angle: {e}")))
            .collect();
        let [roll, pitch, yaw] = angles[..] else {
            panic!("an rpy_deg with {} angles", angles.len());
        };
        let q = nalgebra::UnitQuaternion::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
        out.push_str(&rest[..start]);
        match write([roll, pitch, yaw], [q.w, q.i, q.j, q.k]) {
            Some(quaternion) => {
                out.push_str(&format!("quaternion_wxyz = {quaternion}"));
                rewritten += 1;
            }
            None => out.push_str(&rest[start..=start + len]),
        }
        rest = &rest[start + len + 1..];
    }
    out.push_str(rest);
    (out, rewritten)
}

#[test]
fn a_rotation_written_as_a_quaternion_changes_no_fingerprint() {
    let reference = fingerprints(CRANFIELD_TOML);

    // Every rotation in the file rewritten as its quaternion, to the last digit.
    let (exact, rewritten) =
        rewrite_rotations(CRANFIELD_TOML, |_, [w, x, y, z]| Some(format!("[{w:?}, {x:?}, {y:?}, {z:?}]")));
    assert!(rewritten > 0 && !exact.contains("rpy_deg"));
    assert_eq!(fingerprints(&exact), reference);

    // Every right-angle rotation rewritten as the quaternion a person writes for it, with zeros where nalgebra's
    // roll-pitch-yaw leaves 6e-17 and 0.7071068 for the square root of a half.
    let (by_hand, rewritten) = rewrite_rotations(CRANFIELD_TOML, |angles, q| {
        angles.iter().all(|a| a % 90.0 == 0.0).then(|| format!("[{:.7}, {:.7}, {:.7}, {:.7}]", q[0], q[1], q[2], q[3]))
    });
    assert!(rewritten > 0, "the reference cell has no right-angle rotation");
    assert_eq!(fingerprints(&by_hand), reference);
    assert!(!by_hand.contains("e-17"), "not written by hand");

    // q and -q are the same rotation, and so is roll -180 for roll 180.
    let negated = replace(
        CRANFIELD_TOML,
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }",
        "home = { position = [0.0, -0.25, 0.40], quaternion_wxyz = [0.0, -1.0, 0.0, 0.0] }",
        1,
    );
    assert_eq!(fingerprints(&negated), reference);
    let minus_180 = replace(
        CRANFIELD_TOML,
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }",
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [-180.0, 0.0, 0.0] }",
        1,
    );
    assert_eq!(fingerprints(&minus_180), reference);

    // But a different rotation is a different cell.
    let turned = replace(
        CRANFIELD_TOML,
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }",
        "home = { position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 1.0] }",
        1,
    );
    let turned = fingerprints(&turned);
    assert_ne!(turned.cell, reference.cell);
    assert_ne!(turned.motion, reference.motion);
}

#[test]
fn a_tolerance_changes_the_cell_fingerprint_but_not_the_motion_fingerprint() {
    let reference = fingerprints(CRANFIELD_TOML);
    let text = replace(CRANFIELD_TOML, "goal_position = 0.001", "goal_position = 0.002", 1);
    let changed = fingerprints(&text);
    assert_ne!(changed.cell, reference.cell);
    assert_eq!(changed.motion, reference.motion);
}

#[test]
fn a_waypoint_speed_changes_both_fingerprints() {
    let reference = fingerprints(CRANFIELD_TOML);
    let old = "{ label = \"lift\", position = [0.15, -0.22, 0.25], rpy_deg = [180.0, 0.0, 0.0], gripper = \"keep\", \
               speed = 0.25,";
    let new = "{ label = \"lift\", position = [0.15, -0.22, 0.25], rpy_deg = [180.0, 0.0, 0.0], gripper = \"keep\", \
               speed = 0.3,";
    let changed = fingerprints(&replace(CRANFIELD_TOML, old, new, 1));
    assert_ne!(changed.cell, reference.cell);
    assert_ne!(changed.motion, reference.motion);
}

#[test]
fn a_colour_changes_no_fingerprint() {
    // A colour is for pictures only.
    let reference = fingerprints(CRANFIELD_TOML);
    let recoloured = replace(CRANFIELD_TOML, "colour = \"#2a9d8f\"", "colour = \"#ff0000\"", 1);
    assert_eq!(fingerprints(&recoloured), reference);
}
