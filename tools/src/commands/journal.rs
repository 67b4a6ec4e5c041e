//! `twinplan journal --data DIR`: what the planner's journal in DIR holds and whether it is whole, for operators
//! and for tests from outside. Exit 0 when the verdict is clean, 1 when it is not, 2 when DIR holds no journal.

use anyhow::anyhow;
use planner_daemon::journal::{self, Inspection, JournalError};

use crate::Outcome;
use crate::cli::{Global, JournalArgs};
use crate::exit::Failure;
use crate::output::emit;

pub fn run(global: &Global, args: &JournalArgs) -> Outcome {
    let path = args.data.join(journal::FILE_NAME);
    if !path.exists() {
        return Err(Failure::BadInput(anyhow!(
            "--data {}: there is no {} in it",
            args.data.display(),
            journal::FILE_NAME
        )));
    }
    // Compared with a cell only when one is named: without --cell the journal's own header says which cell it is.
    let cell = match &global.cell {
        Some(_) => Some(super::load_cell(global)?.0.cell),
        None => None,
    };
    let seen = journal::inspect(&path, cell.as_ref()).map_err(|e| match e {
        JournalError::Io { .. } => Failure::BadInput(e.into()),
        other => Failure::Failed(other.into()),
    })?;
    emit(global, &seen, print_text)?;
    if seen.integrity.clean {
        Ok(())
    } else {
        Err(Failure::shown(Failure::Failed(anyhow!("the journal {} is not clean", seen.path))))
    }
}

fn print_text(j: &Inspection) {
    println!(
        "journal {} (version {}), cell of {} parts, fingerprint {} / motion {}",
        j.path,
        j.version,
        j.parts.len(),
        j.cell_fingerprint,
        j.motion_fingerprint
    );
    println!(
        "{} records: {} evaluations, {} timing samples, {} executions not completed, {} flag changes",
        j.records, j.evaluations, j.timing_samples, j.executions_not_completed, j.flag_changes
    );
    println!("episodes: {} in the twin (phase 1), {} on the robot (phase 2)", j.twin_episodes, j.physical_episodes);
    if j.flags_in_force.is_empty() {
        println!("flags in force: none");
    }
    for f in &j.flags_in_force {
        let assembled = if f.assembled.is_empty() { "nothing".to_string() } else { f.assembled.join(", ") };
        let scope = if f.exact_state { "this state only" } else { "every state with its key" };
        println!("flag: {} with {assembled} assembled, {scope} ({})", f.skill, f.reason);
    }
    for f in &j.flag_history {
        let assembled = if f.assembled.is_empty() { "nothing".to_string() } else { f.assembled.join(", ") };
        let what = if f.set { "set" } else { "cleared" };
        let scope = if !f.set {
            ""
        } else if f.exact_state {
            ", this state only"
        } else {
            ", every state with its key"
        };
        let reason = if f.reason.is_empty() { "no reason given".to_string() } else { format!("reason {:?}", f.reason) };
        println!(
            "flag {what}: {} with {assembled} assembled{scope}; {reason}; after {} twin and {} physical episodes",
            f.skill, f.after_twin_episodes, f.after_physical_episodes
        );
    }
    if j.protective_stops.is_empty() {
        println!("protective stops: none");
    }
    for p in &j.protective_stops {
        let assembled = if p.assembled.is_empty() { "nothing".to_string() } else { p.assembled.join(", ") };
        println!(
            "protective stop: {} with {assembled} assembled, in physical episode {} ({})",
            p.skill, p.episode, p.detail
        );
    }
    if !j.samples.is_empty() {
        println!("samples per (previous skill, skill):");
    }
    for s in &j.samples {
        let previous = s.previous.as_deref().unwrap_or("home");
        println!(
            "  {previous:>20} > {:<20} {:>4} samples, mean {:.3} s ({:.3} to {:.3})",
            s.skill, s.count, s.mean_s, s.min_s, s.max_s
        );
    }
    if j.samples_rejected > 0 {
        println!("measured times not learned: {}", j.samples_rejected);
    }
    for r in &j.rejected {
        let previous = r.previous.as_deref().unwrap_or("home");
        let what = if r.unclaimed { "unclaimed" } else { "rejected" };
        println!(
            "  {what} request {}: {previous} > {} {} {:.3} s: {}",
            r.request_id, r.skill, r.outcome, r.seconds, r.reason
        );
    }
    let i = &j.integrity;
    let mut faults = Vec::new();
    if let Some(why) = &i.corrupt {
        faults.push(why.clone());
    }
    if let Some(at) = i.torn_tail_at {
        faults.push(format!("a torn last record at byte {at} (the planner cuts it when it starts)"));
    }
    if i.samples_recorded_twice > 0 {
        let ids: Vec<String> = i.duplicate_request_ids.iter().map(u64::to_string).collect();
        faults.push(format!("{} samples recorded twice (request ids {})", i.samples_recorded_twice, ids.join(", ")));
    }
    if i.evaluations_recorded_twice > 0 {
        faults.push(format!("{} evaluations recorded twice", i.evaluations_recorded_twice));
    }
    if i.records_for_another_cell > 0 {
        faults.push(format!("{} records name parts this cell does not have", i.records_for_another_cell));
    }
    if let Some(why) = &i.other_cell {
        faults.push(why.clone());
    }
    if j.version != journal::JOURNAL_VERSION {
        faults.push(format!("format version {}, this twinplan reads {}", j.version, journal::JOURNAL_VERSION));
    }
    if i.cell_changed {
        println!("note: the cell's fingerprints changed since; the planner migrates the journal when it starts");
    }
    if faults.is_empty() {
        println!("integrity: clean (checksums, no torn tail, every request id once, every record of this cell)");
    }
    for f in faults {
        println!("integrity: {f}");
    }
}
