//! Finding fields in the cell file's text.
//!
//! Validation works on typed values, which have lost their place in the file. The file is parsed once into toml's
//! spanned tree as well, so that any finding can be pointed at the line of the field it names, and so that a serde
//! error (which knows a byte span but not a field) can be given the field path that contains it.

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeArray, DeTable, DeValue};

/// One step of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Step {
    Key(&'static str),
    Index(usize),
}

/// A field path, written the way a user reads it: `parts[3].shape.radius`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct FieldPath(pub Vec<Step>);

impl FieldPath {
    pub fn root() -> FieldPath {
        FieldPath(Vec::new())
    }

    #[must_use]
    pub fn key(&self, key: &'static str) -> FieldPath {
        let mut steps = self.0.clone();
        steps.push(Step::Key(key));
        FieldPath(steps)
    }

    #[must_use]
    pub fn index(&self, index: usize) -> FieldPath {
        let mut steps = self.0.clone();
        steps.push(Step::Index(index));
        FieldPath(steps)
    }

    pub fn render(&self) -> String {
        let mut out = String::new();
        for step in &self.0 {
            match step {
                Step::Key(key) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(key);
                }
                Step::Index(i) => out.push_str(&format!("[{i}]")),
            }
        }
        out
    }
}

/// The spanned document.
pub(crate) struct Document<'a> {
    root: Spanned<DeTable<'a>>,
}

impl<'a> Document<'a> {
    pub fn new(root: Spanned<DeTable<'a>>) -> Document<'a> {
        Document { root }
    }

    /// The span of the deepest node along `path` that exists: a missing field points at its table.
    pub fn span_of(&self, path: &FieldPath) -> Range<usize> {
        let mut span = self.root.span();
        let mut table: Option<&DeTable<'a>> = Some(self.root.get_ref());
        let mut array: Option<&DeArray<'a>> = None;
        for step in &path.0 {
            let next = match (step, table, array) {
                (Step::Key(key), Some(t), _) => t.get(*key),
                (Step::Index(i), _, Some(a)) => a.get(*i),
                _ => None,
            };
            let Some(next) = next else { break };
            span = next.span();
            table = next.get_ref().as_table();
            array = match next.get_ref() {
                DeValue::Array(a) => Some(a),
                _ => None,
            };
        }
        span
    }

    /// The path of the innermost field whose value contains `offset`.
    pub fn path_at(&self, offset: usize) -> String {
        let mut out = String::new();
        walk_table(self.root.get_ref(), offset, &mut out);
        out
    }

    /// Every float written as `nan` or `inf`, with its path and span: no field of a cell may be non-finite.
    pub fn non_finite_numbers(&self) -> Vec<(String, Range<usize>)> {
        let mut found = Vec::new();
        collect_non_finite_table(self.root.get_ref(), String::new(), &mut found);
        found
    }
}

/// The byte range a value covers in the text. toml gives a table only the span of its header, so a table's
/// extent is the union of its header and everything in it.
fn extent(value: &Spanned<DeValue<'_>>) -> Range<usize> {
    let mut range = value.span();
    let mut widen = |r: Range<usize>| {
        range.start = range.start.min(r.start);
        range.end = range.end.max(r.end);
    };
    match value.get_ref() {
        DeValue::Table(t) => {
            for (key, child) in t.iter() {
                widen(key.span());
                widen(extent(child));
            }
        }
        DeValue::Array(items) => {
            for item in items.iter() {
                widen(extent(item));
            }
        }
        _ => {}
    }
    range
}

fn walk_table(table: &DeTable<'_>, offset: usize, out: &mut String) {
    for (key, value) in table.iter() {
        let inside = extent(value);
        let key_span = key.span();
        let start = inside.start.min(key_span.start);
        let end = inside.end.max(key_span.end);
        // Half-open ranges would miss an error reported at a value's last byte.
        if (start..=end).contains(&offset) {
            if !out.is_empty() {
                out.push('.');
            }
            out.push_str(key.get_ref());
            walk_value(value.get_ref(), offset, out);
            return;
        }
    }
}

fn walk_value(value: &DeValue<'_>, offset: usize, out: &mut String) {
    match value {
        DeValue::Table(t) => walk_table(t, offset, out),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let range = extent(item);
                if (range.start..=range.end).contains(&offset) {
                    out.push_str(&format!("[{i}]"));
                    walk_value(item.get_ref(), offset, out);
                    return;
                }
            }
        }
        _ => {}
    }
}

fn collect_non_finite_table(table: &DeTable<'_>, prefix: String, found: &mut Vec<(String, Range<usize>)>) {
    for (key, value) in table.iter() {
        let path = if prefix.is_empty() { key.get_ref().to_string() } else { format!("{prefix}.{}", key.get_ref()) };
        collect_non_finite_value(value, path, found);
    }
}

fn collect_non_finite_value(value: &Spanned<DeValue<'_>>, path: String, found: &mut Vec<(String, Range<usize>)>) {
    match value.get_ref() {
        DeValue::Float(f) => {
            let text = f.as_str().trim_start_matches(['+', '-']);
            if text == "nan" || text == "inf" {
                found.push((path, value.span()));
            }
        }
        DeValue::Table(t) => collect_non_finite_table(t, path, found),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                collect_non_finite_value(item, format!("{path}[{i}]"), found);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_innermost_field_at_an_offset() {
        let text = "[[parts]]\nname = \"a\"\n[[parts]]\nname = \"b\"\nmass = 2.0\n";
        let doc = Document::new(DeTable::parse(text).unwrap_or_else(|e| panic!("{e}")));
        let offset = text.find("2.0").unwrap_or(0);
        assert_eq!(doc.path_at(offset), "parts[1].mass");
        let span = doc.span_of(&FieldPath::root().key("parts").index(1).key("mass"));
        assert_eq!(&text[span], "2.0");
    }

    #[test]
    fn a_missing_field_points_at_its_table() {
        let text = "[robot]\nreach = 1.0\n";
        let doc = Document::new(DeTable::parse(text).unwrap_or_else(|e| panic!("{e}")));
        let span = doc.span_of(&FieldPath::root().key("robot").key("home"));
        assert_eq!(&text[span], "[robot]");
    }

    #[test]
    fn reports_nan_and_inf_with_their_paths() {
        let text = "a = nan\nb = [1.0, -inf]\nc = { d = 2.0 }\n";
        let doc = Document::new(DeTable::parse(text).unwrap_or_else(|e| panic!("{e}")));
        let found: Vec<String> = doc.non_finite_numbers().into_iter().map(|(p, _)| p).collect();
        assert_eq!(found, vec!["a".to_string(), "b[1]".to_string()]);
    }
}
