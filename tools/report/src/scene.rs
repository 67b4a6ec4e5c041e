//! The picture of one failure (the paper's Fig. 8): the scene at the moment the twin stopped, seen from above and
//! from the side at one scale, the colliding pair outlined in red, and dashed where the motion was going.

use std::fmt::Write;

use ipc_types::Cell;
use ipc_types::{Evidence, Outcome};
use ipc_wire::EvalQuery;

use super::geometry::{FailureScene, Outline, Role, View, bounds, failure_scene, outlines};
use super::svg::{darker, esc, points, px};

const HEAD: f64 = 22.0;
const FOOT: f64 = 40.0;
const GAP: f64 = 16.0;
/// Around what matters, so that the neighbours a finger comes down between are in the picture.
const MARGIN: f64 = 0.025;
const MIN_EXTENT: f64 = 0.12;

/// The pair, depth (or a tight pass's clearance) and segment in one line, as written beside the picture.
pub fn detail(evidence: &Evidence) -> String {
    let mut parts = Vec::new();
    if let Some([a, b]) = &evidence.pair {
        parts.push(format!("{a} \u{d7} {b}"));
    }
    if let Some(d) = evidence.depth {
        parts.push(format!("{:.1} mm deep", d * 1000.0));
    }
    if let Some(s) = evidence.segment {
        let label = evidence.segment_label.as_ref().map_or(String::new(), |l| format!(" ({l})"));
        let at = evidence.time_of_impact.map_or(String::new(), |t| format!(", first touch at {:.0} %", t * 100.0));
        parts.push(format!("segment {s}{label}{at}"));
    }
    if let Some(w) = evidence.waypoint {
        parts.push(format!("waypoint {w}"));
    }
    if let Some(e) = evidence.position_error {
        parts.push(format!("{:.1} mm from its goal", e * 1000.0));
    }
    if let Some(a) = evidence.angle_error {
        parts.push(format!("{:.1}\u{b0} off", a.to_degrees()));
    }
    if let Some(c) = evidence.clearance {
        parts.push(format!("{:.1} mm apart, under the margin", c * 1000.0));
    }
    parts.join(" \u{b7} ")
}

