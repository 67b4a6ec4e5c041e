//! Programming by demonstration, sans-IO: an operator guides the robot by hand and marks waypoints; [`Recorder`]
//! turns the controller's observations at those marks into a skill in cell-file syntax.
//!
//! A waypoint is the tool point's pose in the cell's world frame, written as `position` (metres) and `rpy_deg`
//! (the cell file's roll-pitch-yaw, inverted by [`rpy_deg`]), and the gripper's action on arrival, derived from the
//! gripper output: the first waypoint says what the fingers are (`open` or `close`), every later one what changed
//! since the previous mark (`close`, `open`, or `keep`). Every move after the first waypoint gets one speed and
//! acceleration (the first is reached by the transit, so it has none). Numbers are rounded as written (0.1 mm,
//! 0.01 degree) so that the text, the JSON and what the cell loader reads back are the same numbers.
//!
//! `twinplan teach` does the IO: it reads the operator's input, asks the controller, prints [`TaughtSkill`].

use std::fmt::Write as _;
use std::path::Path;

use ipc_types::cell::{CellError, CellFiles, GripperAction, LoadedCell, Motion, Pose, parse};
use nalgebra::UnitQuaternion;
use serde::Serialize;

use crate::controller::Observation;

/// Positions are written to 0.1 mm: steps per metre.
const POSITION_STEPS: f64 = 1e4;
/// Angles are written to 0.01 degree: steps per degree.
const ANGLE_STEPS: f64 = 100.0;
/// Below this cos(pitch) roll and yaw turn about one axis and only their sum or difference is defined.
const GIMBAL_LOCK: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TeachError {
    #[error(
        "part {part:?}: {recorded} waypoint(s) recorded, but a skill needs at least 2 (the first, which the transit \
         reaches, and the end of at least one demonstrated move)"
    )]
    TooFewWaypoints { part: String, recorded: usize },
    #[error("the {what} of the demonstrated moves must be a positive number, got {value}")]
    BadMotion { what: &'static str, value: f64 },
    #[error("the controller reported a tool pose that is not a number ({pose:?}); nothing was recorded")]
    NotFinite { pose: [f64; 6] },
}

/// One recorded waypoint, with its numbers as the cell file gets them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaughtWaypoint {
    pub label: String,
    /// The tool point in the cell's world frame, metres, rounded to 0.1 mm.
    pub position: [f64; 3],
    /// Roll, pitch and yaw of the tool frame in degrees (the cell file's convention), rounded to 0.01 degree.
    pub rpy_deg: [f64; 3],
    pub gripper: GripperAction,
    /// The gripper output when the waypoint was recorded.
    pub gripper_closed: bool,
    /// Of the move that ends here; `None` for the first waypoint, which the transit reaches.
    pub speed: Option<f64>,
    pub acceleration: Option<f64>,
    /// The controller clock of the sample.
    pub controller_time_s: f64,
    /// The pose as observed, before rounding.
    #[serde(skip)]
    pub observed: Pose,
}

/// A demonstrated skill, ready to render into a cell file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaughtSkill {
    pub part: String,
    pub waypoints: Vec<TaughtWaypoint>,
}

/// Builds a skill from the observations taken at each of the operator's marks.
#[derive(Debug, Clone)]
pub struct Recorder {
    part: String,
    motion: Motion,
    waypoints: Vec<TaughtWaypoint>,
}

