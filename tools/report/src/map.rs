//! The feasibility map as the twin's keys give it: the map `twinplan feasibility` walks and counts, with its
//! figures. A cell of up to [`MOST_PARTS_DRAWN`] parts is drawn state by state, every state reachable from the
//! empty one through skills whose keys succeed, in columns by how many parts are in, the skills between them; the
//! learned plan's and the demonstrated order's paths through it to where they end; the dead ends (states on no
//! complete sequence). A larger cell (or one with more than [`TALLEST_COLUMN`] states of one size) has too many
//! states to draw: it is drawn as its rules, a precedence picture
//! (part A before part B because B needs A, or because A blocks B), the parts along the learned plan from left to
//! right, deeper rows for parts with longer chains before them, and where the demonstrated order breaks a rule.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};
use twin_sim::KeyMap;
use twin_sim::key_map::{MapState, Rule};

use super::svg::{esc, px, skill_colour, text_width};

/// The most parts a cell may have to be drawn state by state.
pub const MOST_PARTS_DRAWN: usize = 12;
/// The most states a column may hold to be drawn (beyond it the circles would overlap).
pub const TALLEST_COLUMN: usize = 80;
const WIDTH: f64 = 1300.0;
const TOP: f64 = 44.0;

/// The orders drawn over the map.
#[derive(Debug, Clone, Copy)]
pub struct Orders<'a> {
    pub plan: Option<&'a [PartId]>,
    pub demonstrated: &'a [PartId],
    /// The step at which the demonstrated order fails (skill or transit), as the report found it.
    pub fails_at: Option<usize>,
}

/// What the map shows, for the summary and the caption.
#[derive(Debug, Clone, Default)]
pub struct MapFigures {
    /// Reachable states, feasible (state, skill) pairs, complete sequences and dead ends as `feasibility` counts
    /// them (None: a limit left only a bound).
    pub states: Option<u128>,
    pub feasible_pairs: Option<u128>,
    pub complete_sequences: Option<String>,
    pub dead_ends: Option<u128>,
    /// `states` (drawn state by state) or `precedence` (the rules).
    pub picture: &'static str,
    pub drawn_states: usize,
    /// How many steps of the learned plan the map follows (all of them: it reaches the complete assembly).
    pub plan_steps: Option<usize>,
    /// How many steps of the demonstrated order the map draws before it fails (all: it completes).
    pub demonstrated_steps: usize,
    /// What the limits of the map stopped.
    pub limited: Vec<String>,
}

/// Draws `map` with `orders` over it.
pub fn render(cell: &Cell, map: &KeyMap, orders: Orders<'_>) -> (String, MapFigures) {
    let counts = map.counts();
    let exact = |f: &twin_sim::key_map::Figure| f.exact.as_ref().and_then(|n| u128::try_from(n).ok());
    let mut figures = MapFigures {
        states: exact(&counts.reachable_states),
        feasible_pairs: exact(&counts.feasible_pairs),
        complete_sequences: counts.complete_sequences.exact.as_ref().map(ToString::to_string),
        dead_ends: exact(&counts.dead_end_states),
        limited: map.limited.clone(),
        ..MapFigures::default()
    };
    let states = (cell.part_count() <= MOST_PARTS_DRAWN).then(|| map.cell_states(1 << MOST_PARTS_DRAWN)).flatten();
    let tallest = |states: &[MapState]| {
        let mut per: BTreeMap<u32, usize> = BTreeMap::new();
        for s in states {
            *per.entry(s.state.count()).or_insert(0) += 1;
        }
        per.values().copied().max().unwrap_or(0)
    };
    let svg = match states {
        Some(states) if tallest(&states) <= TALLEST_COLUMN => {
            figures.picture = "states";
            figures.drawn_states = states.len();
            let (svg, plan, demonstrated) = states_picture(cell, &states, orders);
            figures.plan_steps = plan;
            figures.demonstrated_steps = demonstrated;
            svg
        }
        _ => {
            figures.picture = "precedence";
            let (svg, plan, demonstrated) = precedence_picture(cell, &map.rules(), orders);
            figures.plan_steps = plan;
            figures.demonstrated_steps = demonstrated;
            svg
        }
    };
    (svg, figures)
}

