//! The feasibility map as the journal holds it: every state reachable from the empty one through skills the twin
//! passed, in columns by how many parts are in, with the skills between them; the learned plan drawn over it, the
//! demonstrated order up to where it fails, and the dead ends (states from which no complete assembly follows).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};

use super::data::RunData;
use super::svg::{esc, px, skill_colour};

const WIDTH: f64 = 1300.0;
const TOP: f64 = 40.0;
const ROW: f64 = 24.0;

/// What the map holds, for the summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct MapCounts {
    pub states: usize,
    pub feasible_pairs: usize,
    pub dead_ends: usize,
    /// States the journal has not explored to the end (neither alive nor certainly dead).
    pub unexplored: usize,
}

fn names(cell: &Cell, state: AssemblyState) -> String {
    let n: Vec<&str> =
        state.parts().filter(|k| k.index() < cell.parts.len()).map(|k| cell.part(k).name.as_str()).collect();
    if n.is_empty() { "nothing assembled".into() } else { n.join(", ") }
}

pub fn render(
    cell: &Cell,
    data: &RunData,
    plan: Option<&[PartId]>,
    demonstrated: &[PartId],
    fails_at: Option<usize>,
) -> (String, MapCounts) {
    let full = AssemblyState::full(cell.part_count());
    let mut edges: BTreeMap<AssemblyState, Vec<PartId>> = BTreeMap::new();
    let mut reached: BTreeSet<AssemblyState> = BTreeSet::from([AssemblyState::EMPTY]);
    let mut frontier = vec![AssemblyState::EMPTY];
    while let Some(state) = frontier.pop() {
        let next: Vec<PartId> = cell
            .part_ids()
            .filter(|&k| !state.contains(k))
            .filter(|&k| data.skill(state, k).is_some_and(|a| a.outcome.is_success()))
            .collect();
        for &k in &next {
            if reached.insert(state.with(k)) {
                frontier.push(state.with(k));
            }
        }
        edges.insert(state, next);
    }
    // States from which the full assembly can still be reached.
    let mut alive: BTreeSet<AssemblyState> = BTreeSet::from([full]);
    let mut by_size: Vec<AssemblyState> = reached.iter().copied().collect();
    by_size.sort_by_key(|s| std::cmp::Reverse(s.count()));
    for &s in &by_size {
        if edges.get(&s).is_some_and(|ks| ks.iter().any(|&k| alive.contains(&s.with(k)))) {
            alive.insert(s);
        }
    }
    // A state the journal has not evaluated every skill in (nor everything after it) may still lead somewhere:
    // only a state whose whole future the twin has seen is a dead end for certain.
    let mut open: BTreeSet<AssemblyState> = BTreeSet::new();
    for &s in &by_size {
        let unasked = cell.part_ids().any(|k| !s.contains(k) && data.skill(s, k).is_none());
        let after_open = edges.get(&s).is_some_and(|ks| ks.iter().any(|&k| open.contains(&s.with(k))));
        if !alive.contains(&s) && (unasked || after_open) {
            open.insert(s);
        }
    }
    let layers = cell.part_count() + 1;
    let mut columns: Vec<Vec<AssemblyState>> = vec![Vec::new(); layers];
    for &s in &reached {
        if let Some(c) = columns.get_mut(s.count() as usize) {
            c.push(s);
        }
    }
    order_columns(&mut columns, &edges);
    let tallest = columns.iter().map(Vec::len).max().unwrap_or(1).max(1) as f64;
    let body = (tallest * ROW).max(260.0);
    let col_x = |l: usize| 70.0 + l as f64 * (WIDTH - 140.0) / (layers.max(2) - 1) as f64;
    let mut at: BTreeMap<AssemblyState, (f64, f64)> = BTreeMap::new();
    for (l, col) in columns.iter().enumerate() {
        let n = col.len().max(1) as f64;
        for (i, s) in col.iter().enumerate() {
            at.insert(*s, (col_x(l), TOP + (i as f64 + 0.5) * body / n));
        }
    }
    let legend_y = TOP + body + 24.0;
    let height = legend_y + 64.0;
    let mut out = String::new();
    let _ = write!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"map\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
         font-family=\"sans-serif\" font-size=\"12\">",
        w = px(WIDTH),
        h = px(height)
    );
    for l in 0..layers {
        let label = match l {
            0 => "empty".to_string(),
            l if l + 1 == layers => format!("{l} (complete)"),
            l => format!("{l} in"),
        };
        let _ =
            write!(out, "<text x=\"{}\" y=\"18\" text-anchor=\"middle\" fill=\"#555\">{label}</text>", px(col_x(l)));
    }
    let mut counts = MapCounts { states: reached.len(), ..MapCounts::default() };
    out.push_str("<g data-layer=\"edges\">");
    for (s, ks) in &edges {
        for &k in ks {
            counts.feasible_pairs += 1;
            let (Some(a), Some(b)) = (at.get(s), at.get(&s.with(k))) else {
                continue;
            };
            let dead = !alive.contains(&s.with(k));
            let _ = write!(
                out,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"1.3\" stroke-opacity=\"{}\">\
                 <title>{} after {}</title></line>",
                px(a.0),
                px(a.1),
                px(b.0),
                px(b.1),
                skill_colour(k),
                if dead { 0.25 } else { 0.6 },
                esc(&cell.part(k).name),
                esc(&names(cell, *s))
            );
        }
    }
    out.push_str("</g>");
    // The demonstrated order up to its failure, then the learned plan over everything.
    let path = |order: &[PartId], upto: usize| -> Vec<(f64, f64)> {
        let mut s = AssemblyState::EMPTY;
        let mut pts = vec![at.get(&s).copied().unwrap_or((col_x(0), TOP))];
        for &k in order.iter().take(upto) {
            s = s.with(k);
            match at.get(&s) {
                Some(p) => pts.push(*p),
                None => break,
            }
        }
        pts
    };
    let demo_upto = fails_at.unwrap_or(demonstrated.len());
    let demo = path(demonstrated, demo_upto);
    let poly =
        |pts: &[(f64, f64)]| pts.iter().map(|(x, y)| format!("{},{}", px(*x), px(*y))).collect::<Vec<_>>().join(" ");
    let _ = write!(
        out,
        "<polyline data-path=\"demonstrated\" points=\"{}\" fill=\"none\" stroke=\"#e76f51\" stroke-width=\"3\" \
         stroke-dasharray=\"7 4\"/>",
        poly(&demo)
    );
    if let (Some(i), Some(&(x, y))) = (fails_at, demo.last())
        && let Some(&k) = demonstrated.get(i)
    {
        let _ = write!(
            out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#d00000\" stroke-width=\"2.5\" stroke-dasharray=\"3 3\"/>\
             <text x=\"{}\" y=\"{}\" fill=\"#d00000\" font-weight=\"bold\" stroke=\"#fff\" stroke-width=\"3\" \
             paint-order=\"stroke\">\u{2715} {}</text>",
            px(x),
            px(y),
            px(x + 40.0),
            px(y - 14.0),
            px(x + 42.0),
            px(y - 16.0),
            esc(&cell.part(k).name)
        );
    }
    if let Some(plan) = plan {
        let _ = write!(
            out,
            "<polyline data-path=\"plan\" points=\"{}\" fill=\"none\" stroke=\"#1d3557\" stroke-width=\"4\" \
             stroke-opacity=\"0.85\" stroke-linejoin=\"round\"/>",
            poly(&path(plan, plan.len()))
        );
    }
    out.push_str("<g data-layer=\"states\">");
    for (s, &(x, y)) in &at {
        let failing: Vec<String> = cell
            .part_ids()
            .filter(|&k| !s.contains(k))
            .filter_map(|k| {
                let a = data.skill(*s, k)?;
                (!a.outcome.is_success()).then(|| format!("{} ({})", cell.part(k).name, a.outcome))
            })
            .collect();
        let unexplored = open.contains(s);
        let dead = !alive.contains(s) && !unexplored;
        counts.dead_ends += usize::from(dead);
        counts.unexplored += usize::from(unexplored);
        let (fill, stroke, dash) = if *s == full {
            ("#2a9d8f", "#1b5e55", "")
        } else if dead {
            ("#bbbbbb", "#777", "")
        } else if unexplored {
            ("#ffffff", "#888", " stroke-dasharray=\"2 2\"")
        } else {
            ("#ffffff", "#1d3557", "")
        };
        let mut tip = names(cell, *s);
        if dead {
            tip.push_str("\ndead end: no complete assembly from here");
        }
        if unexplored {
            tip.push_str("\nnot explored: the journal lacks some evaluations from here on");
        }
        if !failing.is_empty() {
            let _ = write!(tip, "\nfails here: {}", failing.join(", "));
        }
        let _ = write!(
            out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"5.5\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"1.5\"{dash} \
             data-state=\"{}\"><title>{}</title></circle>",
            px(x),
            px(y),
            s.0,
            esc(&tip)
        );
        if !failing.is_empty() {
            let _ = write!(
                out,
                "<text x=\"{}\" y=\"{}\" font-size=\"9\" fill=\"#d00000\">{}</text>",
                px(x + 7.0),
                px(y - 5.0),
                failing.len()
            );
        }
    }
    out.push_str("</g>");
    let mut x = 10.0;
    for k in cell.part_ids() {
        let name = &cell.part(k).name;
        let _ = write!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"14\" height=\"4\" fill=\"{}\"/><text x=\"{}\" y=\"{}\" font-size=\"11\">{}</text>",
            px(x),
            px(legend_y - 4.0),
            skill_colour(k),
            px(x + 18.0),
            px(legend_y + 1.0),
            esc(name)
        );
        x += 24.0 + 6.6 * name.chars().count() as f64;
    }
    let y2 = legend_y + 26.0;
    let _ = write!(
        out,
        "<g font-size=\"11\"><line x1=\"10\" y1=\"{y}\" x2=\"40\" y2=\"{y}\" stroke=\"#1d3557\" stroke-width=\"4\"/>\
         <text x=\"46\" y=\"{t}\">learned plan</text>\
         <line x1=\"150\" y1=\"{y}\" x2=\"180\" y2=\"{y}\" stroke=\"#e76f51\" stroke-width=\"3\" stroke-dasharray=\"7 4\"/>\
         <text x=\"186\" y=\"{t}\">demonstrated order (\u{2715}: the skill that fails)</text>\
         <circle cx=\"450\" cy=\"{y}\" r=\"5.5\" fill=\"#bbb\" stroke=\"#777\"/><text x=\"460\" y=\"{t}\">dead end</text>\
         <circle cx=\"540\" cy=\"{y}\" r=\"5.5\" fill=\"#fff\" stroke=\"#888\" stroke-dasharray=\"2 2\"/>\
         <text x=\"550\" y=\"{t}\">not explored to the end</text>\
         <circle cx=\"710\" cy=\"{y}\" r=\"5.5\" fill=\"#2a9d8f\" stroke=\"#1b5e55\"/><text x=\"720\" y=\"{t}\">complete</text>\
         <text x=\"800\" y=\"{t}\" fill=\"#d00000\">n</text><text x=\"812\" y=\"{t}\">skills the twin found infeasible \
         in that state (hover a state for its parts)</text></g>",
        y = px(y2),
        t = px(y2 + 4.0)
    );
    out.push_str("</svg>");
    (out, counts)
}

