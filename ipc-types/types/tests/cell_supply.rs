//! A part's `available_at`: optional, 0 when absent; any value that is not a finite, non-negative number of
//! seconds is refused, pointed at its file, line and field; and it changes neither fingerprint. A part's
//! `present_input`: optional, one of the controller's digital inputs 0-17, no two parts on one, in neither
//! fingerprint.

use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, Embedded, LoadedCell};
use proptest::prelude::*;

const ORIGIN: &str = "supply.toml";
const PART: &str = "pendulum";

/// The reference cell with `available_at = value` right after the pendulum's name, and that line's number.
fn with_arrival(value: &str) -> (String, usize) {
    with_line(CRANFIELD_TOML, PART, &format!("available_at = {value}"))
}

/// `text` with `line` right after part `part`'s name, and that line's number.
fn with_line(text: &str, part: &str, line: &str) -> (String, usize) {
    let anchor = format!("name = \"{part}\"\n");
    let Some(at) = text.find(&anchor) else { panic!("the reference cell has no {anchor:?}") };
    let end = at + anchor.len();
    let number = text[..end].matches('\n').count() + 1;
    (format!("{}{line}\n{}", &text[..end], &text[end..]), number)
}

/// The one finding of `text`: its line, field and message.
fn finding(text: &str) -> (usize, String, String) {
    match parse(text) {
        Ok(_) => panic!("accepted"),
        Err(CellError::Invalid { diagnostics }) => {
            assert_eq!(diagnostics.len(), 1, "{diagnostics:?}");
            let d = &diagnostics[0];
            assert_eq!(d.file.as_path(), Path::new(ORIGIN));
            (d.line, d.field.clone(), d.message.clone())
        }
        Err(e) => panic!("expected a finding, got {e}"),
    }
}

#[test]
fn a_present_input_is_one_of_the_controllers_inputs_used_by_one_part_and_changes_no_fingerprint() {
    let before = reference().cell;
    assert!(before.parts.iter().all(|p| p.present_input.is_none()));
    let (text, _) = with_line(CRANFIELD_TOML, PART, "present_input = 17");
    let signalled = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let Some(id) = signalled.part_id(PART) else { panic!("no {PART}") };
    assert_eq!(signalled.part(id).present_input, Some(17));
    assert_eq!(signalled.fingerprint, before.fingerprint);
    assert_eq!(signalled.motion_fingerprint, before.motion_fingerprint);
    let index = id.index();

    for (bad, says) in [("18", "0 to 17"), ("-1", "0 to 17"), ("300", "0 to 17")] {
        let (text, line) = with_line(CRANFIELD_TOML, PART, &format!("present_input = {bad}"));
        let (at, field, message) = finding(&text);
        assert_eq!((at, field.as_str()), (line, format!("parts[{index}].present_input").as_str()), "{message}");
        assert!(message.contains(says), "{bad}: {message}");
    }
    let (text, line) = with_line(CRANFIELD_TOML, PART, "present_input = 1.5");
    let Err(e) = parse(&text) else { panic!("present_input = 1.5 was accepted") };
    let message = e.to_string();
    assert!(message.contains(ORIGIN) && message.contains(&format!(":{line}")), "{message}");
    assert!(message.contains("expected i64"), "{message}");

    // Two parts on one input: the second is named, with the first.
    let other = &before.parts[0].name;
    assert_ne!(other, PART);
    let (once, _) = with_line(CRANFIELD_TOML, other, "present_input = 3");
    let (twice, line) = with_line(&once, PART, "present_input = 3");
    let (at, field, message) = finding(&twice);
    assert_eq!((at, field.as_str()), (line, format!("parts[{index}].present_input").as_str()), "{message}");
    assert!(message.contains("parts[0].present_input"), "{message}");
}

fn parse(text: &str) -> Result<LoadedCell, CellError> {
    cell::parse(text, Path::new(ORIGIN), &Embedded(&[]))
}

fn reference() -> LoadedCell {
    parse(CRANFIELD_TOML).unwrap_or_else(|e| panic!("the reference cell loads: {e}"))
}

fn field() -> String {
    let loaded = reference();
    let Some(index) = loaded.cell.part_id(PART) else { panic!("no {PART}") };
    format!("parts[{}].available_at", index.index())
}

