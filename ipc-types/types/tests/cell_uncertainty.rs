//! `[uncertainty]`: optional (without it the cell is the one it was before placement error existed), and every
//! value out of its range (a negative or non-finite error, no samples, a fraction outside (0, 1]) is refused,
//! pointed at its file, line and field.

use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, LoadedCell};
use proptest::prelude::*;

const ORIGIN: &str = "uncertain.toml";

/// The reference cell with an `[uncertainty]` table of `position`, `angle_deg`, `samples` and `extra` lines
/// appended, and the line of each field (`position` first).
fn with_uncertainty(position: &str, angle: &str, samples: &str, extra: &str) -> (String, usize) {
    let table = format!("[uncertainty]\nposition = {position}\nangle_deg = {angle}\nsamples = {samples}\n{extra}");
    let text = format!("{CRANFIELD_TOML}\n{table}");
    let position_line = CRANFIELD_TOML.matches('\n').count() + 3;
    (text, position_line)
}

fn parse(text: &str) -> Result<LoadedCell, CellError> {
    cell::parse(text, Path::new(ORIGIN), &cell::Embedded(&[]))
}

/// The one finding: in the file, on `line`, naming `field`.
fn refused(text: &str, line: usize, field: &str) -> Result<String, TestCaseError> {
    match parse(text) {
        Ok(_) => Err(TestCaseError::fail(format!("{field} was accepted"))),
        Err(CellError::Invalid { diagnostics }) => {
            prop_assert_eq!(diagnostics.len(), 1, "{:?}", diagnostics);
            let d = &diagnostics[0];
            prop_assert_eq!(d.file.as_path(), Path::new(ORIGIN));
            prop_assert_eq!(d.line, line, "{}", d);
            prop_assert_eq!(d.field.as_str(), field, "{}", d);
            Ok(d.message.clone())
        }
        Err(e) => Err(TestCaseError::fail(format!("expected a finding, got {e}"))),
    }
}

#[test]
fn without_the_table_the_cell_is_the_one_it_was_and_with_it_another() {
    let Ok(before) = parse(CRANFIELD_TOML) else { panic!("the reference cell loads") };
    assert!(before.cell.uncertainty.is_none());
    let (text, _) = with_uncertainty("0.001", "0.5", "8", "");
    let uncertain = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let u = uncertain.uncertainty.unwrap_or_else(|| panic!("read"));
    assert_eq!((u.position, u.samples, u.required_fraction, u.seed), (0.001, 8, 1.0, 0));
    assert!((u.angle - 0.5f64.to_radians()).abs() < 1e-15);
    assert_eq!(u.required_samples(), 8);
    assert_ne!(uncertain.fingerprint, before.cell.fingerprint, "an uncertainty changes outcomes: another cell");
    assert_eq!(uncertain.motion_fingerprint, before.cell.motion_fingerprint, "but not the motions' times");
    let (text, _) = with_uncertainty("0.001", "0.5", "8", "seed = 1\n");
    let reseeded = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_ne!(reseeded.fingerprint, uncertain.fingerprint, "the seed draws other samples");
    let (text, _) = with_uncertainty("0.001", "0.5", "8", "required_fraction = 0.75\n");
    let lenient = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(lenient.uncertainty.map(|u| u.required_samples()), Some(6));
    assert_eq!(
        uncertain.uncertainty.map(|u| u.placed_position),
        Some(0.0),
        "placed parts at their goals unless declared"
    );
    let (text, _) = with_uncertainty("0.001", "0.5", "8", "placed_position = 0.0\n");
    let zero = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(zero.fingerprint, uncertain.fingerprint, "a placed error of 0 is the cell without the key");
    let (text, _) = with_uncertainty("0.001", "0.5", "8", "placed_position = 0.0005\n");
    let placed = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(placed.uncertainty.map(|u| u.placed_position), Some(0.0005));
    assert_ne!(placed.fingerprint, uncertain.fingerprint, "a placed error changes outcomes: another cell");
    assert_eq!(placed.motion_fingerprint, uncertain.motion_fingerprint);
}