/// The world window both views show: around the gripper, the handled part and the colliding pair.
fn window(scene: &FailureScene) -> ([f64; 3], [f64; 3]) {
    let focus = |p: &&super::geometry::Piece| {
        p.role != Role::Fixture && (p.role == Role::Gripper || p.role == Role::Handled || scene.in_pair(&p.owner))
    };
    let mut chosen: Vec<&super::geometry::Piece> = scene.pieces.iter().filter(focus).collect();
    if chosen.is_empty() {
        chosen = scene.pieces.iter().filter(|p| p.role != Role::Fixture).collect();
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in chosen.iter().flat_map(|p| &p.points) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo.iter().chain(&hi).all(|v| v.is_finite()) {
        return ([-0.1; 3], [0.1; 3]);
    }
    for k in 0..3 {
        lo[k] -= MARGIN;
        hi[k] += MARGIN;
        let short = MIN_EXTENT - (hi[k] - lo[k]);
        if short > 0.0 {
            lo[k] -= short / 2.0;
            hi[k] += short / 2.0;
        }
    }
    (lo, hi)
}

struct Panel {
    /// World coordinates of the panel's left and top edges.
    left: f64,
    top: f64,
    width: f64,
    height: f64,
}

impl Panel {
    fn map(&self, p: [f64; 2], scale: f64) -> (f64, f64) {
        ((p[0] - self.left) * scale, (self.top - p[1]) * scale)
    }
}

fn style(o: &Outline, pair: bool) -> String {
    if o.ghost {
        return "fill=\"none\" stroke=\"#333\" stroke-width=\"1\" stroke-dasharray=\"4 3\" stroke-opacity=\"0.8\""
            .to_string();
    }
    let opacity = match o.role {
        Role::Fixture => 0.22,
        Role::Waiting => 0.35,
        Role::Assembled => 0.55,
        Role::Handled => 0.6,
        Role::Gripper => 0.4,
    };
    if pair {
        format!(
            "fill=\"{}\" fill-opacity=\"0.7\" stroke=\"#d00000\" stroke-width=\"2.2\" stroke-linejoin=\"round\"",
            esc(&o.colour)
        )
    } else {
        format!(
            "fill=\"{}\" fill-opacity=\"{opacity}\" stroke=\"{}\" stroke-width=\"0.8\" stroke-linejoin=\"round\"",
            esc(&o.colour),
            darker(&o.colour, 0.6)
        )
    }
}

/// Draws one failure as an SVG element with the figure id `id`.
///
/// `panel_w` is each view's width in pixels; both views share one scale, chosen so that the window fits.
pub fn render(cell: &Cell, query: &EvalQuery, outcome: Outcome, evidence: &Evidence, id: &str, panel_w: f64) -> String {
    let max_h = panel_w * 0.86;
    let scene = failure_scene(cell, query, evidence);
    let (lo, hi) = window(&scene);
    let scale = (panel_w / (hi[0] - lo[0])).min(max_h / (hi[1] - lo[1])).min(max_h / (hi[2] - lo[2]));
    let draw_h = ((hi[1] - lo[1]).max(hi[2] - lo[2]) * scale).min(max_h);
    let panel = |view: View| {
        let (a, b) = match view {
            View::Top => (lo[1], hi[1]),
            View::Side => (lo[2], hi[2]),
        };
        let width = panel_w / scale;
        let height = draw_h / scale;
        let mid_x = 0.5 * (lo[0] + hi[0]);
        let mid = 0.5 * (a + b);
        Panel { left: mid_x - width / 2.0, top: mid + height / 2.0, width, height }
    };
    let total_w = 2.0 * panel_w + GAP;
    let total_h = HEAD + draw_h + FOOT;
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"scene\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
         font-family=\"sans-serif\" font-size=\"12\" data-outcome=\"{}\">",
        outcome.name(),
        w = px(total_w),
        h = px(total_h)
    );
    for (i, view) in [View::Top, View::Side].into_iter().enumerate() {
        let p = panel(view);
        let x0 = i as f64 * (panel_w + GAP);
        let clip = format!("{id}-{}-clip", view.name());
        let title = match view {
            View::Top => "top view (x right, y up)",
            View::Side => "side view (x right, z up)",
        };
        let _ = write!(
            s,
            "<g transform=\"translate({},0)\" data-view=\"{}\"><text x=\"2\" y=\"15\" font-weight=\"bold\">{title}</text>\
             <clipPath id=\"{clip}\"><rect x=\"0\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\
             <rect x=\"0\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#fbfbf8\" stroke=\"#999\"/>\
             <g clip-path=\"url(#{clip})\"><g transform=\"translate(0,{})\">",
            px(x0),
            view.name(),
            px(HEAD),
            px(panel_w),
            px(draw_h),
            px(HEAD),
            px(panel_w),
            px(draw_h),
            px(HEAD)
        );
        let visible = |o: &Outline| {
            bounds([o.polygon.as_slice()]).is_some_and(|(a, b)| {
                b[0] >= p.left && a[0] <= p.left + p.width && b[1] >= p.top - p.height && a[1] <= p.top
            })
        };
        // The side view is a slab as deep as the top view's window: what stands far behind or in front of the
        // failure (parts waiting at the back of the bench) would only hide it.
        let in_slab = |o: &Outline| match view {
            View::Top => true,
            View::Side => o.y_span.1 >= lo[1] && o.y_span.0 <= hi[1],
        };
        let drawn: Vec<Outline> = outlines(&scene, view).into_iter().filter(in_slab).collect();
        for o in drawn.iter().filter(|o| visible(o) && o.polygon.len() >= 3) {
            let pair = scene.in_pair(&o.owner) && !o.ghost;
            let pts = points(o.polygon.iter().map(|&q| p.map(q, scale)));
            let ghost = if o.ghost { " data-ghost=\"true\"" } else { "" };
            let pair_attr = if pair { " data-pair=\"true\"" } else { "" };
            let _ = write!(
                s,
                "<polygon data-piece=\"{}\"{ghost}{pair_attr} points=\"{pts}\" {}><title>{}</title></polygon>",
                esc(&o.owner),
                style(o, pair),
                esc(&o.owner)
            );
        }
        // The pair's names beside their outlines, on a white halo so that they read over anything.
        if let Some(pair) = &scene.pair {
            for (k, owner) in pair.iter().enumerate() {
                let mine: Vec<&[[f64; 2]]> = drawn
                    .iter()
                    .filter(|o| &o.owner == owner && !o.ghost && visible(o))
                    .map(|o| o.polygon.as_slice())
                    .collect();
                if let Some((a, b)) = bounds(mine) {
                    // The first name above its outline, the second below, so that two neighbours' names do not
                    // fall on each other; both kept inside the panel.
                    let (x, _) = p.map([0.5 * (a[0] + b[0]), 0.0], scale);
                    let (_, y) = p.map([0.0, if k == 0 { b[1] } else { a[1] }], scale);
                    let y = if k == 0 { y - 5.0 } else { y + 14.0 };
                    let half = 3.6 * owner.chars().count() as f64 + 4.0;
                    let _ = write!(
                        s,
                        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#a00000\" stroke=\"#fff\" \
                         stroke-width=\"3\" paint-order=\"stroke\" font-weight=\"bold\">{}</text>",
                        px(x.clamp(half, (panel_w - half).max(half))),
                        px(y.clamp(13.0, draw_h - 4.0)),
                        esc(owner)
                    );
                }
            }
        }
        let _ = write!(s, "</g></g>");
        // A scale bar of a round length, about a fifth of the panel.
        let bar_m =
            [0.01, 0.02, 0.05, 0.1, 0.2, 0.5].into_iter().rev().find(|&m| m * scale <= panel_w / 4.0).unwrap_or(0.01);
        let y = HEAD + draw_h + 14.0;
        let _ = write!(
            s,
            "<line x1=\"4\" y1=\"{y}\" x2=\"{x2}\" y2=\"{y}\" stroke=\"#222\" stroke-width=\"2\"/>\
             <text x=\"{tx}\" y=\"{ty}\" font-size=\"11\">{mm:.0} mm</text></g>",
            y = px(y),
            x2 = px(4.0 + bar_m * scale),
            tx = px(8.0 + bar_m * scale),
            ty = px(y + 4.0),
            mm = bar_m * 1000.0
        );
    }
    let line = detail(evidence);
    if !line.is_empty() {
        let _ = write!(s, "<text x=\"2\" y=\"{}\" fill=\"#a00000\">{}</text>", px(total_h - 4.0), esc(&line));
    }
    s.push_str("</svg>");
    s
}