fn names(cell: &Cell, state: AssemblyState) -> String {
    let n: Vec<&str> =
        state.parts().filter(|k| k.index() < cell.parts.len()).map(|k| cell.part(k).name.as_str()).collect();
    if n.is_empty() { "nothing assembled".into() } else { n.join(", ") }
}

/// The skills' colours as a legend that wraps at the figure's width, from `y`; its SVG and its height.
fn legend(cell: &Cell, y: f64, width: f64) -> (String, f64) {
    let mut out = String::new();
    let (mut x, mut line) = (10.0, 0.0);
    for k in cell.part_ids() {
        let name = &cell.part(k).name;
        let w = 24.0 + text_width(name, 11.0) + 8.0;
        if x + w > width - 10.0 && x > 10.0 {
            x = 10.0;
            line += 18.0;
        }
        let _ = write!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"14\" height=\"5\" fill=\"{}\"/><text x=\"{}\" y=\"{}\" font-size=\"11\" \
             data-legend=\"{}\">{}</text>",
            px(x),
            px(y + line - 4.0),
            skill_colour(k),
            px(x + 18.0),
            px(y + line + 1.0),
            esc(name),
            esc(name)
        );
        x += w;
    }
    (out, line + 18.0)
}

/// A line of the key to the lines and marks, at `y`.
fn key_line(y: f64, items: &[(&str, &str)]) -> String {
    let mut out = String::from("<g font-size=\"11\">");
    let mut x = 10.0;
    for (mark, words) in items {
        let _ = write!(out, "<g transform=\"translate({},{})\">{mark}</g>", px(x), px(y));
        let _ = write!(out, "<text x=\"{}\" y=\"{}\">{}</text>", px(x + 38.0), px(y + 4.0), esc(words));
        x += 48.0 + text_width(words, 11.0);
    }
    out.push_str("</g>");
    out
}

const PLAN_MARK: &str = "<line x1=\"0\" y1=\"0\" x2=\"30\" y2=\"0\" stroke=\"#1d3557\" stroke-width=\"4\"/>";
const DEMO_MARK: &str =
    "<line x1=\"0\" y1=\"0\" x2=\"30\" y2=\"0\" stroke=\"#e76f51\" stroke-width=\"3\" stroke-dasharray=\"7 4\"/>";

/// The map state by state; with how many steps of the plan and of the demonstrated order it follows.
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

