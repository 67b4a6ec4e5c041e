//! The paper's figures as SVG, from an experiment's CSVs (`twinplan experiment --figures`): each with every
//! strategy the experiment ran, mean over the runs and a band of one standard deviation where the paper has one.
//!
//! - Fig. 7: impossible skills per phase-1 twin episode (the sequential variant: phase 1 on its own; a run whose
//!   phase 1 has ended makes no more mistakes and counts 0), log episode axis.
//! - Fig. 9: cumulative reward per physical episode, with and without pre-training.
//! - Fig. 5: convergence with and without the parallel twin: the greedy plan's true regret against the optimum,
//!   per physical episode, log episode axis.
//! - Fig. 10: total assembly time per physical episode, the first 200.
//!
//! Reads `DIR/runs/<strategy>-<variant>-<run>.csv` and `DIR/summary.json`; writes `DIR/figures/fig*.svg`.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, anyhow};
use planner_experiment::{EpisodeRow, Phase};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One run's rows, as the figures use them.
#[derive(Debug, Default)]
struct RunRows {
    /// Failures of each phase-1 twin episode (before any physical one), in order.
    phase1_failures: Vec<f64>,
    /// Per physical episode: total time, reward, regret (percent; None where the greedy plan was not feasible).
    total_time_s: Vec<f64>,
    reward: Vec<f64>,
    regret_pct: Vec<Option<f64>>,
}

/// Runs by (strategy, variant).
type Runs = BTreeMap<(String, String), Vec<RunRows>>;