#[test]
fn an_unknown_field_is_refused_on_its_line() {
    let (text, line) = with_uncertainty("0.001", "0.0", "8", "positon = 0.002\n");
    match parse(&text) {
        Err(CellError::Invalid { diagnostics }) => {
            assert_eq!(diagnostics.len(), 1, "{diagnostics:?}");
            assert_eq!(diagnostics[0].line, line + 3, "{}", diagnostics[0]);
            assert!(diagnostics[0].message.contains("positon"), "{}", diagnostics[0]);
        }
        other => panic!("expected a finding, got {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn a_negative_error_is_refused(metres in -1e3f64..-1e-12, angle in prop::bool::ANY) {
        let value = format!("{metres:?}");
        let (text, line, field) = if angle {
            let (t, l) = with_uncertainty("0.001", &value, "8", "");
            (t, l + 1, "uncertainty.angle_deg")
        } else {
            let (t, l) = with_uncertainty(&value, "0.0", "8", "");
            (t, l, "uncertainty.position")
        };
        let message = refused(&text, line, field)?;
        prop_assert!(message.contains("must not be negative"), "{}", message);
    }

    #[test]
    fn an_error_that_is_not_finite_is_refused(value in prop_oneof![
        Just("nan"), Just("+nan"), Just("-nan"), Just("inf"), Just("+inf"), Just("-inf"),
    ], angle in prop::bool::ANY) {
        let (text, line, field) = if angle {
            let (t, l) = with_uncertainty("0.001", value, "8", "");
            (t, l + 1, "uncertainty.angle_deg")
        } else {
            let (t, l) = with_uncertainty(value, "0.0", "8", "");
            (t, l, "uncertainty.position")
        };
        let message = refused(&text, line, field)?;
        prop_assert!(message.contains("finite"), "{}", message);
    }

    #[test]
    fn no_samples_or_too_many_are_refused(samples in prop_oneof![Just(0u32), 257u32..100_000]) {
        let (text, line) = with_uncertainty("0.001", "0.0", &samples.to_string(), "");
        let message = refused(&text, line + 2, "uncertainty.samples")?;
        prop_assert!(message.contains("at least 1") || message.contains("at most"), "{}", message);
    }

    #[test]
    fn an_error_in_millimetres_is_refused_as_a_units_mistake(millimetres in 1u32..50) {
        let (text, line) = with_uncertainty(&format!("{millimetres}.0"), "0.0", "8", "");
        let message = refused(&text, line, "uncertainty.position")?;
        prop_assert!(message.contains("the cell is in metres"), "{}", message);
    }

    #[test]
    fn a_fraction_outside_zero_to_one_is_refused(fraction in prop_oneof![-10.0f64..=0.0, 1.0f64 + 1e-9..10.0]) {
        let (text, line) = with_uncertainty("0.001", "0.0", "8", &format!("required_fraction = {fraction:?}\n"));
        let message = refused(&text, line + 3, "uncertainty.required_fraction")?;
        prop_assert!(message.contains("(0, 1]"), "{}", message);
    }

    #[test]
    fn a_placed_error_negative_or_past_the_goal_tolerance_is_refused(metres in prop_oneof![-1.0f64..-1e-12, 0.001f64 + 1e-9..1.0]) {
        // The reference cell's goal tolerance is 1 mm: a placed part farther off would have failed its own skill.
        let (text, line) = with_uncertainty("0.001", "0.0", "8", &format!("placed_position = {metres:?}\n"));
        let message = refused(&text, line + 3, "uncertainty.placed_position")?;
        prop_assert!(
            message.contains("must not be negative") || message.contains("tolerances.goal_position"),
            "{}", message
        );
    }

    #[test]
    fn an_error_in_range_is_taken_as_metres_and_degrees(metres in 0.0f64..0.01, degrees in 0.0f64..5.0, samples in 1u32..64) {
        let (text, _) = with_uncertainty(&format!("{metres:?}"), &format!("{degrees:?}"), &samples.to_string(), "");
        let loaded = parse(&text).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let u = loaded.cell.uncertainty.ok_or_else(|| TestCaseError::fail("no uncertainty read"))?;
        prop_assert_eq!((u.position, u.samples), (metres, samples));
        prop_assert_eq!(u.angle, degrees.to_radians());
    }
}