/// Orders each column by the mean position of its neighbours in the columns before and after (a few sweeps of
/// the barycentre heuristic), so that the skills between columns cross as little as it easily can.
fn order_columns(columns: &mut [Vec<AssemblyState>], edges: &BTreeMap<AssemblyState, Vec<PartId>>) {
    let position = |col: &[AssemblyState]| -> BTreeMap<AssemblyState, f64> {
        let n = col.len().max(1) as f64;
        col.iter().enumerate().map(|(i, s)| (*s, (i as f64 + 0.5) / n)).collect()
    };
    for _ in 0..4 {
        for l in 1..columns.len() {
            let before = position(&columns[l - 1]);
            let key = |s: &AssemblyState| {
                let ps: Vec<f64> = before
                    .iter()
                    .filter(|(p, _)| edges.get(p).is_some_and(|ks| ks.iter().any(|&k| p.with(k) == *s)))
                    .map(|(_, &v)| v)
                    .collect();
                if ps.is_empty() { 0.5 } else { ps.iter().sum::<f64>() / ps.len() as f64 }
            };
            columns[l].sort_by(|a, b| key(a).total_cmp(&key(b)).then(a.cmp(b)));
        }
        for l in (0..columns.len().saturating_sub(1)).rev() {
            let after = position(&columns[l + 1]);
            let key = |s: &AssemblyState| {
                let ps: Vec<f64> = edges
                    .get(s)
                    .map(|ks| ks.iter().filter_map(|&k| after.get(&s.with(k)).copied()).collect())
                    .unwrap_or_default();
                if ps.is_empty() { 0.5 } else { ps.iter().sum::<f64>() / ps.len() as f64 }
            };
            columns[l].sort_by(|a, b| key(a).total_cmp(&key(b)).then(a.cmp(b)));
        }
    }
}