impl Recorder {
    /// A recorder for `part`'s skill whose demonstrated moves all get `motion`.
    pub fn new(part: &str, motion: Motion) -> Result<Recorder, TeachError> {
        for (what, value) in [("speed", motion.speed), ("acceleration", motion.acceleration)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(TeachError::BadMotion { what, value });
            }
        }
        Ok(Recorder { part: part.to_string(), motion, waypoints: Vec::new() })
    }

    pub fn part(&self) -> &str {
        &self.part
    }

    pub fn motion(&self) -> Motion {
        self.motion
    }

    pub fn waypoints(&self) -> &[TaughtWaypoint] {
        &self.waypoints
    }

    /// Records the next waypoint from `observation`.
    pub fn record(&mut self, observation: &Observation) -> Result<&TaughtWaypoint, TeachError> {
        let pose = observation.tool;
        let t = pose.translation.vector;
        let r = pose.rotation.scaled_axis();
        let raw = [t.x, t.y, t.z, r.x, r.y, r.z];
        if raw.iter().any(|v| !v.is_finite()) {
            return Err(TeachError::NotFinite { pose: raw });
        }
        let closed = observation.gripper_closed;
        // The twin and the controller act on the gripper on arrival at a waypoint: a change between two marks
        // happened at the later one, where the operator worked the gripper before marking it.
        let gripper = match self.waypoints.last() {
            None if closed => GripperAction::Close,
            None => GripperAction::Open,
            Some(previous) if previous.gripper_closed == closed => GripperAction::Keep,
            Some(_) if closed => GripperAction::Close,
            Some(_) => GripperAction::Open,
        };
        let motion = (!self.waypoints.is_empty()).then_some(self.motion);
        let rpy = rpy_deg(&pose.rotation);
        self.waypoints.push(TaughtWaypoint {
            label: format!("w{}", self.waypoints.len() + 1),
            position: [t.x, t.y, t.z].map(|v| round_to(v, POSITION_STEPS)),
            rpy_deg: rpy.map(|a| normalise_deg(round_to(a, ANGLE_STEPS))),
            gripper,
            gripper_closed: closed,
            speed: motion.map(|m| m.speed),
            acceleration: motion.map(|m| m.acceleration),
            controller_time_s: observation.t,
            observed: pose,
        });
        Ok(&self.waypoints[self.waypoints.len() - 1])
    }

    /// Drops the last waypoint (the next one takes its label); false when there is none.
    pub fn undo(&mut self) -> bool {
        self.waypoints.pop().is_some()
    }

    /// The skill, once it has the two waypoints every skill needs.
    pub fn finish(&self) -> Result<TaughtSkill, TeachError> {
        if self.waypoints.len() < 2 {
            return Err(TeachError::TooFewWaypoints { part: self.part.clone(), recorded: self.waypoints.len() });
        }
        Ok(TaughtSkill { part: self.part.clone(), waypoints: self.waypoints.clone() })
    }
}

impl TaughtSkill {
    /// The `[[skills]]` block in the layout of the reference cell: one inline table per waypoint.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "[[skills]]");
        let _ = writeln!(out, "part = {}", toml_string(&self.part));
        let _ = writeln!(out, "waypoints = [");
        for w in &self.waypoints {
            let _ = write!(
                out,
                "  {{ label = {}, position = {}, rpy_deg = {}, gripper = \"{}\"",
                toml_string(&w.label),
                toml_array(&w.position),
                toml_array(&w.rpy_deg),
                gripper_word(w.gripper)
            );
            if let (Some(v), Some(a)) = (w.speed, w.acceleration) {
                let _ = write!(out, ", speed = {}, acceleration = {}", toml_float(v), toml_float(a));
            }
            let _ = writeln!(out, " }},");
        }
        let _ = writeln!(out, "]");
        out
    }
}

/// Roll, pitch and yaw in degrees: the exact inverse of the cell file's `rpy_deg`, which is
/// `UnitQuaternion::from_euler_angles(roll, pitch, yaw)`, R = Rz(yaw)·Ry(pitch)·Rx(roll) about fixed axes. Pitch
/// comes out in [-90, 90], roll and yaw in [-180, 180]; at pitch ±90 degrees, where only roll ∓ yaw is defined,
/// yaw is 0.
///
/// nalgebra's own `euler_angles` takes pitch from an arcsine, which loses half the digits near ±90 degrees, and
/// treats only an exact ±1 as gimbal lock; this takes every angle from an arctangent.
pub fn rpy_deg(rotation: &UnitQuaternion<f64>) -> [f64; 3] {
    let m = rotation.to_rotation_matrix().into_inner();
    // The columns of R are cy·cp, sy·cp, -sp down the first; the last row is -sp, cp·sr, cp·cr.
    let cos_pitch = m[(0, 0)].hypot(m[(1, 0)]);
    let pitch = (-m[(2, 0)]).atan2(cos_pitch);
    let (roll, yaw) = if cos_pitch > GIMBAL_LOCK {
        (m[(2, 1)].atan2(m[(2, 2)]), m[(1, 0)].atan2(m[(0, 0)]))
    } else {
        // With yaw = 0, R = Ry(pitch)·Rx(roll), whose middle row is [0, cr, -sr].
        ((-m[(1, 2)]).atan2(m[(1, 1)]), 0.0)
    };
    [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()]
}