fn read_runs(dir: &Path) -> anyhow::Result<Runs> {
    let runs_dir = dir.join("runs");
    let mut out: Runs = BTreeMap::new();
    let mut files: Vec<_> = std::fs::read_dir(&runs_dir)
        .with_context(|| format!("cannot read {}", runs_dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    for path in files {
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        let mut parts = stem.splitn(3, '-');
        let (Some(strategy), Some(variant), Some(_)) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let rows = read_run(&path)?;
        out.entry((strategy.to_string(), variant.to_string())).or_default().push(rows);
    }
    Ok(out)
}

/// One run's CSV, read by column name (see [`EpisodeRow`]).
fn read_run(path: &Path) -> anyhow::Result<RunRows> {
    let mut reader = csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let headers = reader.headers().with_context(|| format!("cannot read {}", path.display()))?.clone();
    let mut rows = RunRows::default();
    let mut record = csv::StringRecord::new();
    while reader.read_record(&mut record).with_context(|| format!("cannot read {}", path.display()))? {
        let row: EpisodeRow = record.deserialize(Some(&headers)).map_err(|e| row_error(path, &headers, &record, &e))?;
        match row.phase {
            Phase::Twin if row.physical_episode == 0 => rows.phase1_failures.push(f64::from(row.failures)),
            Phase::Twin => {}
            Phase::Physical => {
                rows.total_time_s.push(row.total_time_s.unwrap_or(f64::NAN));
                rows.reward.push(row.reward.unwrap_or(f64::NAN));
                rows.regret_pct.push(row.regret_pct);
            }
        }
    }
    Ok(rows)
}

/// Where a row failed to read: the file, the line and, when the reader knows it, the column by name and the text
/// found there.
fn row_error(
    path: &Path,
    headers: &csv::StringRecord,
    record: &csv::StringRecord,
    error: &csv::Error,
) -> anyhow::Error {
    let line = record.position().map_or(0, csv::Position::line);
    let csv::ErrorKind::Deserialize { err, .. } = error.kind() else {
        return anyhow!("{}, line {line}: {error}", path.display());
    };
    match err.field().and_then(|i| usize::try_from(i).ok()) {
        Some(column) => anyhow!(
            "{}, line {line}, column `{}`: {} (found `{}`)",
            path.display(),
            headers.get(column).unwrap_or_default(),
            err.kind(),
            record.get(column).unwrap_or_default()
        ),
        // A missing column is told by serde, which names it.
        None => anyhow!("{}, line {line}: {}", path.display(), err.kind()),
    }
}

/// Mean and standard deviation at each index over `series`, padding a shorter one with `pad` (None: it does not
/// count there).
fn mean_sd(series: &[Vec<f64>], pad: Option<f64>) -> Vec<(f64, f64)> {
    let len = series.iter().map(Vec::len).max().unwrap_or(0);
    (0..len)
        .map(|i| {
            let xs: Vec<f64> =
                series.iter().filter_map(|s| s.get(i).copied().or(pad)).filter(|x| x.is_finite()).collect();
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n.max(1.0);
            let var = if xs.len() > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
            (mean, var.sqrt())
        })
        .collect()
}

fn label(strategy: &str, variant: &str) -> String {
    let v = match variant {
        "pretrained_parallel" if strategy == "model" => "map in parallel",
        "pretrained_sequential" if strategy == "model" => "complete map first",
        "pretrained_parallel" => "pre-trained, parallel twin",
        "pretrained_sequential" => "pre-trained, no parallel twin",
        "no_pretraining" => "no pre-training",
        other => other,
    };
    format!("{strategy}: {v}")
}

fn colour(strategy: &str, variant: &str) -> RGBColor {
    match (strategy, variant) {
        ("paper", "pretrained_parallel") => RGBColor(31, 119, 180),
        ("paper", "pretrained_sequential") => RGBColor(120, 180, 230),
        ("paper", _) => RGBColor(90, 90, 90),
        ("model", "pretrained_parallel") => RGBColor(255, 127, 14),
        ("model", "pretrained_sequential") => RGBColor(214, 39, 40),
        ("model", _) => RGBColor(148, 103, 189),
        _ => RGBColor(44, 160, 44),
    }
}

/// One line (and its band) of a figure: x from 1.
struct Line {
    label: String,
    colour: RGBColor,
    points: Vec<(f64, f64, f64)>,
    band: bool,
}

struct Figure<'a> {
    file: &'a str,
    title: &'a str,
    x_desc: &'a str,
    y_desc: &'a str,
    log_x: bool,
    /// A dashed-free reference line at this y, with its label.
    reference: Option<(f64, &'a str)>,
    lines: Vec<Line>,
}

fn y_range(fig: &Figure<'_>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for l in &fig.lines {
        for &(_, m, s) in &l.points {
            let s = if l.band { s } else { 0.0 };
            lo = lo.min(m - s);
            hi = hi.max(m + s);
        }
    }
    if let Some((y, _)) = fig.reference {
        lo = lo.min(y);
        hi = hi.max(y);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure<'_>) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{}: {e}", fig.file);
    root.fill(&WHITE).map_err(err)?;
    let x_max = fig.lines.iter().map(|l| l.points.len()).max().unwrap_or(1).max(2) as f64;
    let (y_lo, y_hi) = y_range(fig);
    let mut builder = ChartBuilder::on(root);
    builder.caption(fig.title, ("sans-serif", 18)).margin(14).x_label_area_size(42).y_label_area_size(70);
    // Both coordinate kinds draw the same way; only the x axis differs.
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(fig.x_desc)
                .y_desc(fig.y_desc)
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(err)?;
            for l in &fig.lines {
                if l.band {
                    let upper = l.points.iter().enumerate().map(|(i, p)| ((i + 1) as f64, p.1 + p.2));
                    let lower = l.points.iter().enumerate().rev().map(|(i, p)| ((i + 1) as f64, p.1 - p.2));
                    let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
                    chart.draw_series(std::iter::once(Polygon::new(outline, l.colour.mix(0.18)))).map_err(err)?;
                }
            }
            if let Some((y, text)) = fig.reference {
                let line = vec![(1.0, y), (x_max, y)];
                chart
                    .draw_series(std::iter::once(PathElement::new(line, BLACK.mix(0.6).stroke_width(1))))
                    .map_err(err)?
                    .label(text)
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
            }
            for l in &fig.lines {
                let colour = l.colour;
                chart
                    .draw_series(LineSeries::new(
                        l.points.iter().enumerate().map(|(i, p)| ((i + 1) as f64, p.1)),
                        colour.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(l.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .draw()
                .map_err(err)?;
        }};
    }
    if fig.log_x {
        body!(builder.build_cartesian_2d((1.0..x_max).log_scale(), y_lo..y_hi).map_err(err)?);
    } else {
        body!(builder.build_cartesian_2d(1.0..x_max, y_lo..y_hi).map_err(err)?);
    }
    root.present().map_err(err)?;
    Ok(())
}

fn write_svg(dir: &Path, fig: &Figure<'_>) -> anyhow::Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 560)).into_drawing_area();
        draw(&root, fig)?;
    }
    let path = dir.join(fig.file);
    std::fs::write(&path, svg).with_context(|| format!("cannot write {}", path.display()))
}

fn line(strategy: &str, variant: &str, points: Vec<(f64, f64)>, band: bool) -> Line {
    Line {
        label: label(strategy, variant),
        colour: colour(strategy, variant),
        points: points.into_iter().map(|(m, s)| (0.0, m, s)).collect(),
        band,
    }
}

/// Writes the four figures into `dir/figures/`, from `dir`'s CSVs and summary.
pub fn write(dir: &Path) -> anyhow::Result<()> {
    let runs = read_runs(dir)?;
    let summary: serde_json::Value = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    let optimum = summary.get("optimal_time_s").and_then(serde_json::Value::as_f64);
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let strategies: Vec<String> = {
        let mut s: Vec<String> = runs.keys().map(|(s, _)| s.clone()).collect();
        s.dedup();
        s
    };
    let get = |s: &str, v: &str| runs.get(&(s.to_string(), v.to_string()));

    // Fig. 7: the phase-1 mistakes, from the sequential variant (phase 1 on its own).
    let mut lines = Vec::new();
    for s in &strategies {
        let Some(rs) = get(s, "pretrained_sequential").or_else(|| get(s, "pretrained_parallel")) else {
            continue;
        };
        let series: Vec<Vec<f64>> = rs.iter().map(|r| r.phase1_failures.clone()).collect();
        let v = if s == "model" { "pretrained_sequential" } else { "pretrained_parallel" };
        lines.push(Line { label: format!("{s}: phase 1"), ..line(s, v, mean_sd(&series, Some(0.0)), true) });
    }
    write_svg(
        &out,
        &Figure {
            file: "fig7_impossible_skills.svg",
            title: "Fig. 7: physically impossible skills per phase-1 twin episode (mean, band: one sd)",
            x_desc: "twin episode (log)",
            y_desc: "impossible skills and transits tried",
            log_x: true,
            reference: None,
            lines,
        },
    )?;

    // Fig. 9: cumulative reward, with and without pre-training.
    let mut lines = Vec::new();
    for s in &strategies {
        let pre = if s == "model" { "pretrained_sequential" } else { "pretrained_parallel" };
        for v in [pre, "no_pretraining"] {
            let Some(rs) = get(s, v) else {
                continue;
            };
            let series: Vec<Vec<f64>> = rs
                .iter()
                .map(|r| {
                    r.reward
                        .iter()
                        .scan(0.0, |acc, x| {
                            *acc += x;
                            Some(*acc / 1000.0)
                        })
                        .collect()
                })
                .collect();
            lines.push(line(s, v, mean_sd(&series, None), false));
        }
    }
    write_svg(
        &out,
        &Figure {
            file: "fig9_cumulative_reward.svg",
            title: "Fig. 9: cumulative reward with and without pre-training (mean over the runs)",
            x_desc: "physical episode",
            y_desc: "cumulative reward (thousands)",
            log_x: false,
            reference: None,
            lines,
        },
    )?;

    // Fig. 5: convergence with and without the parallel twin.
    let mut lines = Vec::new();
    for s in &strategies {
        for v in ["pretrained_parallel", "pretrained_sequential"] {
            let Some(rs) = get(s, v) else {
                continue;
            };
            let series: Vec<Vec<f64>> =
                rs.iter().map(|r| r.regret_pct.iter().map(|x| x.unwrap_or(f64::NAN)).collect()).collect();
            lines.push(line(s, v, mean_sd(&series, None), false));
        }
    }
    write_svg(
        &out,
        &Figure {
            file: "fig5_parallel_twin.svg",
            title: "Fig. 5: the greedy plan's true regret with and without the parallel twin (mean over the runs)",
            x_desc: "physical episode (log)",
            y_desc: "regret against the optimum (%)",
            log_x: true,
            reference: Some((0.5, "0.5 % (converged)")),
            lines,
        },
    )?;

    // Fig. 10: total assembly time per physical episode, the first 200.
    let mut lines = Vec::new();
    for s in &strategies {
        for v in ["pretrained_parallel", "pretrained_sequential"] {
            let Some(rs) = get(s, v) else {
                continue;
            };
            let series: Vec<Vec<f64>> = rs.iter().map(|r| r.total_time_s.iter().take(200).copied().collect()).collect();
            lines.push(line(s, v, mean_sd(&series, None), v == "pretrained_parallel" || s == "model"));
        }
    }
    write_svg(
        &out,
        &Figure {
            file: "fig10_assembly_time.svg",
            title: "Fig. 10: total assembly time per physical episode (mean, band: one sd)",
            x_desc: "physical episode",
            y_desc: "assembly time (s)",
            log_x: false,
            reference: optimum.map(|o| (o, "optimum (expected)")),
            lines,
        },
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_pad_or_skip_the_runs_that_ended() {
        let series = vec![vec![1.0, 3.0], vec![3.0]];
        let padded = mean_sd(&series, Some(0.0));
        assert_eq!(padded.len(), 2);
        assert_eq!(padded[0].0, 2.0);
        assert!((padded[0].1 - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(padded[1].0, 1.5);
        let skipped = mean_sd(&series, None);
        assert_eq!(skipped[1], (3.0, 0.0));
    }

    const HEADER: &str = "phase,episode,physical_episode,failures,valid,total_time_s,reward,greedy_expected_time_s,\
                          greedy_discounted_time_s,regret_pct,stop_p_within,estimated_regret_pct";

    /// `text` as a run's CSV in a fresh folder (kept alive by the returned guard), and what reading it gives.
    fn read_text(text: &str) -> (tempfile::TempDir, std::path::PathBuf, anyhow::Result<RunRows>) {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("model-pretrained_parallel-0.csv");
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        let rows = read_run(&path);
        (dir, path, rows)
    }

    fn rows_of(text: &str) -> RunRows {
        read_text(text).2.unwrap_or_else(|e| panic!("{e:#}"))
    }

    #[test]
    fn the_run_csv_is_read_by_column_name_whatever_the_order_and_extra_columns() {
        let written = format!(
            "{HEADER}\ntwin,1,0,3,0,,,,,,,\ntwin,2,1,1,0,,,,,,,\nphysical,1,1,0,1,75.5000,-75.5000,75.0000,40.0000,,,\n\
             physical,2,2,0,1,74.2500,-74.2500,74.2500,39.0000,0.2500,0.9000,0.1000\n"
        );
        let expected = rows_of(&written);
        assert_eq!(expected.phase1_failures, vec![3.0], "only the twin episodes before phase 2 count");
        assert_eq!(expected.total_time_s, vec![75.5, 74.25]);
        assert_eq!(expected.reward, vec![-75.5, -74.25]);
        assert_eq!(expected.regret_pct, vec![None, Some(0.25)]);
        let reordered = "note,regret_pct,reward,total_time_s,valid,failures,physical_episode,episode,phase,\
                         estimated_regret_pct,stop_p_within,greedy_discounted_time_s,greedy_expected_time_s\n\
                         a,,,,0,3,0,1,twin,,,,\n\
                         b,,,,0,1,1,2,twin,,,,\n\
                         c,,-75.5000,75.5000,1,0,1,1,physical,,,40.0000,75.0000\n\
                         d,0.2500,-74.2500,74.2500,1,0,2,2,physical,0.1000,0.9000,39.0000,74.2500\n";
        let read = rows_of(reordered);
        assert_eq!(read.phase1_failures, expected.phase1_failures);
        assert_eq!(read.total_time_s, expected.total_time_s);
        assert_eq!(read.reward, expected.reward);
        assert_eq!(read.regret_pct, expected.regret_pct);
    }

    #[test]
    fn the_writers_csv_reads_back() {
        let row = |phase, episode, physical_episode| EpisodeRow {
            phase,
            episode,
            physical_episode,
            failures: 2,
            valid: 1,
            total_time_s: (phase == Phase::Physical).then_some(80.0),
            reward: (phase == Phase::Physical).then_some(-80.0),
            greedy_expected_time_s: None,
            greedy_discounted_time_s: None,
            regret_pct: (phase == Phase::Physical).then_some(1.5),
            stop_p_within: None,
            estimated_regret_pct: None,
        };
        let text = planner_experiment::episode_csv::write(&[row(Phase::Twin, 1, 0), row(Phase::Physical, 1, 1)])
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(text.starts_with(&format!("{HEADER}\n")), "{text}");
        let read = rows_of(&text);
        assert_eq!(
            (read.phase1_failures, read.total_time_s, read.regret_pct),
            (vec![2.0], vec![80.0], vec![Some(1.5)])
        );
    }

    #[test]
    fn a_missing_column_is_named_with_the_file_and_the_line() {
        let without_reward = HEADER.replace(",reward,", ",");
        let (_dir, path, rows) = read_text(&format!("{without_reward}\nphysical,1,1,0,1,75.5000,,,,,\n"));
        let message = format!("{:#}", rows.err().unwrap_or_else(|| panic!("a missing column is an error")));
        assert!(message.contains(&path.display().to_string()), "{message}");
        assert!(message.contains("line 2") && message.contains("`reward`"), "{message}");
    }

    #[test]
    fn a_bad_number_is_named_by_its_line_and_column() {
        let text = format!("{HEADER}\ntwin,1,0,3,0,,,,,,,\nphysical,1,1,0,1,75.5000,-7x.5,,,,,\n");
        let (_dir, path, rows) = read_text(&text);
        let message = format!("{:#}", rows.err().unwrap_or_else(|| panic!("a bad number is an error")));
        assert!(message.contains(&path.display().to_string()), "{message}");
        assert!(
            message.contains("line 3") && message.contains("column `reward`") && message.contains("-7x.5"),
            "{message}"
        );
    }

    #[test]
    fn the_figures_are_drawn_from_an_experiments_csvs() {
        let dir = std::env::temp_dir().join(format!("twinplan-figures-{}", std::process::id()));
        let runs = dir.join("runs");
        std::fs::create_dir_all(&runs).unwrap_or_else(|e| panic!("{e}"));
        let head = "phase,episode,physical_episode,failures,valid,total_time_s,reward,greedy_expected_time_s,\
                    greedy_discounted_time_s,regret_pct,stop_p_within,estimated_regret_pct\n";
        for (name, failures) in [("paper-pretrained_sequential-0.csv", 1), ("model-pretrained_sequential-0.csv", 3)] {
            let mut csv = head.to_string();
            csv.push_str(&format!("twin,1,0,{failures},0,,,,,,,\ntwin,2,0,0,1,,,,,,,\n"));
            for e in 1..=5 {
                csv.push_str(&format!("physical,{e},{e},0,1,75.{e},-75.{e},75.0,40.0,0.{e},,\n"));
            }
            std::fs::write(runs.join(name), csv).unwrap_or_else(|e| panic!("{e}"));
        }
        std::fs::write(dir.join("summary.json"), "{\"optimal_time_s\": 74.8}").unwrap_or_else(|e| panic!("{e}"));
        write(&dir).unwrap_or_else(|e| panic!("{e}"));
        for f in ["fig5_parallel_twin", "fig7_impossible_skills", "fig9_cumulative_reward", "fig10_assembly_time"] {
            let svg = std::fs::read_to_string(dir.join("figures").join(format!("{f}.svg")))
                .unwrap_or_else(|e| panic!("{f}: {e}"));
            assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}");
            assert!(svg.contains("model"), "{f} names both strategies");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
