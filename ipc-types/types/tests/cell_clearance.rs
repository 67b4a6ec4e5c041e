//! `tolerances.clearance`: optional, 0 when absent (and then the cell is the one it was before margins existed),
//! and any value that is not a finite, non-negative number of metres is refused, pointed at its file, line and
//! field.

use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, Embedded, LoadedCell};
use proptest::prelude::*;

const ORIGIN: &str = "margin.toml";
const FIELD: &str = "tolerances.clearance";

/// The reference cell with `clearance = value` as the last line of its `[tolerances]`, and that line's number.
fn with_clearance(value: &str) -> (String, usize) {
    let anchor = "rest_angular_speed_deg = 3.0";
    let Some(at) = CRANFIELD_TOML.find(anchor) else { panic!("the reference cell has no {anchor:?}") };
    let Some(end) = CRANFIELD_TOML[at..].find('\n').map(|i| at + i + 1) else { panic!("no line end") };
    let text = format!("{}clearance = {value}\n{}", &CRANFIELD_TOML[..end], &CRANFIELD_TOML[end..]);
    let line = CRANFIELD_TOML[..end].matches('\n').count() + 1;
    (text, line)
}

fn parse(text: &str) -> Result<LoadedCell, CellError> {
    cell::parse(text, Path::new(ORIGIN), &Embedded(&[]))
}

fn reference() -> LoadedCell {
    parse(CRANFIELD_TOML).unwrap_or_else(|e| panic!("the reference cell loads: {e}"))
}

/// The one finding about the clearance: in the file, on its line, naming its field.
fn refused(value: &str) -> Result<String, TestCaseError> {
    let (text, line) = with_clearance(value);
    match parse(&text) {
        Ok(_) => Err(TestCaseError::fail(format!("clearance = {value} was accepted"))),
        Err(CellError::Invalid { diagnostics }) => {
            prop_assert_eq!(diagnostics.len(), 1, "{:?}", diagnostics);
            let d = &diagnostics[0];
            prop_assert_eq!(d.file.as_path(), Path::new(ORIGIN));
            prop_assert_eq!(d.line, line, "{}", d);
            prop_assert_eq!(d.field.as_str(), FIELD, "{}", d);
            Ok(d.message.clone())
        }
        Err(e) => Err(TestCaseError::fail(format!("expected a finding, got {e}"))),
    }
}

#[test]
fn without_the_line_or_at_zero_the_cell_is_the_one_it_was() {
    let before = reference().cell;
    assert_eq!(before.tolerances.clearance, 0.0);
    let (text, _) = with_clearance("0.0");
    let zero = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(zero.fingerprint, before.fingerprint, "a margin of 0 asks for nothing: the same cell");
    let (text, _) = with_clearance("0.002");
    let margin = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(margin.tolerances.clearance, 0.002);
    assert_ne!(margin.fingerprint, before.fingerprint, "a margin changes outcomes: another cell");
    assert_eq!(margin.motion_fingerprint, before.motion_fingerprint, "but not the motions' times");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn a_negative_clearance_is_refused(metres in -1e3f64..-1e-12) {
        let message = refused(&format!("{metres:?}"))?;
        prop_assert!(message.contains("must not be negative"), "{}", message);
    }

    #[test]
    fn a_clearance_that_is_not_finite_is_refused(value in prop_oneof![
        Just("nan"), Just("+nan"), Just("-nan"), Just("inf"), Just("+inf"), Just("-inf"),
    ]) {
        let message = refused(value)?;
        prop_assert!(message.contains("finite"), "{}", message);
    }

    #[test]
    fn a_clearance_that_is_not_a_number_is_refused(value in prop_oneof![
        "\"[0-9]{1,3} mm\"".prop_map(|s| s),
        Just("true".to_string()),
        Just("[0.002]".to_string()),
        Just("{ metres = 0.002 }".to_string()),
        Just("1979-05-27".to_string()),
    ]) {
        let message = refused(&value)?;
        prop_assert!(message.contains("invalid type") || message.contains("expected"), "{}", message);
    }

    #[test]
    fn a_clearance_in_millimetres_is_refused_as_a_units_mistake(millimetres in 1u32..50) {
        let message = refused(&format!("{millimetres}.0"))?;
        prop_assert!(message.contains("the cell is in metres"), "{}", message);
    }

    #[test]
    fn a_finite_non_negative_clearance_is_taken_as_metres(metres in 0.0f64..0.05) {
        let (text, _) = with_clearance(&format!("{metres:?}"));
        let loaded = parse(&text).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(loaded.cell.tolerances.clearance, metres);
    }
}

/// The reference cell with `clearance = margin` and `allow_tight = list` ending its `[tolerances]`, and the
/// `allow_tight` line's number.
fn allowing(margin: &str, list: &str) -> (String, usize) {
    let (text, line) = with_clearance(margin);
    let anchor = format!("clearance = {margin}\n");
    let Some(at) = text.find(&anchor).map(|i| i + anchor.len()) else { panic!("no clearance line") };
    (format!("{}allow_tight = {list}\n{}", &text[..at], &text[at..]), line + 1)
}

#[test]
fn a_skill_allowed_tight_names_another_cell_and_one_without_keeps_its_name() {
    let (text, _) = with_clearance("0.0025");
    let margin = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let (text, _) = allowing("0.0025", "[]");
    let none = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    assert_eq!(none.fingerprint, margin.fingerprint, "an empty list allows nothing: the same cell");
    let (text, _) = allowing("0.0025", "[\"separator\"]");
    let allowed = parse(&text).unwrap_or_else(|e| panic!("{e}")).cell;
    let separator = allowed.part_id("separator").unwrap_or_else(|| panic!("separator"));
    assert!(allowed.tolerances.allow_tight.contains(separator));
    assert_eq!(allowed.tolerances.margin_of(separator), 0.0, "no margin for the allowed skill");
    let shaft = allowed.part_id("shaft").unwrap_or_else(|| panic!("shaft"));
    assert_eq!(allowed.tolerances.margin_of(shaft), 0.0025, "the others keep the cell's");
    assert_ne!(allowed.fingerprint, margin.fingerprint, "allowing changes outcomes: another cell");
    assert_eq!(allowed.motion_fingerprint, margin.motion_fingerprint);
}

#[test]
fn allow_tight_names_parts_of_the_cell_once_and_only_under_a_margin() {
    for (margin, list, field, says) in [
        ("0.0025", "[\"spearator\"]", "tolerances.allow_tight[0]", "there is no part called \"spearator\""),
        ("0.0025", "[\"separator\", \"separator\"]", "tolerances.allow_tight[1]", "appears twice"),
        ("0.0", "[\"separator\"]", "tolerances.allow_tight", "the cell keeps none"),
    ] {
        let (text, line) = allowing(margin, list);
        let Err(CellError::Invalid { diagnostics }) = parse(&text) else { panic!("{list} under {margin} accepted") };
        assert_eq!(diagnostics.len(), 1, "{diagnostics:?}");
        let d = &diagnostics[0];
        assert_eq!((d.field.as_str(), d.line), (field, line), "{d}");
        assert!(d.message.contains(says), "{d}");
    }
}
