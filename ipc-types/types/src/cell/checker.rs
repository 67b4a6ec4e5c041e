//! What every check of a cell file reports to: the file, its text and spanned document for pointing at a line
//! and field, the files it may read, and the errors and warnings found so far.

use std::path::PathBuf;

use super::CellFiles;
use super::diagnostic::{Diagnostic, line_column};
use super::locate::{Document, FieldPath};

pub(crate) struct Checker<'a> {
    pub file: PathBuf,
    pub text: &'a str,
    pub doc: &'a Document<'a>,
    pub files: &'a dyn CellFiles,
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn diagnostic(&self, path: &FieldPath, message: String) -> Diagnostic {
        let span = self.doc.span_of(path);
        let (line, column) = line_column(self.text, span.start);
        Diagnostic { file: self.file.clone(), line, column, field: path.render(), message }
    }

    pub(super) fn error(&mut self, path: &FieldPath, message: impl Into<String>) {
        let d = self.diagnostic(path, message.into());
        self.errors.push(d);
    }

    pub(super) fn warn(&mut self, path: &FieldPath, message: impl Into<String>) {
        let d = self.diagnostic(path, message.into());
        self.warnings.push(d);
    }
}
