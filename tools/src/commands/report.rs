//! `twinplan report --data DIR --out DIR`: the run in DIR as one self-contained HTML page, OUT/report.html.

use std::path::PathBuf;

use anyhow::anyhow;
use serde::Serialize;

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, ReportArgs};
use crate::exit::Failure;
use crate::output::emit;
use run_report as report;

/// The page's file name in the output folder.
pub const PAGE: &str = "report.html";

#[derive(Debug, Serialize)]
struct Written {
    report: PathBuf,
    bytes: usize,
    #[serde(flatten)]
    summary: report::Summary,
}

pub fn run(global: &Global, args: &ReportArgs) -> Outcome {
    // The run's own cell, kept in its data folder, unless another is named.
    let kept = args.data.join(super::KEPT_CELL).join("cell.toml");
    let (loaded, origin) = match &global.cell {
        None if kept.exists() => (ipc_types::cell::load(&kept)?, kept.display().to_string()),
        _ => load_cell(global)?,
    };
    let cell = &loaded.cell;
    let data = report::data::read(&args.data).map_err(|e| Failure::BadInput(e.into()))?;
    report::data::check_cell(&data, cell, &origin).map_err(|e| Failure::BadInput(e.into()))?;
    let twin = twin_sim::Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?;
    let page = report::build(cell, &data, &twin).map_err(|e| Failure::Internal(e.into()))?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::BadInput(anyhow!("--out {}: cannot create the folder: {e}", args.out.display())))?;
    let path = args.out.join(PAGE);
    std::fs::write(&path, &page.html)
        .map_err(|e| Failure::BadInput(anyhow!("--out {}: cannot write {PAGE}: {e}", args.out.display())))?;
    let written = Written { report: path, bytes: page.html.len(), summary: page.summary };
    emit(global, &written, |w| {
        println!(
            "{} ({} figures, {} of them failures; {:.1} MB)",
            w.report.display(),
            w.summary.figures,
            w.summary.failure_figures,
            w.bytes as f64 / 1e6
        );
        for why in &w.summary.map_limits {
            println!("the map is limited, its figures are bounds: {why}");
        }
    })
}
