//! The demonstrated order against the learned plan: one row per order, one bar per skill as long as its expected
//! time (the mean measured on the robot for that step, else the twin's nominal estimate), and where an order fails.

use std::fmt::Write;

use ipc_types::{Cell, PartId};

use super::svg::{esc, px, seconds, skill_colour};

/// One skill of an order.
#[derive(Debug, Clone)]
pub struct Bar {
    pub skill: PartId,
    pub seconds: f64,
    /// Measured on the robot in this very step (state and previous skill); otherwise the twin's estimate.
    pub measured: bool,
    /// The order never gets here: an earlier step (or this one) fails.
    pub reached: bool,
    /// This step is where the order fails.
    pub fails: bool,
}

#[derive(Debug, Clone)]
pub struct Row {
    pub label: String,
    pub bars: Vec<Bar>,
    /// Why the order fails, written after the row.
    pub failure: Option<String>,
}

impl Row {
    pub fn total(&self) -> f64 {
        self.bars.iter().filter(|b| b.reached && !b.fails).map(|b| b.seconds).sum()
    }
}

const WIDTH: f64 = 1300.0;
const LABEL: f64 = 190.0;
const ROW_H: f64 = 58.0;
const BAR_H: f64 = 30.0;
const TOP: f64 = 34.0;

pub fn render(cell: &Cell, rows: &[Row]) -> String {
    let longest = rows.iter().map(|r| r.bars.iter().map(|b| b.seconds).sum::<f64>()).fold(1.0, f64::max);
    let scale = (WIDTH - LABEL - 30.0) / longest;
    let height = TOP + ROW_H * rows.len() as f64 + 56.0;
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"timeline\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
         font-family=\"sans-serif\" font-size=\"12\">\
         <defs><pattern id=\"timeline-estimate\" width=\"6\" height=\"6\" patternUnits=\"userSpaceOnUse\" \
         patternTransform=\"rotate(45)\"><rect width=\"6\" height=\"6\" fill=\"#fff\" fill-opacity=\"0.0\"/>\
         <line x1=\"0\" y1=\"0\" x2=\"0\" y2=\"6\" stroke=\"#fff\" stroke-width=\"2.5\" stroke-opacity=\"0.6\"/></pattern></defs>",
        w = px(WIDTH),
        h = px(height)
    );
    // A time axis every 5 or 10 seconds.
    let step = if longest > 60.0 { 10.0 } else { 5.0 };
    let mut t = 0.0;
    while t <= longest + 1e-9 {
        let x = LABEL + t * scale;
        let _ = write!(
            s,
            "<line x1=\"{x}\" y1=\"{y1}\" x2=\"{x}\" y2=\"{y2}\" stroke=\"#ddd\"/>\
             <text x=\"{x}\" y=\"{ty}\" text-anchor=\"middle\" fill=\"#555\">{t:.0} s</text>",
            x = px(x),
            y1 = px(TOP - 8.0),
            y2 = px(TOP + ROW_H * rows.len() as f64),
            ty = px(TOP - 14.0)
        );
        t += step;
    }
    for (i, row) in rows.iter().enumerate() {
        let y = TOP + ROW_H * i as f64 + 8.0;
        let total = if row.failure.is_some() {
            "infeasible".to_string()
        } else {
            let est = if row.bars.iter().all(|b| b.measured) { "" } else { ", partly estimated" };
            format!("{}{est}", seconds(row.total()))
        };
        let _ = write!(
            s,
            "<g data-row=\"{i}\"><text x=\"4\" y=\"{ly}\" font-weight=\"bold\">{}</text>\
             <text x=\"4\" y=\"{ly2}\" fill=\"#555\">{}</text>",
            esc(&row.label),
            esc(&total),
            ly = px(y + 12.0),
            ly2 = px(y + 27.0)
        );
        let mut x = LABEL;
        for bar in &row.bars {
            let w = bar.seconds * scale;
            let name = &cell.part(bar.skill).name;
            let colour = if bar.reached { skill_colour(bar.skill) } else { "#cccccc" };
            let (stroke, dash) = if bar.fails {
                ("#d00000", " stroke-width=\"2.5\"")
            } else if bar.measured {
                ("#fff", " stroke-width=\"1\"")
            } else {
                ("#333", " stroke-width=\"1\" stroke-dasharray=\"3 2\"")
            };
            let opacity = if bar.reached && !bar.fails { 0.9 } else { 0.35 };
            let how = if bar.measured { "measured mean" } else { "twin's estimate" };
            let _ = write!(
                s,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{BAR_H}\" fill=\"{colour}\" fill-opacity=\"{opacity}\" \
                 stroke=\"{stroke}\"{dash}><title>{}: {} ({how})</title></rect>",
                px(x),
                px(y),
                px(w.max(0.5)),
                esc(name),
                seconds(bar.seconds)
            );
            if !bar.measured && bar.reached {
                let _ = write!(
                    s,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{BAR_H}\" fill=\"url(#timeline-estimate)\"/>",
                    px(x),
                    px(y),
                    px(w.max(0.5))
                );
            }
            // Names are cut to what fits; the tooltip has the whole of it.
            let fits = ((w - 6.0) / 6.6).floor().max(0.0) as usize;
            let label: String = if name.chars().count() <= fits {
                name.clone()
            } else {
                name.chars().take(fits.saturating_sub(1)).chain(std::iter::once('\u{2026}')).collect()
            };
            let mark = if bar.fails { "\u{2715} " } else { "" };
            if fits >= 2 {
                let _ = write!(
                    s,
                    "<text x=\"{}\" y=\"{}\" font-size=\"11\" fill=\"{}\">{mark}{}</text>\
                     <text x=\"{}\" y=\"{}\" font-size=\"10\" fill=\"#222\">{}</text>",
                    px(x + 3.0),
                    px(y + 13.0),
                    if bar.reached && !bar.fails { "#fff" } else { "#333" },
                    esc(&label),
                    px(x + 3.0),
                    px(y + BAR_H + 11.0),
                    esc(&format!("{:.1} s{}", bar.seconds, if bar.measured { "" } else { " est." }))
                );
            }
            x += w;
        }
        if let Some(why) = &row.failure {
            let _ = write!(
                s,
                "<text x=\"{}\" y=\"{}\" fill=\"#a00000\" font-size=\"11\">{}</text>",
                px(LABEL),
                px(y + BAR_H + 24.0),
                esc(why)
            );
        }
        s.push_str("</g>");
    }
    let ly = TOP + ROW_H * rows.len() as f64 + 26.0;
    let _ = write!(
        s,
        "<g font-size=\"11\" fill=\"#333\"><rect x=\"{LABEL}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#1f77b4\"/>\
         <text x=\"{}\" y=\"{}\">mean measured on the robot in that step</text>\
         <rect x=\"{}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#1f77b4\" fill-opacity=\"0.35\" stroke=\"#333\" \
         stroke-dasharray=\"3 2\"/><text x=\"{}\" y=\"{}\">the twin's estimate (never measured in that step)</text>\
         <rect x=\"{}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#ccc\" stroke=\"#d00000\" stroke-width=\"2\"/>\
         <text x=\"{}\" y=\"{}\">the step that fails, and the steps never reached</text></g>",
        px(ly),
        px(LABEL + 32.0),
        px(ly + 10.0),
        px(LABEL + 310.0),
        px(ly),
        px(LABEL + 342.0),
        px(ly + 10.0),
        px(LABEL + 660.0),
        px(ly),
        px(LABEL + 692.0),
        px(ly + 10.0)
    );
    s.push_str("</svg>");
    s
}