fn states_picture(cell: &Cell, states: &[MapState], orders: Orders<'_>) -> (String, Option<usize>, usize) {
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

/// Why one rule stops a skill after `placed`: the parts it needs that are missing, those in place that block it,
/// and whether one of its other combinations fails it.
struct Broken {
    missing: AssemblyState,
    blocking: AssemblyState,
    combination: bool,
    never: bool,
}

fn broken(rule: &Rule, placed: AssemblyState) -> Option<Broken> {
    match rule {
        Rule::Succeeds { needs, blocked_by, also_fails } => {
            let missing = AssemblyState(needs.0 & !placed.0);
            let blocking = AssemblyState(blocked_by.0 & placed.0);
            let combination = also_fails.iter().any(|t| t.iter().all(|l| placed.contains(l.part) == l.in_place));
            (missing.count() > 0 || blocking.count() > 0 || combination).then_some(Broken {
                missing,
                blocking,
                combination,
                never: false,
            })
        }
        Rule::Never { .. } => Some(Broken {
            missing: AssemblyState::EMPTY,
            blocking: AssemblyState::EMPTY,
            combination: false,
            never: true,
        }),
        Rule::Unknown => None,
    }
}

/// How many steps of `order` the rules allow before one breaks.
fn steps_by_rules(rules: &BTreeMap<PartId, Rule>, order: &[PartId]) -> usize {
    let mut placed = AssemblyState::EMPTY;
    for (i, &k) in order.iter().enumerate() {
        if rules.get(&k).and_then(|r| broken(r, placed)).is_some() {
            return i;
        }
        placed = placed.with(k);
    }
    order.len()
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Why {
    /// The later part needs the earlier one.
    Needs,
    /// The later part blocks the earlier one.
    Blocks,
}

/// Every "a before b" the skills' rules say, with why; a pair both needed and blocking is drawn once, as needed
/// (the plainer reading).
fn precedences(n: usize, rules: &[(PartId, Rule)]) -> BTreeMap<(PartId, PartId), Why> {
    let mut before: BTreeMap<(PartId, PartId), Why> = BTreeMap::new();
    for (skill, rule) in rules {
        if let Rule::Succeeds { needs, blocked_by, .. } = rule {
            for p in needs.parts().filter(|p| p.index() < n) {
                before.insert((p, *skill), Why::Needs);
            }
            for p in blocked_by.parts().filter(|p| p.index() < n) {
                before.entry((*skill, p)).or_insert(Why::Blocks);
            }
        }
    }
    before
}

/// Where the precedence picture puts each part: along the x axis, at a depth, and which arrows a longer chain
/// already implies.
struct PrecedenceLayout {
    /// Left to right: the learned plan when it holds every part, else an order the arrows allow.
    along: Vec<PartId>,
    position: BTreeMap<PartId, usize>,
    /// The longest chain of arrows into a part, over the arrows that point right.
    depth: Vec<usize>,
    /// The parts each part reaches by arrows that point right, as bits.
    reach: Vec<u64>,
}

impl PrecedenceLayout {
    fn of(cell: &Cell, orders: Orders<'_>, before: &BTreeMap<(PartId, PartId), Why>) -> PrecedenceLayout {
        let n = cell.part_count();
        let along: Vec<PartId> = match orders.plan {
            Some(plan) if plan.len() == n && plan.iter().collect::<BTreeSet<_>>().len() == n => plan.to_vec(),
            _ => topological(cell, before),
        };
        let position: BTreeMap<PartId, usize> = along.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let mut depth = vec![0usize; n];
        for &b in &along {
            let d = before
                .keys()
                .filter(|(a, t)| *t == b && position.get(a) < position.get(&b))
                .map(|(a, _)| depth[a.index()] + 1)
                .max()
                .unwrap_or(0);
            depth[b.index()] = d;
        }
        let mut reach = vec![0u64; n];
        for &a in along.iter().rev() {
            for (_, b) in before.keys().filter(|(x, b)| *x == a && position.get(b) > position.get(&a)) {
                reach[a.index()] |= (1u64 << b.0) | reach[b.index()];
            }
        }
        PrecedenceLayout { along, position, depth, reach }
    }

    /// Whether a longer chain implies "a before b": the arrow is not drawn (the transitive reduction).
    fn implied(&self, before: &BTreeMap<(PartId, PartId), Why>, a: PartId, b: PartId) -> bool {
        let position = &self.position;
        before.keys().any(|(x, c)| {
            *x == a && *c != b && position.get(c) > position.get(&a) && self.reach[c.index()] & (1u64 << b.0) != 0
        })
    }
}

/// The rules as a precedence picture: the parts along the learned plan (or an order the rules allow), each row
/// one step deeper in the chains of "before"; the rules' arrows, the plan through them and the demonstrated
/// order's failure.
fn precedence_picture(cell: &Cell, rules: &[(PartId, Rule)], orders: Orders<'_>) -> (String, Option<usize>, usize) {
    let n = cell.part_count();
    let by_skill: BTreeMap<PartId, Rule> = rules.iter().cloned().collect();
    let before = precedences(n, rules);
    let layout = PrecedenceLayout::of(cell, orders, &before);
    let implied = |a: PartId, b: PartId| layout.implied(&before, a, b);
    let (along, position, depth) = (&layout.along, &layout.position, &layout.depth);
    let levels = depth.iter().copied().max().unwrap_or(0) + 1;
    let step = (1200.0 / n.max(1) as f64).clamp(18.0, 60.0);
    let left = 30.0;
    let width = (left + step * n as f64 + 30.0).max(WIDTH);
    let row = 34.0;
    let top = TOP + 34.0;
    let x_of = |k: PartId| left + (position.get(&k).copied().unwrap_or(0) as f64 + 0.5) * step;
    let y_of = |k: PartId| top + depth[k.index()] as f64 * row;
    let axis = top + (levels - 1) as f64 * row + 26.0;
    let mut out = String::from(
        "<defs><marker id=\"precedence-arrow\" viewBox=\"0 0 10 10\" refX=\"16\" refY=\"5\" markerWidth=\"7\" \
         markerHeight=\"7\" orient=\"auto-start-reverse\"><path d=\"M0,0 L10,5 L0,10 z\" fill=\"#666\"/></marker></defs>",
    );
    // The demonstrated order's failure, by the rules and as the report found it.
    let fails_at = orders.fails_at.unwrap_or(orders.demonstrated.len());
    let placed_before_failure = orders.demonstrated.iter().take(fails_at).fold(AssemblyState::EMPTY, |s, k| s.with(*k));
    let failing = orders.demonstrated.get(fails_at).copied();
    let why = failing.and_then(|k| by_skill.get(&k).and_then(|r| broken(r, placed_before_failure)));
    out.push_str("<g data-layer=\"rules\">");
    for (&(a, b), &kind) in &before {
        if implied(a, b) {
            continue;
        }
        let backwards = position.get(&a) > position.get(&b);
        let (colour, dash) = match (backwards, kind) {
            (true, _) => ("#d00000", ""),
            (false, Why::Needs) => ("#457b9d", ""),
            (false, Why::Blocks) => ("#e76f51", " stroke-dasharray=\"5 3\""),
        };
        let words = match kind {
            Why::Needs => format!("{} needs {}", cell.part(b).name, cell.part(a).name),
            Why::Blocks => format!("{} blocks {}: {} first", cell.part(b).name, cell.part(a).name, cell.part(a).name),
        };
        let _ = write!(
            out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{colour}\" stroke-width=\"1.4\"{dash} \
             stroke-opacity=\"0.8\" marker-end=\"url(#precedence-arrow)\" data-rule=\"{}\"><title>{}</title></line>",
            px(x_of(a)),
            px(y_of(a)),
            px(x_of(b)),
            px(y_of(b)),
            match kind {
                Why::Needs => "needs",
                Why::Blocks => "blocks",
            },
            esc(&words)
        );
    }
    out.push_str("</g>");
    let mut plan_steps = None;
    if let Some(plan) = orders.plan {
        let pts: Vec<String> = plan.iter().map(|k| format!("{},{}", px(x_of(*k)), px(y_of(*k)))).collect();
        let steps = steps_by_rules(&by_skill, plan);
        plan_steps = Some(steps);
        let _ = write!(
            out,
            "<polyline data-path=\"plan\" data-steps=\"{steps}\" points=\"{}\" fill=\"none\" stroke=\"#1d3557\" \
             stroke-width=\"3\" stroke-opacity=\"0.45\" stroke-linejoin=\"round\"/>",
            pts.join(" ")
        );
    }
    // What breaks the demonstrated order: red from each part in place that blocks it, and from each it needs.
    if let (Some(k), Some(w)) = (failing, &why) {
        for p in w.blocking.parts().chain(w.missing.parts()) {
            let _ = write!(
                out,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#d00000\" \
                 stroke-width=\"3\"{} data-breaks=\"{}\"/>",
                px(x_of(p)),
                px(y_of(p)),
                px(x_of(k)),
                px(y_of(k)),
                if w.missing.contains(p) { " stroke-dasharray=\"4 3\"" } else { "" },
                esc(&cell.part(p).name)
            );
        }
    }
    let demo_index: BTreeMap<PartId, usize> = orders.demonstrated.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    out.push_str("<g data-layer=\"parts\">");
    let longest = cell.parts.iter().map(|p| text_width(&p.name, 11.0)).fold(0.0, f64::max);
    for &k in along {
        let (x, y) = (x_of(k), y_of(k));
        let colour = skill_colour(k);
        let rule =
            by_skill.get(&k).map_or_else(String::new, |r| r.words(&cell.part(k).name, &|p| cell.part(p).name.clone()));
        let never = matches!(by_skill.get(&k), Some(Rule::Never { .. }));
        let _ = write!(
            out,
            "<line x1=\"{x}\" y1=\"{}\" x2=\"{x}\" y2=\"{}\" stroke=\"#ddd\"/><circle cx=\"{x}\" cy=\"{}\" r=\"6\" \
             fill=\"{colour}\" stroke=\"{}\" stroke-width=\"{}\" data-part=\"{}\"><title>{}</title></circle>",
            px(y + 6.0),
            px(axis - 14.0),
            px(y),
            if never { "#d00000" } else { "#333" },
            if never { 3 } else { 1 },
            esc(&cell.part(k).name),
            esc(&rule),
            x = px(x)
        );
        // The demonstrated order's step of this part, above its name; red where it fails.
        let (mark, fill) = match demo_index.get(&k) {
            Some(&i) if Some(k) == failing => (format!("\u{2715}{}", i + 1), "#d00000"),
            Some(&i) if i > fails_at => (format!("{}", i + 1), "#bbb"),
            Some(&i) => (format!("{}", i + 1), "#e76f51"),
            None => (String::new(), "#bbb"),
        };
        let _ = write!(
            out,
            "<text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"middle\" fill=\"{fill}\">{}</text>\
             <text transform=\"translate({},{}) rotate(-90)\" text-anchor=\"end\" font-size=\"11\" data-label=\"{}\">\
             {}. {}</text>",
            px(x),
            px(axis - 2.0),
            esc(&mark),
            px(x + 4.0),
            px(axis + 6.0),
            esc(&cell.part(k).name),
            position.get(&k).map_or(0, |p| p + 1),
            esc(&cell.part(k).name)
        );
    }
    out.push_str("</g>");
    if let (Some(k), Some(i)) = (failing, orders.fails_at) {
        let reason = match &why {
            Some(w) if w.never => "it succeeds in no state".to_string(),
            Some(w) => {
                let list =
                    |s: AssemblyState| s.parts().map(|p| cell.part(p).name.as_str()).collect::<Vec<_>>().join(", ");
                let mut r = Vec::new();
                if w.blocking.count() > 0 {
                    let verb = if w.blocking.count() == 1 { "blocks" } else { "block" };
                    r.push(format!("{} already in place {verb} it", list(w.blocking)));
                }
                if w.missing.count() > 0 {
                    r.push(format!("it needs {}, not yet in place", list(w.missing)));
                }
                if w.combination {
                    r.push("one of its combinations fails it".to_string());
                }
                r.join("; ")
            }
            None => "the rules allow it; its transit fails".to_string(),
        };
        let _ = write!(
            out,
            "<text x=\"10\" y=\"22\" fill=\"#d00000\" font-weight=\"bold\" data-fails=\"{}\">\u{2715} The demonstrated \
             order fails at step {} ({}, {} parts in): {}</text>",
            esc(&cell.part(k).name),
            i + 1,
            esc(&cell.part(k).name),
            i,
            esc(&reason)
        );
    } else {
        out.push_str("<text x=\"10\" y=\"22\" fill=\"#1b6e3a\">The demonstrated order keeps every rule.</text>");
    }
    let labels = axis + 10.0 + longest + text_width("64. ", 11.0);
    let y = labels + 16.0;
    let key = key_line(
        y,
        &[
            (
                "<line x1=\"0\" y1=\"0\" x2=\"30\" y2=\"0\" stroke=\"#457b9d\" stroke-width=\"1.4\"/>",
                "the part at the arrow's head needs the other",
            ),
            (
                "<line x1=\"0\" y1=\"0\" x2=\"30\" y2=\"0\" stroke=\"#e76f51\" stroke-width=\"1.4\" \
                 stroke-dasharray=\"5 3\"/>",
                "the part at the head blocks the other: the other first",
            ),
            (
                "<line x1=\"0\" y1=\"0\" x2=\"30\" y2=\"0\" stroke=\"#1d3557\" stroke-width=\"3\" \
                 stroke-opacity=\"0.45\"/>",
                "learned plan, left to right",
            ),
            (
                "<text x=\"6\" y=\"4\" fill=\"#e76f51\" font-size=\"10\">7</text>",
                "demonstrated order's step (\u{2715}: where it fails)",
            ),
        ],
    );
    out.push_str(&key);
    let height = y + 22.0;
    let svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"map\" data-picture=\"precedence\" width=\"{w}\" \
         height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">{out}</svg>",
        w = px(width),
        h = px(height)
    );
    let demonstrated_steps = steps_by_rules(&by_skill, orders.demonstrated).min(fails_at);
    (svg, plan_steps, demonstrated_steps)
}

/// The parts in an order the arrows allow (lowest part first among those free), the rest by part where arrows
/// form a cycle.
fn topological(cell: &Cell, before: &BTreeMap<(PartId, PartId), Why>) -> Vec<PartId> {
    let mut placed = BTreeSet::new();
    let mut order = Vec::new();
    while order.len() < cell.part_count() {
        let free = cell
            .part_ids()
            .filter(|k| !placed.contains(k))
            .find(|k| before.keys().all(|(a, b)| b != k || placed.contains(a)))
            .or_else(|| cell.part_ids().find(|k| !placed.contains(k)));
        let Some(k) = free else { break };
        placed.insert(k);
        order.push(k);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use twin_sim::Twin;
    use twin_sim::key_map::Limits;

    /// The Cranfield cell drawn as its rules (as a cell of many parts would be): the demonstrated order breaks the
    /// pendulum's rule at step 7, with both round pegs already in place, and the learned plan keeps every rule.
    #[test]
    fn the_precedence_picture_shows_where_the_demonstrated_order_breaks_a_rule() {
        let cell = ipc_types::cell::builtin::cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let map = twin_sim::explore_by_keys(&twin, 2, &Limits::default(), &|_, _| {});
        let name = |n: &str| cell.part_id(n).unwrap_or_else(|| panic!("{n}"));
        let plan: Vec<PartId> = [
            "faceplate_bottom",
            "shaft",
            "square_peg_left",
            "pendulum",
            "round_peg_right",
            "round_peg_left",
            "square_peg_right",
            "separator",
            "faceplate_top",
        ]
        .into_iter()
        .map(name)
        .collect();
        let orders = Orders { plan: Some(&plan), demonstrated: &cell.demonstrated_order, fails_at: Some(6) };
        let (svg, plan_steps, demonstrated_steps) = precedence_picture(&cell, &map.rules(), orders);
        assert_eq!(plan_steps, Some(plan.len()), "the plan keeps every rule");
        assert_eq!(demonstrated_steps, 6);
        assert!(
            svg.contains(
                "fails at step 7 (pendulum, 6 parts in): round_peg_left, round_peg_right already in place block it"
            ),
            "{svg}"
        );
        assert_eq!(svg.matches(" data-breaks=\"").count(), 2);
        assert!(svg.contains(" data-breaks=\"round_peg_left\"") && svg.contains(" data-breaks=\"round_peg_right\""));
        assert_eq!(svg.matches("<circle").count(), cell.part_count());
        // The pendulum needs the shaft: an arrow from it.
        assert!(svg.contains("<title>pendulum needs shaft</title>"), "{svg}");
        // A demonstrated order that keeps every rule says so.
        let kept = Orders { plan: Some(&plan), demonstrated: &plan, fails_at: None };
        let (svg, _, steps) = precedence_picture(&cell, &map.rules(), kept);
        assert_eq!(steps, plan.len());
        assert!(svg.contains("The demonstrated order keeps every rule."));
    }
}