/// `cell_text` with `part`'s `[[skills]]` block replaced by `block`, or with `block` appended when the part has
/// none. A block runs from its `[[skills]]` header to the last line before the next table header (its own
/// `[skills.…]` sub-tables included), comments and blank lines before that header left where they are. Skills
/// written as an inline `skills = [...]` array are not recognised.
pub fn splice_skill(cell_text: &str, part: &str, block: &str) -> String {
    let lines: Vec<&str> = cell_text.split_inclusive('\n').collect();
    let mut block = block.to_string();
    if !block.is_empty() && !block.ends_with('\n') {
        block.push('\n');
    }
    let mut i = 0;
    while i < lines.len() {
        if !is_header(lines[i], "[[skills]]") {
            i += 1;
            continue;
        }
        let start = i;
        let mut end = i + 1;
        let mut last_content = i;
        let mut names_part = false;
        while end < lines.len() {
            let line = lines[end];
            if line.starts_with('[') && !line.starts_with("[skills.") && !line.starts_with("[[skills.") {
                break;
            }
            let trimmed = line.trim();
            if !trimmed.is_empty() && !trimmed.starts_with('#') {
                last_content = end;
            }
            names_part |= part_of(line) == Some(part);
            end += 1;
        }
        if names_part {
            let mut out: String = lines[..start].concat();
            out.push_str(&block);
            out.push_str(&lines[last_content + 1..].concat());
            return out;
        }
        i = end;
    }
    let mut out = cell_text.to_string();
    if !out.is_empty() && !out.ends_with('\n') {
        out.push('\n');
    }
    if !out.is_empty() && !block.is_empty() {
        out.push('\n');
    }
    out.push_str(&block);
    out
}

/// Loads `cell_text` with `skill` in place of its part's skill: what the cell loader makes of the taught skill, with
/// every finding against it pointed at a line of the spliced text.
pub fn load_with(
    cell_text: &str,
    origin: &Path,
    files: &dyn CellFiles,
    skill: &TaughtSkill,
) -> Result<LoadedCell, CellError> {
    parse(&splice_skill(cell_text, &skill.part, &skill.to_toml()), origin, files)
}

fn is_header(line: &str, header: &str) -> bool {
    line.strip_prefix(header).is_some_and(|rest| {
        let rest = rest.trim();
        rest.is_empty() || rest.starts_with('#')
    })
}

/// The part a `part = "..."` line names.
fn part_of(line: &str) -> Option<&str> {
    let rest = line.trim_start().strip_prefix("part")?.trim_start().strip_prefix('=')?.trim_start();
    let quote = rest.chars().next().filter(|c| *c == '"' || *c == '\'')?;
    let inner = &rest[1..];
    inner.find(quote).map(|end| &inner[..end])
}

/// `value` to the nearest of `steps` steps per unit. Dividing a whole number of steps (rather than multiplying by
/// the step) gives the double nearest the decimal, which prints as written: 0.1512, not 0.15120000000000003.
fn round_to(value: f64, steps: f64) -> f64 {
    (value * steps).round() / steps
}

/// One spelling per angle: 180 rather than -180, 0 rather than -0.
fn normalise_deg(a: f64) -> f64 {
    if a <= -180.0 {
        a + 360.0
    } else if a == 0.0 {
        0.0
    } else {
        a
    }
}

/// A float as TOML writes it: the shortest decimal that reads back as the same double, always with a point (an
/// integer would be a TOML integer).
fn toml_float(v: f64) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    let s = format!("{v}");
    if s.contains('.') || !v.is_finite() { s } else { format!("{s}.0") }
}

fn toml_array(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| toml_float(*v)).collect();
    format!("[{}]", items.join(", "))
}

fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn gripper_word(action: GripperAction) -> &'static str {
    match action {
        GripperAction::Open => "open",
        GripperAction::Close => "close",
        GripperAction::Keep => "keep",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::builtin::{CRANFIELD_ORIGIN, CRANFIELD_TOML, cranfield};
    use ipc_types::cell::{Cell, Embedded};
    use nalgebra::{Translation3, Vector3};

    fn rotation(rpy_deg: [f64; 3]) -> UnitQuaternion<f64> {
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        UnitQuaternion::from_euler_angles(r, p, y)
    }

    fn observation(position: [f64; 3], rpy: [f64; 3], gripper_closed: bool) -> Observation {
        Observation {
            t: 1.5,
            tool: Pose::from_parts(Translation3::new(position[0], position[1], position[2]), rotation(rpy)),
            gripper_closed,
            program_running: false,
            protective_stopped: false,
            emergency_stopped: false,
            inputs: 0,
        }
    }

    fn load(text: &str) -> Cell {
        parse(text, Path::new(CRANFIELD_ORIGIN), &Embedded(&[])).unwrap_or_else(|e| panic!("{e}\n{text}")).cell
    }

    /// A demonstration of the shaft's pick and place, at poses no cell file would round to.
    fn demonstration() -> Vec<([f64; 3], [f64; 3], bool)> {
        vec![
            ([0.150_04, -0.219_96, 0.250_07], [179.996, 0.004, -0.003], false),
            ([0.149_97, -0.220_03, 0.090_01], [179.2345, 1.2344, 3.4567], false),
            ([0.150_11, -0.219_94, 0.060_04], [-179.8765, -0.5432, 1.1111], true),
            ([0.150_00, -0.220_00, 0.250_00], [180.0, 0.0, 0.0], true),
            ([-0.090_02, 0.000_03, 0.250_01], [178.4444, 2.2222, -92.3456], true),
            ([-0.089_98, -0.000_04, 0.102_06], [179.5, -0.25, -90.0049], true),
            ([-0.090_01, 0.000_01, 0.072_03], [179.5, -0.25, -90.0051], false),
            ([-0.090_00, 0.000_00, 0.250_00], [180.0, 0.0, -90.0], false),
        ]
    }

    fn record_all(recorder: &mut Recorder, steps: &[([f64; 3], [f64; 3], bool)]) {
        for (p, r, closed) in steps {
            recorder.record(&observation(*p, *r, *closed)).unwrap();
        }
    }

    #[test]
    fn rpy_inverts_the_cell_files_rotation_exactly() {
        let mut angles =
            vec![-180.0, -179.99, -135.0, -90.0, -45.5, -1e-7, 0.0, 1e-7, 33.3, 90.0, 120.0, 179.99, 180.0];
        angles.sort_by(f64::total_cmp);
        let pitches = [-90.0, -89.999_999, -89.9, -45.0, -0.001, 0.0, 12.5, 60.0, 89.99, 89.999_999, 90.0];
        for &r in &angles {
            for &p in &pitches {
                for &y in &angles {
                    let q = rotation([r, p, y]);
                    let back = rpy_deg(&q);
                    assert!((-90.0..=90.0).contains(&back[1]), "{back:?}");
                    let error = rotation(back).angle_to(&q);
                    assert!(error < 1e-8, "rpy [{r}, {p}, {y}] came back as {back:?}, {error} rad off");
                }
            }
        }
        // Away from gimbal lock the angles themselves come back.
        let back = rpy_deg(&rotation([179.2345, 1.2344, -92.3456]));
        for (a, b) in back.iter().zip([179.2345, 1.2344, -92.3456]) {
            assert!((a - b).abs() < 1e-9, "{back:?}");
        }
    }

    #[test]
    fn gripper_actions_follow_the_output_between_marks() {
        let mut recorder = Recorder::new("shaft", Motion { speed: 0.25, acceleration: 1.2 }).unwrap();
        record_all(&mut recorder, &demonstration());
        let actions: Vec<GripperAction> = recorder.waypoints().iter().map(|w| w.gripper).collect();
        use GripperAction::{Close, Keep, Open};
        assert_eq!(actions, [Open, Keep, Close, Keep, Keep, Keep, Open, Keep]);
        let labels: Vec<&str> = recorder.waypoints().iter().map(|w| w.label.as_str()).collect();
        assert_eq!(labels, ["w1", "w2", "w3", "w4", "w5", "w6", "w7", "w8"]);
        assert_eq!(recorder.waypoints()[0].speed, None);
        assert!(recorder.waypoints()[1..].iter().all(|w| w.speed == Some(0.25) && w.acceleration == Some(1.2)));

        // A demonstration that starts holding the part starts with a close.
        let mut holding = Recorder::new("shaft", Motion { speed: 0.25, acceleration: 1.2 }).unwrap();
        holding.record(&observation([0.1, 0.0, 0.2], [180.0, 0.0, 0.0], true)).unwrap();
        assert_eq!(holding.waypoints()[0].gripper, Close);
        // Undo forgets the waypoint, and the next one is compared with the one before it.
        holding.record(&observation([0.1, 0.0, 0.1], [180.0, 0.0, 0.0], false)).unwrap();
        assert!(holding.undo());
        let w = holding.record(&observation([0.1, 0.0, 0.1], [180.0, 0.0, 0.0], true)).unwrap();
        assert_eq!((w.label.as_str(), w.gripper), ("w2", Keep));
    }

    #[test]
    fn the_rendered_block_loads_in_place_of_the_demonstrated_skill() {
        let mut recorder = Recorder::new("shaft", Motion { speed: 0.3, acceleration: 1.25 }).unwrap();
        let steps = demonstration();
        record_all(&mut recorder, &steps);
        let skill = recorder.finish().unwrap();
        let text = splice_skill(CRANFIELD_TOML, "shaft", &skill.to_toml());
        let cell = load(&text);
        let before = cranfield().unwrap().cell;
        let k = cell.part_id("shaft").unwrap();
        let loaded = cell.skill(k);
        assert_eq!(loaded.waypoints.len(), steps.len());
        for (j, (w, (p, r, _))) in loaded.waypoints.iter().zip(&steps).enumerate() {
            let offset = (w.pose.translation.vector - Vector3::from(*p)).norm();
            assert!(offset <= 0.5e-4 * 3f64.sqrt() + 1e-12, "waypoint {j}: {offset} m off");
            let angle = w.pose.rotation.angle_to(&rotation(*r)).to_degrees();
            assert!(angle < 0.01, "waypoint {j}: {angle} degrees off");
            assert_eq!(w.gripper, skill.waypoints[j].gripper);
            assert_eq!(w.label.as_deref(), Some(skill.waypoints[j].label.as_str()));
            if j > 0 {
                assert_eq!(w.motion, Some(Motion { speed: 0.3, acceleration: 1.25 }));
            }
        }
        assert_eq!((loaded.grasp, loaded.release), (2, 6));
        // Only the shaft's skill changed.
        for other in cell.part_ids().filter(|i| *i != k) {
            let (a, b) = (&cell.skill(other).waypoints, &before.skill(other).waypoints);
            assert_eq!(a.len(), b.len());
            assert!(a.iter().zip(b).all(|(a, b)| a.pose == b.pose && a.gripper == b.gripper));
        }
        assert_eq!(
            load_with(CRANFIELD_TOML, Path::new(CRANFIELD_ORIGIN), &Embedded(&[]), &skill).unwrap().cell.fingerprint,
            cell.fingerprint
        );
    }

    #[test]
    fn the_block_is_written_in_one_stable_layout() {
        let mut recorder = Recorder::new("shaft", Motion { speed: 0.5, acceleration: 1.5 }).unwrap();
        record_all(
            &mut recorder,
            &[
                ([0.150_04, -0.22, 0.25], [-179.999, 0.001, 0.0], false),
                ([0.15, -0.22, 0.060_06], [180.0, 0.0, 90.004_9], true),
                ([-0.09, 0.0, 0.25], [180.0, 0.0, 90.0], false),
            ],
        );
        let expected = "\
[[skills]]
part = \"shaft\"
waypoints = [
  { label = \"w1\", position = [0.15, -0.22, 0.25], rpy_deg = [180.0, 0.0, 0.0], gripper = \"open\" },
  { label = \"w2\", position = [0.15, -0.22, 0.0601], rpy_deg = [180.0, 0.0, 90.0], gripper = \"close\", speed = 0.5, acceleration = 1.5 },
  { label = \"w3\", position = [-0.09, 0.0, 0.25], rpy_deg = [180.0, 0.0, 90.0], gripper = \"open\", speed = 0.5, acceleration = 1.5 },
]
";
        let rendered = recorder.finish().unwrap().to_toml();
        assert_eq!(rendered, expected);
        assert_eq!(recorder.finish().unwrap().to_toml(), rendered);
    }

    #[test]
    fn fewer_than_two_waypoints_is_an_error_that_says_why() {
        let mut recorder = Recorder::new("shaft", Motion { speed: 0.5, acceleration: 1.5 }).unwrap();
        let e = recorder.finish().unwrap_err();
        assert_eq!(e, TeachError::TooFewWaypoints { part: "shaft".into(), recorded: 0 });
        recorder.record(&observation([0.1, 0.0, 0.2], [180.0, 0.0, 0.0], false)).unwrap();
        let message = recorder.finish().unwrap_err().to_string();
        assert!(message.contains("1 waypoint(s) recorded"), "{message}");
        assert!(message.contains("at least 2"), "{message}");
    }

    #[test]
    fn bad_motions_and_poses_are_refused() {
        for (speed, acceleration) in [(0.0, 1.0), (-0.1, 1.0), (0.5, f64::NAN), (f64::INFINITY, 1.0)] {
            assert!(matches!(
                Recorder::new("shaft", Motion { speed, acceleration }),
                Err(TeachError::BadMotion { .. })
            ));
        }
        let mut recorder = Recorder::new("shaft", Motion { speed: 0.5, acceleration: 1.5 }).unwrap();
        let e = recorder.record(&observation([f64::NAN, 0.0, 0.2], [180.0, 0.0, 0.0], false)).unwrap_err();
        assert!(matches!(e, TeachError::NotFinite { .. }));
        assert!(recorder.waypoints().is_empty());
    }

    #[test]
    fn splicing_replaces_only_the_parts_block_and_appends_a_missing_one() {
        let block = "[[skills]]\npart = \"shaft\"\nwaypoints = []\n";
        let spliced = splice_skill(CRANFIELD_TOML, "shaft", block);
        assert_eq!(spliced.matches("[[skills]]").count(), CRANFIELD_TOML.matches("[[skills]]").count());
        assert!(spliced.contains(block));
        // The comment before the next skill (the pendulum's) stays.
        assert!(spliced.contains("# The grasp an untrained user demonstrates"));
        assert!(!spliced.contains("[0.15, -0.22, 0.09]"), "the shaft's old waypoints are gone");
        assert!(spliced.contains("[0.06, 0.24, 0.043]"), "the pendulum's waypoints stay");

        // Without a block of its own, the skill goes at the end.
        let without = splice_skill(CRANFIELD_TOML, "shaft", "");
        assert_eq!(without.matches("[[skills]]").count() + 1, CRANFIELD_TOML.matches("[[skills]]").count());
        let original = cranfield().unwrap().cell;
        let skill = TaughtSkill {
            part: "shaft".into(),
            waypoints: original
                .skill(original.part_id("shaft").unwrap())
                .waypoints
                .iter()
                .enumerate()
                .map(|(j, w)| TaughtWaypoint {
                    label: format!("w{}", j + 1),
                    position: w.pose.translation.vector.into(),
                    rpy_deg: rpy_deg(&w.pose.rotation),
                    gripper: w.gripper,
                    gripper_closed: false,
                    speed: w.motion.map(|m| m.speed),
                    acceleration: w.motion.map(|m| m.acceleration),
                    controller_time_s: 0.0,
                    observed: w.pose,
                })
                .collect(),
        };
        let appended = splice_skill(&without, "shaft", &skill.to_toml());
        assert!(appended.ends_with(&skill.to_toml()));
        let cell = load(&appended);
        let (k, old) = (cell.part_id("shaft").unwrap(), original.skill(original.part_id("shaft").unwrap()));
        let new = cell.skill(k);
        assert_eq!((new.waypoints.len(), new.grasp, new.release), (old.waypoints.len(), old.grasp, old.release));
        for (a, b) in new.waypoints.iter().zip(&old.waypoints) {
            assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-12);
            assert!(a.pose.rotation.angle_to(&b.pose.rotation) < 1e-9);
        }

        // Sub-tables of the block go with it.
        let tables = "[[skills]]\npart = \"a\"\n[[skills.waypoints]]\nx = 1\n\n# b's\n[[skills]]\npart = 'b'\n";
        assert_eq!(splice_skill(tables, "a", "NEW\n"), "NEW\n\n# b's\n[[skills]]\npart = 'b'\n");
        assert_eq!(
            splice_skill(tables, "b", "NEW"),
            "[[skills]]\npart = \"a\"\n[[skills.waypoints]]\nx = 1\n\n# b's\nNEW\n"
        );
    }
}
