//! The map drawn as its rules, for a cell with too many states to draw one by one: a precedence picture of which
//! part must come before which (because the later part needs it, or because it blocks the later part), the parts
//! along the learned plan, deeper rows for longer chains, and where the demonstrated order breaks a rule.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};
use twin_sim::key_map::Rule;

use super::{Orders, TOP, WIDTH, key_line};
use crate::svg::{esc, px, skill_colour, text_width};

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
    reach: Vec<u128>,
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
        let mut reach = vec![0u128; n];
        for &a in along.iter().rev() {
            for (_, b) in before.keys().filter(|(x, b)| *x == a && position.get(b) > position.get(&a)) {
                reach[a.index()] |= (1u128 << b.0) | reach[b.index()];
            }
        }
        PrecedenceLayout { along, position, depth, reach }
    }

    /// Whether a longer chain implies "a before b": the arrow is not drawn (the transitive reduction).
    fn implied(&self, before: &BTreeMap<(PartId, PartId), Why>, a: PartId, b: PartId) -> bool {
        let position = &self.position;
        before.keys().any(|(x, c)| {
            *x == a && *c != b && position.get(c) > position.get(&a) && self.reach[c.index()] & (1u128 << b.0) != 0
        })
    }
}

/// The rules as a precedence picture: the parts along the learned plan (or an order the rules allow), each row
/// one step deeper in the chains of "before"; the rules' arrows, the plan through them and the demonstrated
/// order's failure.
pub(super) fn precedence_picture(
    cell: &Cell,
    rules: &[(PartId, Rule)],
    orders: Orders<'_>,
) -> (String, Option<usize>, usize) {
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
