//! `parse` turns any text into a cell or into findings, and never panics.
//!
//! Every finding it returns has a place in the file (a line and column within the text) and a message.

use std::io;
use std::ops::Range;
use std::path::Path;

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, CellFiles, Embedded};
use proptest::prelude::*;

/// Parses `text` and checks what comes back is well formed.
fn parse_checked(text: &str, files: &dyn CellFiles) -> Result<(), TestCaseError> {
    match cell::parse(text, Path::new("fuzzed.toml"), files) {
        Ok(_) => Ok(()),
        Err(CellError::Invalid { diagnostics }) => {
            prop_assert!(!diagnostics.is_empty(), "rejected without a finding");
            let lines = text.matches('\n').count() + 1;
            for d in &diagnostics {
                prop_assert!((1..=lines).contains(&d.line), "line {} outside the text: {d}", d.line);
                prop_assert!(d.column >= 1, "column 0: {d}");
                prop_assert!(!d.message.is_empty(), "no message: {d}");
            }
            Ok(())
        }
        Err(e) => Err(TestCaseError::fail(format!("parse cannot fail to read: {e}"))),
    }
}

/// The byte ranges of the number tokens of a TOML text (outside strings and comments).
fn number_tokens(text: &str) -> Vec<Range<usize>> {
    let bytes = text.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    let (mut in_string, mut in_comment) = (false, false);
    while i < bytes.len() {
        let b = bytes[i];
        if in_comment {
            in_comment = b != b'\n';
        } else if in_string {
            if b == b'\\' {
                i += 1;
            } else if b == b'"' {
                in_string = false;
            }
        } else if b == b'#' {
            in_comment = true;
        } else if b == b'"' {
            in_string = true;
        } else if b.is_ascii_digit() || b == b'-' || b == b'+' {
            let start = i;
            while i < bytes.len() && matches!(bytes[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+' | b'_') {
                i += 1;
            }
            tokens.push(start..i);
            continue;
        }
        i += 1;
    }
    tokens
}

/// Mesh bytes for the one file a cell names.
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

/// The reference cell with the separator's shape switched to a mesh at `path`.
fn separator_as_mesh(path: &str) -> String {
    let Some(name) = CRANFIELD_TOML.find("name = \"separator\"\n") else {
        panic!("the reference cell has no separator");
    };
    let Some(start) = CRANFIELD_TOML[name..].find("shape = {").map(|i| name + i) else {
        panic!("the separator has no shape");
    };
    let Some(end) = CRANFIELD_TOML[start..].find("] }\n").map(|i| start + i + 3) else {
        panic!("the separator's shape does not end");
    };
    format!(
        "{}shape = {{ type = \"mesh\", path = \"{path}\", scale = 0.001 }}{}",
        &CRANFIELD_TOML[..start],
        &CRANFIELD_TOML[end..]
    )
}

/// What a number token is replaced by: anything, or something close to a number.
fn replacement() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<String>(),
        "[-+]?[0-9_]{0,24}(\\.[0-9_]{0,12})?([eE][-+]?[0-9]{0,4})?",
        "[-+]?(nan|inf|0x[0-9a-f]{1,17}|0o7{1,23}|0b1{1,65})",
        "[\\[\\]{}\",=#. \\n\\r\\tinfa0-9-]{0,12}",
    ]
}

/// How many integers and floats a TOML value holds.
fn count_numbers(value: &toml::Value) -> usize {
    match value {
        toml::Value::Integer(_) | toml::Value::Float(_) => 1,
        toml::Value::Array(items) => items.iter().map(count_numbers).sum(),
        toml::Value::Table(table) => table.values().map(count_numbers).sum(),
        _ => 0,
    }
}

#[test]
fn the_number_scanner_finds_every_number_of_the_reference_cell() {
    let tokens = number_tokens(CRANFIELD_TOML);
    let table: toml::Table = toml::from_str(CRANFIELD_TOML).unwrap();
    assert_eq!(
        tokens.len(),
        count_numbers(&toml::Value::Table(table)),
        "the scanner does not see the numbers toml sees"
    );
    for range in tokens {
        let token = &CRANFIELD_TOML[range];
        assert!(token.replace('_', "").parse::<f64>().is_ok(), "{token:?} is not a number");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        parse_checked(&String::from_utf8_lossy(&bytes), &Embedded(&[]))?;
    }

    #[test]
    fn the_reference_cell_truncated_anywhere_never_panics(cut in 0..=CRANFIELD_TOML.len()) {
        let mut cut = cut;
        while !CRANFIELD_TOML.is_char_boundary(cut) {
            cut -= 1;
        }
        parse_checked(&CRANFIELD_TOML[..cut], &Embedded(&[]))?;
    }

    #[test]
    fn any_number_replaced_by_any_string_never_panics(
        which in any::<prop::sample::Index>(),
        new in replacement(),
    ) {
        let tokens = number_tokens(CRANFIELD_TOML);
        let range = tokens[which.index(tokens.len())].clone();
        let text = format!("{}{new}{}", &CRANFIELD_TOML[..range.start], &CRANFIELD_TOML[range.end..]);
        parse_checked(&text, &Embedded(&[]))?;
    }

    #[test]
    fn arbitrary_mesh_bytes_never_panic(
        obj in any::<bool>(),
        bytes in proptest::collection::vec(any::<u8>(), 0..2048),
    ) {
        let name = if obj { "x.obj" } else { "x.stl" };
        parse_checked(&separator_as_mesh(name), &OneFile(name, bytes))?;
    }

    #[test]
    fn mesh_text_never_panics(
        obj in any::<bool>(),
        lines in proptest::collection::vec(
            "(v|f|vn|vt|solid|facet normal|outer loop|vertex|endloop|endfacet|endsolid)( [-+]?[0-9]{1,3}(\\.[0-9])?(/[0-9]?)?){0,4}",
            0..40,
        ),
    ) {
        let name = if obj { "x.obj" } else { "x.stl" };
        let text = lines.join("\n");
        parse_checked(&separator_as_mesh(name), &OneFile(name, text.into_bytes()))?;
    }
}
