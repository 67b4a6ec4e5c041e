//! Progress on a terminal; with `--format json` on a terminal, silence; when stderr is not a terminal (a log file,
//! a pipe), plain lines for the milestones (`plain`), one per event, that read well in a file.
//!
//! Honest about what is known: a bar only once the total is known (episodes, runs); a spinner with a count while
//! work is still being discovered (the twin's map grows as states are found), never a full bar that falls back.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::{Format, Global};

fn watched(global: &Global) -> bool {
    global.format == Format::Text && std::io::stderr().is_terminal()
}

/// Whether milestones go to stderr as plain lines: stderr is not a terminal (so no bar is drawn) and `-q` was not
/// given.
pub fn plain(global: &Global) -> bool {
    !global.quiet && !std::io::stderr().is_terminal()
}

/// A bar for `what`, `total` steps long, hidden unless a person is watching stderr.
pub fn bar(global: &Global, what: &str, total: u64) -> ProgressBar {
    if !watched(global) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar
}

/// A spinner with a count for work whose total is not known yet; [`Found::update`] says how much is done and
/// how much has been found so far.
pub fn counter(global: &Global, what: &str) -> Found {
    if !watched(global) {
        return Found { spinner: ProgressBar::hidden(), what: what.to_string() };
    }
    let spinner = ProgressBar::new_spinner();
    let style =
        ProgressStyle::with_template("{spinner} {msg} {elapsed}").unwrap_or_else(|_| ProgressStyle::default_spinner());
    spinner.set_style(style);
    spinner.enable_steady_tick(Duration::from_millis(120));
    spinner.set_message(what.to_string());
    Found { spinner, what: what.to_string() }
}

/// A count of discovered work, as a spinner.
#[derive(Debug)]
pub struct Found {
    spinner: ProgressBar,
    what: String,
}

impl Found {
    pub fn update(&self, done: usize, found: usize) {
        self.spinner.set_message(format!("{}: {done} done, {found} found so far", self.what));
    }

    pub fn finish(&self) {
        self.spinner.finish_and_clear();
    }
}
