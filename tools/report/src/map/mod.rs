//! The feasibility map as the twin's keys give it: the map `twinplan feasibility` walks and counts, with its
//! figures. A cell of up to [`MOST_PARTS_DRAWN`] parts is drawn state by state, every state reachable from the
//! empty one through skills whose keys succeed, in columns by how many parts are in, the skills between them; the
//! learned plan's and the demonstrated order's paths through it to where they end; the dead ends (states on no
//! complete sequence). A larger cell (or one with more than [`TALLEST_COLUMN`] states of one size) has too many
//! states to draw: it is drawn as its rules, a precedence picture
//! (part A before part B because B needs A, or because A blocks B), the parts along the learned plan from left to
//! right, deeper rows for parts with longer chains before them, and where the demonstrated order breaks a rule.

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};
use twin_sim::KeyMap;
use twin_sim::key_map::MapState;

use super::svg::{esc, px, skill_colour, text_width};

mod precedence;
mod states;

use precedence::precedence_picture;
use states::states_picture;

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
