//! The map drawn state by state: every reachable state a circle in the column of how many parts are in, the
//! skills that succeed as lines between them, the learned plan's and the demonstrated order's paths over them.

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};
use twin_sim::key_map::MapState;

use super::{DEMO_MARK, Orders, PLAN_MARK, TOP, WIDTH, key_line, legend, names};
use crate::svg::{esc, px, skill_colour};

/// Where each state of the picture stands: columns by how many parts are in, rows spread over the tallest column.
struct StateLayout {
    columns: Vec<Vec<AssemblyState>>,
    at: BTreeMap<AssemblyState, (f64, f64)>,
    /// The height of a row, a state's radius, the height of the columns and the gap between them.
    row: f64,
    radius: f64,
    body: f64,
    gap: f64,
}

impl StateLayout {
    fn of(cell: &Cell, states: &[MapState], by_state: &BTreeMap<AssemblyState, MapState>) -> StateLayout {
        let layers = cell.part_count() + 1;
        let mut columns: Vec<Vec<AssemblyState>> = vec![Vec::new(); layers];
        for s in states {
            if let Some(c) = columns.get_mut(s.state.count() as usize) {
                c.push(s.state);
            }
        }
        order_columns(&mut columns, by_state);
        let tallest = columns.iter().map(Vec::len).max().unwrap_or(1).max(1) as f64;
        let row = if tallest <= 24.0 { 24.0 } else { (640.0 / tallest).max(10.0) };
        let radius = (row / 4.4).clamp(3.0, 5.5);
        let body = (tallest * row).max(200.0);
        let gap = (WIDTH - 140.0) / (layers.max(2) - 1) as f64;
        let mut layout = StateLayout { columns: Vec::new(), at: BTreeMap::new(), row, radius, body, gap };
        for (l, col) in columns.iter().enumerate() {
            let n = col.len().max(1) as f64;
            for (i, s) in col.iter().enumerate() {
                let x = layout.column_x(l);
                layout.at.insert(*s, (x, TOP + (i as f64 + 0.5) * body / n));
            }
        }
        layout.columns = columns;
        layout
    }

    fn column_x(&self, l: usize) -> f64 {
        70.0 + l as f64 * self.gap
    }
}

/// The map state by state; with how many steps of the plan and of the demonstrated order it follows.
pub(super) fn states_picture(cell: &Cell, states: &[MapState], orders: Orders<'_>) -> (String, Option<usize>, usize) {
    let by_state: BTreeMap<AssemblyState, MapState> = states.iter().map(|s| (s.state, *s)).collect();
    let layout = StateLayout::of(cell, states, &by_state);
    let body = layout.body;
    let mut out = column_headers(&layout);
    out.push_str(&state_edges(cell, states, &by_state, &layout));
    let (plan_steps, demo_steps) = order_paths(&mut out, cell, orders, &by_state, &layout);
    out.push_str(&state_circles(cell, states, &layout));
    let (colours, colours_h) = legend(cell, TOP + body + 26.0, WIDTH);
    out.push_str(&colours);
    let y = TOP + body + 26.0 + colours_h + 8.0;
    out.push_str(&key_line(
        y,
        &[
            (PLAN_MARK, "learned plan"),
            (DEMO_MARK, "demonstrated order (\u{2715}: the step that fails)"),
            ("<circle cx=\"15\" cy=\"0\" r=\"5.5\" fill=\"#bbb\" stroke=\"#777\"/>", "dead end"),
            ("<circle cx=\"15\" cy=\"0\" r=\"5.5\" fill=\"#2a9d8f\" stroke=\"#1b5e55\"/>", "complete"),
            (
                "<text x=\"12\" y=\"4\" fill=\"#d00000\">n</text>",
                "skills that fail in that state (hover a state for its parts)",
            ),
        ],
    ));
    let height = y + 22.0;
    let svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"map\" data-picture=\"states\" data-states=\"{}\" \
         width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">{out}</svg>",
        states.len(),
        w = px(WIDTH),
        h = px(height)
    );
    (svg, plan_steps, demo_steps)
}

