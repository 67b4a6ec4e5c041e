//! The run's learning curves, through plotters' SVG backend as the experiment's figures are: the assembly time of
//! each physical episode against the greedy plan's expected time, the twin's map as it grew, and the mistakes on
//! the robot.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ReportError;
use super::data::RunData;

/// One line of a chart; a `None` point breaks it.
struct Series {
    label: String,
    colour: RGBColor,
    points: Vec<Option<(f64, f64)>>,
}

struct Chart<'a> {
    title: &'a str,
    x_desc: &'a str,
    y_desc: &'a str,
    series: Vec<Series>,
    /// Said in the middle when there is nothing to draw.
    empty: &'a str,
    /// Counts: the y axis from 0 in whole numbers.
    counts: bool,
    /// Where the legend hides the least.
    legend: SeriesLabelPosition,
}

fn ranges(chart: &Chart<'_>) -> Option<((f64, f64), (f64, f64))> {
    let pts: Vec<(f64, f64)> = chart.series.iter().flat_map(|s| s.points.iter().flatten().copied()).collect();
    if pts.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x1 - x0 < 1.0 {
        x0 -= 1.0;
        x1 += 1.0;
    }
    if chart.counts {
        return Some(((x0, x1), (0.0, (y1 * 1.05).ceil().max(1.0))));
    }
    let pad = ((y1 - y0) * 0.08).max(0.5);
    Some(((x0, x1), ((y0 - pad).max(if y0 >= 0.0 { 0.0 } else { f64::NEG_INFINITY }), y1 + pad)))
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart<'_>) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| ReportError::Figure {
        title: chart.title.to_string(),
        why: e.to_string(),
    };
    root.fill(&WHITE).map_err(err)?;
    let Some(((x0, x1), (y0, y1))) = ranges(chart) else {
        root.draw(&Text::new(chart.title, (20, 24), ("sans-serif", 16))).map_err(err)?;
        root.draw(&Text::new(chart.empty, (20, 120), ("sans-serif", 14).into_font().color(&BLACK.mix(0.6))))
            .map_err(err)?;
        root.present().map_err(err)?;
        return Ok(());
    };
    let mut c = ChartBuilder::on(root)
        .caption(chart.title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let whole = |v: &f64| format!("{v:.0}");
    let mut mesh = c.configure_mesh();
    mesh.x_desc(chart.x_desc).y_desc(chart.y_desc).light_line_style(WHITE.mix(0.0));
    // Episodes are whole: no 2.5th episode, and one label each while there are few.
    mesh.x_label_formatter(&whole);
    if x1 - x0 <= 12.0 {
        mesh.x_labels((x1 - x0).round() as usize + 1);
    }
    if chart.counts {
        mesh.y_label_formatter(&whole);
        if y1 <= 10.0 {
            mesh.y_labels(y1.round() as usize + 1);
        }
    }
    mesh.draw().map_err(err)?;
    for s in &chart.series {
        let colour = s.colour;
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in &s.points {
            match p {
                Some(p) => {
                    if let Some(r) = runs.last_mut() {
                        r.push(*p);
                    }
                }
                None => runs.push(Vec::new()),
            }
        }
        let mut first = true;
        for run in runs.into_iter().filter(|r| !r.is_empty()) {
            let line = c.draw_series(LineSeries::new(run.clone(), colour.stroke_width(2))).map_err(err)?;
            if first {
                line.label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
                first = false;
            }
            c.draw_series(run.into_iter().map(|p| Circle::new(p, 3, colour.filled()))).map_err(err)?;
        }
    }
    c.configure_series_labels()
        .position(chart.legend.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn svg(chart: &Chart<'_>) -> Result<String, ReportError> {
    let mut out = String::new();
    // Sized by what it holds: a point or two (or nothing) needs no full-height plot.
    let points = chart.series.iter().map(|s| s.points.iter().flatten().count()).max().unwrap_or(0);
    let height = if points <= 2 { 240 } else { 380 };
    {
        let root = SVGBackend::with_string(&mut out, (640, height)).into_drawing_area();
        draw(&root, chart)?;
    }
    Ok(out)
}

/// The greedy plan's expected time after each episode, from the planner's means of the times measured up to it
/// (None where a step of it had never been measured): the figure the planner's status gave after that episode.
fn plan_expected(data: &RunData, supply: &planner::Supply) -> Vec<Option<f64>> {
    data.phase2
        .iter()
        .map(|line| {
            let plan: Vec<ipc_types::PartId> = line.plan.iter().map(|&k| ipc_types::PartId(k)).collect();
            super::data::expected_time(&data.timings(line.episode), &plan, supply)
        })
        .collect()
}

/// A chart with nothing but zeros, said in a line instead of a full-size empty plot.
fn all_zero(title: &str, says: &str, episodes: usize) -> String {
    let (title, says) = (super::svg::esc(title), super::svg::esc(says));
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"74\" viewBox=\"0 0 640 74\" \
         font-family=\"sans-serif\" data-all-zero=\"true\"><rect width=\"640\" height=\"74\" fill=\"#fff\"/>\
         <text x=\"20\" y=\"24\" font-size=\"16\">{title}</text>\
         <text x=\"20\" y=\"52\" font-size=\"14\" fill=\"#1b6e3a\">{says}</text>\
         <line x1=\"20\" y1=\"62\" x2=\"620\" y2=\"62\" stroke=\"#ddd\"/>\
         <text x=\"20\" y=\"72\" font-size=\"9\" fill=\"#777\">episode 1</text>\
         <text x=\"620\" y=\"72\" font-size=\"9\" fill=\"#777\" text-anchor=\"end\">episode {episodes}</text></svg>"
    )
}

/// The three charts, as SVG elements with their captions.
pub fn render(data: &RunData, supply: &planner::Supply) -> Result<Vec<(&'static str, String, String)>, ReportError> {
    let episodes: Vec<f64> = (1..=data.phase2.len()).map(|e| e as f64).collect();
    let measured: Vec<Option<(f64, f64)>> = data
        .phase2
        .iter()
        .zip(&episodes)
        .map(|(l, &x)| l.physical.completed.then_some((x, l.physical.total_time_s)))
        .collect();
    let expected: Vec<Option<(f64, f64)>> =
        plan_expected(data, supply).into_iter().zip(&episodes).map(|(t, &x)| t.map(|t| (x, t))).collect();
    let time = svg(&Chart {
        title: "Assembly time per physical episode",
        x_desc: "physical episode",
        y_desc: "seconds",
        series: vec![
            Series { label: "measured (completed episodes)".into(), colour: RGBColor(31, 119, 180), points: measured },
            Series {
                label: "greedy plan, expected from the means so far".into(),
                colour: RGBColor(255, 127, 14),
                points: expected,
            },
        ],
        empty: "no physical episode in this data folder (phase 1 only)",
        counts: false,
        legend: SeriesLabelPosition::UpperRight,
    })?;
    let map = svg(&Chart {
        title: "The twin's map as it was learned",
        x_desc: "twin episode",
        y_desc: "evaluations",
        series: vec![
            Series {
                label: "evaluations recorded".into(),
                colour: RGBColor(44, 160, 44),
                points: data.progress.iter().map(|p| Some((p.twin_episode as f64, p.evaluations as f64))).collect(),
            },
            Series {
                label: "of which infeasible".into(),
                colour: RGBColor(214, 39, 40),
                points: data.progress.iter().map(|p| Some((p.twin_episode as f64, p.infeasible as f64))).collect(),
            },
        ],
        empty: "the journal records no twin episode",
        counts: true,
        legend: SeriesLabelPosition::UpperLeft,
    })?;
    let per = |f: &dyn Fn(&planner::PhysicalEpisode) -> f64| -> Vec<Option<(f64, f64)>> {
        data.phase2.iter().zip(&episodes).map(|(l, &x)| Some((x, f(&l.physical)))).collect()
    };
    let mistakes_chart = Chart {
        title: "Mistakes on the robot per physical episode",
        x_desc: "physical episode",
        y_desc: "count",
        series: vec![
            Series {
                label: "skills that failed".into(),
                colour: RGBColor(214, 39, 40),
                points: per(&|p| f64::from(p.failed)),
            },
            Series {
                label: "skills the twin had not passed".into(),
                colour: RGBColor(148, 103, 189),
                points: per(&|p| p.infeasible_executed(true) as f64),
            },
            Series {
                label: "dead ends (stuck)".into(),
                colour: RGBColor(127, 127, 127),
                points: per(&|p| f64::from(u8::from(p.stuck))),
            },
        ],
        empty: "no physical episode in this data folder (phase 1 only)",
        counts: true,
        legend: SeriesLabelPosition::UpperRight,
    };
    let zero = !data.phase2.is_empty()
        && mistakes_chart.series.iter().all(|s| s.points.iter().flatten().all(|(_, y)| *y == 0.0));
    let mistakes = if zero {
        all_zero(
            mistakes_chart.title,
            &format!("none in {} physical episodes: no failure, none unvetted, no dead end", data.phase2.len()),
            data.phase2.len(),
        )
    } else {
        svg(&mistakes_chart)?
    };
    Ok(vec![
        (
            "time",
            time,
            "Each physical episode's measured assembly time, and the expected time of the plan the planner would \
             follow after it, from the mean of every step measured so far."
                .to_string(),
        ),
        (
            "twin",
            map,
            "Distinct (state, skill) and transit evaluations the journal holds at each twin episode's end, and how \
             many of them the twin found infeasible."
                .to_string(),
        ),
        (
            "mistakes",
            mistakes,
            "What went wrong on the robot: skills that failed there, skills sent without the twin's pass, episodes \
             that ended in a dead end."
                .to_string(),
        ),
    ])
}