/// The one finding about the arrival: in the file, on its line, naming its field.
fn refused(value: &str) -> Result<String, TestCaseError> {
    let (text, line) = with_arrival(value);
    match parse(&text) {
        Ok(_) => Err(TestCaseError::fail(format!("available_at = {value} was accepted"))),
        Err(CellError::Invalid { diagnostics }) => {
            prop_assert_eq!(diagnostics.len(), 1, "{:?}", diagnostics);
            let d = &diagnostics[0];
            prop_assert_eq!(d.file.as_path(), Path::new(ORIGIN));
            prop_assert_eq!(d.line, line, "{}", d);
            let expected = field();
            prop_assert_eq!(d.field.as_str(), expected.as_str(), "{}", d);
            Ok(d.message.clone())
        }
        Err(e) => Err(TestCaseError::fail(format!("expected a finding, got {e}"))),
    }
}

#[test]
fn without_the_line_every_part_is_there_from_the_start_and_an_arrival_changes_no_fingerprint() {
    let before = reference().cell;
    assert!(before.parts.iter().all(|p| p.available_at == 0.0));
    let (text, _) = with_arrival("50.0");
    let late = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let Some(id) = late.part_id(PART) else { panic!("no {PART}") };
    assert_eq!(late.part(id).available_at, 50.0);
    assert!(late.parts.iter().filter(|p| p.name != PART).all(|p| p.available_at == 0.0));
    assert_eq!(late.fingerprint, before.fingerprint, "supply changes no simulated outcome");
    assert_eq!(late.motion_fingerprint, before.motion_fingerprint, "nor any skill's execution time");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn a_negative_arrival_is_refused(seconds in -1e6f64..-1e-12) {
        let message = refused(&format!("{seconds:?}"))?;
        prop_assert!(message.contains("must not be negative"), "{}", message);
    }

    #[test]
    fn an_arrival_that_is_not_finite_is_refused(value in prop_oneof![
        Just("nan"), Just("+nan"), Just("-nan"), Just("inf"), Just("+inf"), Just("-inf"),
    ]) {
        let message = refused(value)?;
        prop_assert!(message.contains("finite"), "{}", message);
    }

    #[test]
    fn an_arrival_that_is_not_a_number_is_refused(value in prop_oneof![
        Just("\"50 s\"".to_string()),
        Just("true".to_string()),
        Just("[50.0]".to_string()),
    ]) {
        let message = refused(&value)?;
        prop_assert!(message.contains("invalid type") || message.contains("expected"), "{}", message);
    }

    #[test]
    fn a_finite_non_negative_arrival_is_taken_as_seconds(seconds in 0.0f64..1e5) {
        let (text, _) = with_arrival(&format!("{seconds:?}"));
        let loaded = parse(&text).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let id = loaded.cell.part_id(PART).ok_or_else(|| TestCaseError::fail("no part"))?;
        prop_assert_eq!(loaded.cell.part(id).available_at, seconds);
    }
}

#[test]
fn a_learned_arrival_needs_a_presence_input_and_plans_from_zero_until_measured() {
    let (signalled, _) = with_line(CRANFIELD_TOML, PART, "present_input = 2");
    let (text, _) = with_line(&signalled, PART, "available_at = \"learned\"");
    let learned = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let Some(id) = learned.part_id(PART) else { panic!("no {PART}") };
    assert!(learned.part(id).learned_arrival);
    assert_eq!(learned.part(id).available_at, 0.0);
    assert!(learned.parts.iter().filter(|p| p.name != PART).all(|p| !p.learned_arrival));

    let (alone, line) = with_line(CRANFIELD_TOML, PART, "available_at = \"learned\"");
    let (at, field, message) = finding(&alone);
    assert_eq!((at, field), (line, field_of("available_at")), "{message}");
    assert!(message.contains("present_input"), "{message}");

    let (word, _) = with_line(&signalled, PART, "available_at = \"soon\"");
    let Err(e) = parse(&word) else { panic!("\"soon\" was accepted") };
    assert!(e.to_string().contains("\"learned\""), "{e}");
}

fn field_of(key: &str) -> String {
    let loaded = reference();
    let Some(index) = loaded.cell.part_id(PART) else { panic!("no {PART}") };
    format!("parts[{}].{key}", index.index())
}