/// Each column's header: how many parts are in its states.
fn column_headers(layout: &StateLayout) -> String {
    let layers = layout.columns.len();
    let mut out = String::new();
    for (l, column) in layout.columns.iter().enumerate() {
        let label = match l {
            0 => "empty".to_string(),
            l if l + 1 == layers => format!("{l} (complete)"),
            l => format!("{l} in"),
        };
        // The last column's header ends at the figure's edge, clear of the one before it.
        let (x, anchor) = if l + 1 == layers { (WIDTH - 8.0, "end") } else { (layout.column_x(l), "middle") };
        let _ = write!(
            out,
            "<text x=\"{}\" y=\"20\" text-anchor=\"{anchor}\" fill=\"#555\" data-column=\"{l}\" \
             data-states=\"{}\">{label}</text>",
            px(x),
            column.len()
        );
    }
    out
}

/// A line for every skill that succeeds, from its state to the next, faint where it leads to a dead end.
fn state_edges(
    cell: &Cell,
    states: &[MapState],
    by_state: &BTreeMap<AssemblyState, MapState>,
    layout: &StateLayout,
) -> String {
    let at = &layout.at;
    let mut out = String::new();
    out.push_str("<g data-layer=\"edges\">");
    for s in states {
        for k in s.successes.parts() {
            let (Some(a), Some(b)) = (at.get(&s.state), at.get(&s.state.with(k))) else { continue };
            let alive = by_state.get(&s.state.with(k)).is_some_and(|t| t.on_complete_path);
            let _ = write!(
                out,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"1.3\" stroke-opacity=\"{}\">\
                 <title>{} after {}</title></line>",
                px(a.0),
                px(a.1),
                px(b.0),
                px(b.1),
                skill_colour(k),
                if alive { 0.6 } else { 0.22 },
                esc(&cell.part(k).name),
                esc(&names(cell, s.state))
            );
        }
    }
    out.push_str("</g>");
    out
}

/// The demonstrated order's path to where it fails and the learned plan's; how many steps of each the map holds.
fn order_paths(
    out: &mut String,
    cell: &Cell,
    orders: Orders<'_>,
    by_state: &BTreeMap<AssemblyState, MapState>,
    layout: &StateLayout,
) -> (Option<usize>, usize) {
    let (at, gap) = (&layout.at, layout.gap);
    // An order's path: from the empty state while each skill succeeds in the map.
    let walk = |order: &[PartId], upto: usize| -> Vec<(f64, f64)> {
        let mut s = AssemblyState::EMPTY;
        let mut pts = vec![at.get(&s).copied().unwrap_or((layout.column_x(0), TOP))];
        for &k in order.iter().take(upto) {
            let Some(&p) = by_state.get(&s).filter(|m| m.successes.contains(k)).and_then(|_| at.get(&s.with(k))) else {
                break;
            };
            s = s.with(k);
            pts.push(p);
        }
        pts
    };
    let poly = |pts: &[(f64, f64)]| pts.iter().map(|(x, y)| format!("{},{}", px(*x), px(*y))).collect::<Vec<_>>();
    let upto = orders.fails_at.unwrap_or(orders.demonstrated.len());
    let demo = walk(orders.demonstrated, upto);
    let demo_steps = demo.len() - 1;
    let _ = write!(
        out,
        "<polyline data-path=\"demonstrated\" data-steps=\"{demo_steps}\" points=\"{}\" fill=\"none\" \
         stroke=\"#e76f51\" stroke-width=\"3\" stroke-dasharray=\"7 4\"/>",
        poly(&demo).join(" ")
    );
    // Where it fails: the step after its last state, a short stub towards the next column and the skill's name.
    let fail_at = orders.fails_at.or((demo_steps < orders.demonstrated.len()).then_some(demo_steps));
    if let (Some(i), Some(&(x, y))) = (fail_at, demo.last())
        && let Some(&k) = orders.demonstrated.get(i)
    {
        let _ = write!(
            out,
            "<g data-fails=\"{}\"><line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#d00000\" stroke-width=\"2.5\" \
             stroke-dasharray=\"3 3\"/><text x=\"{}\" y=\"{}\" fill=\"#d00000\" font-weight=\"bold\" stroke=\"#fff\" \
             stroke-width=\"3\" paint-order=\"stroke\">\u{2715} step {}: {}</text></g>",
            esc(&cell.part(k).name),
            px(x),
            px(y),
            px(x + gap * 0.4),
            px(y - 14.0),
            px(x + gap * 0.4 + 2.0),
            px(y - 16.0),
            i + 1,
            esc(&cell.part(k).name)
        );
    }
    let mut plan_steps = None;
    if let Some(plan) = orders.plan {
        let pts = walk(plan, plan.len());
        plan_steps = Some(pts.len() - 1);
        let _ = write!(
            out,
            "<polyline data-path=\"plan\" data-steps=\"{}\" points=\"{}\" fill=\"none\" stroke=\"#1d3557\" \
             stroke-width=\"4\" stroke-opacity=\"0.85\" stroke-linejoin=\"round\"/>",
            pts.len() - 1,
            poly(&pts).join(" ")
        );
    }
    (plan_steps, demo_steps)
}

/// Every state as a circle: dead ends grey, the complete assembly green, with how many skills fail there.
fn state_circles(cell: &Cell, states: &[MapState], layout: &StateLayout) -> String {
    let full = AssemblyState::full(cell.part_count());
    let (at, row, radius) = (&layout.at, layout.row, layout.radius);
    let mut out = String::new();
    out.push_str("<g data-layer=\"states\">");
    for s in states {
        let Some(&(x, y)) = at.get(&s.state) else { continue };
        let failing: Vec<&str> = cell
            .part_ids()
            .filter(|&k| !s.state.contains(k) && !s.successes.contains(k))
            .map(|k| cell.part(k).name.as_str())
            .collect();
        let dead = !s.on_complete_path;
        let (fill, stroke) = if s.state == full {
            ("#2a9d8f", "#1b5e55")
        } else if dead {
            ("#bbbbbb", "#777")
        } else {
            ("#ffffff", "#1d3557")
        };
        let mut tip = names(cell, s.state);
        if dead {
            tip.push_str("\ndead end: no complete assembly from here");
        }
        if !failing.is_empty() {
            let _ = write!(tip, "\nfails here: {}", failing.join(", "));
        }
        let _ = write!(
            out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"1.5\" \
             data-state=\"{}\"{}><title>{}</title></circle>",
            px(x),
            px(y),
            px(radius),
            s.state.0,
            if dead { " data-dead=\"true\"" } else { "" },
            esc(&tip)
        );
        if !failing.is_empty() && row >= 16.0 {
            let _ = write!(
                out,
                "<text x=\"{}\" y=\"{}\" font-size=\"9\" fill=\"#d00000\">{}</text>",
                px(x + radius + 1.5),
                px(y - radius),
                failing.len()
            );
        }
    }
    out.push_str("</g>");
    out
}

/// Orders each column by the mean position of its neighbours in the columns before and after (a few sweeps of
/// the barycentre heuristic), so that the skills between columns cross as little as it easily can.
fn order_columns(columns: &mut [Vec<AssemblyState>], states: &BTreeMap<AssemblyState, MapState>) {
    let position = |col: &[AssemblyState]| -> BTreeMap<AssemblyState, f64> {
        let n = col.len().max(1) as f64;
        col.iter().enumerate().map(|(i, s)| (*s, (i as f64 + 0.5) / n)).collect()
    };
    let successes = |s: &AssemblyState| states.get(s).map_or(AssemblyState::EMPTY, |m| m.successes);
    let mean = |ps: Vec<f64>| if ps.is_empty() { 0.5 } else { ps.iter().sum::<f64>() / ps.len() as f64 };
    for _ in 0..4 {
        for l in 1..columns.len() {
            let before = position(&columns[l - 1]);
            let key = |s: &AssemblyState| {
                mean(
                    before
                        .iter()
                        .filter(|(p, _)| successes(p).parts().any(|k| p.with(k) == *s))
                        .map(|(_, v)| *v)
                        .collect(),
                )
            };
            columns[l].sort_by(|a, b| key(a).total_cmp(&key(b)).then(a.cmp(b)));
        }
        for l in (0..columns.len().saturating_sub(1)).rev() {
            let after = position(&columns[l + 1]);
            let key =
                |s: &AssemblyState| mean(successes(s).parts().filter_map(|k| after.get(&s.with(k)).copied()).collect());
            columns[l].sort_by(|a, b| key(a).total_cmp(&key(b)).then(a.cmp(b)));
        }
    }
}
