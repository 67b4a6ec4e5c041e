//! The demonstrated order against the learned plan: one row per order, one bar per skill as long as its expected
//! time (the planner's mean measured on the robot for that step, else the twin's nominal estimate, hatched), and
//! where an order fails. Every bar is named on itself where the name fits; where any does not (many parts, short
//! skills), each bar's name is written below it, upright, in full, and the bar carries its time where that fits:
//! colours alone never have to tell skills apart. Where a part reaches its kit after the robot is free for it
//! (the cell's `available_at`), the robot stands still: the bar starts after a grey gap as long as the wait, and
//! an order's total is its completion time, the waits included, the objective the planner minimises.

use std::fmt::Write;

use ipc_types::{Cell, PartId};

use super::svg::{esc, px, seconds, skill_colour, text_on, text_width};

/// One skill of an order.
#[derive(Debug, Clone)]
pub struct Bar {
    pub skill: PartId,
    pub seconds: f64,
    /// The twin's nominal estimate of the step (what `seconds` is when it was not measured).
    pub nominal: f64,
    /// Measured on the robot in this very step (state and previous skill); otherwise the twin's estimate.
    pub measured: bool,
    /// The order never gets here: an earlier step (or this one) fails.
    pub reached: bool,
    /// This step is where the order fails.
    pub fails: bool,
    /// Seconds the robot waits for this skill's part before the step (0 when the part is there in time).
    pub wait: f64,
}

#[derive(Debug, Clone)]
pub struct Row {
    pub label: String,
    pub bars: Vec<Bar>,
    /// Why the order fails, written after the row.
    pub failure: Option<String>,
}

impl Row {
    /// The order's expected time up to where it fails: the sum of its bars and of the waits before them.
    pub fn total(&self) -> f64 {
        self.bars.iter().filter(|b| b.reached && !b.fails).map(|b| b.wait + b.seconds).sum()
    }

    /// Seconds waited for parts up to where the order fails.
    pub fn waited(&self) -> f64 {
        self.bars.iter().filter(|b| b.reached && !b.fails).map(|b| b.wait).sum()
    }

    /// The row's length on the time axis: every bar and wait, reached or not.
    fn length(&self) -> f64 {
        self.bars.iter().map(|b| b.wait + b.seconds).sum()
    }

    /// Bars of reached steps that are the twin's estimate, not measured.
    pub fn estimated(&self) -> usize {
        self.bars.iter().filter(|b| b.reached && !b.fails && !b.measured).count()
    }

    /// How much of the row's total was measured: "all measured", "3 of 24 estimated".
    pub fn how_measured(&self) -> String {
        let counted = self.bars.iter().filter(|b| b.reached && !b.fails).count();
        match self.estimated() {
            0 => "all measured".to_string(),
            e if e == counted => "all estimated".to_string(),
            e => format!("{e} of {counted} estimated"),
        }
    }
}

const WIDTH: f64 = 1300.0;
const LABEL: f64 = 200.0;
const BAR_H: f64 = 30.0;
const TOP: f64 = 34.0;
const NAME_SIZE: f64 = 11.0;
const TIME_SIZE: f64 = 10.0;

/// Tick spacing: the smallest of 1, 2, 5, 10, 20, 30, 60... seconds at least 70 pixels apart.
fn tick_step(scale: f64) -> f64 {
    const STEPS: [f64; 12] = [1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1200.0, 3600.0];
    STEPS.iter().copied().find(|s| s * scale >= 70.0).unwrap_or(7200.0)
}

pub fn render(cell: &Cell, rows: &[Row]) -> String {
    let longest = rows.iter().map(Row::length).fold(1.0, f64::max);
    let waits = rows.iter().flat_map(|r| &r.bars).any(|b| b.wait > 0.0);
    let scale = (WIDTH - LABEL - 30.0) / longest;
    let name = |k: PartId| cell.part(k).name.clone();
    // Names on the bars when every one fits; else upright below them.
    let fits =
        rows.iter().flat_map(|r| &r.bars).all(|b| text_width(&name(b.skill), NAME_SIZE) + 8.0 <= b.seconds * scale);
    let below = if fits {
        14.0
    } else {
        let widest =
            rows.iter().flat_map(|r| &r.bars).map(|b| text_width(&format!("{}. {}", 64, name(b.skill)), NAME_SIZE));
        widest.fold(0.0, f64::max) + 14.0
    };
    let row_h = |r: &Row| (BAR_H + below).max(46.0) + if r.failure.is_some() { 22.0 } else { 12.0 };
    let body: f64 = rows.iter().map(row_h).sum();
    let height = TOP + body + if waits { 48.0 } else { 30.0 };
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"timeline\" data-names=\"{}\" width=\"{w}\" height=\"{h}\" \
         viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\
         <defs><pattern id=\"timeline-estimate\" width=\"6\" height=\"6\" patternUnits=\"userSpaceOnUse\" \
         patternTransform=\"rotate(45)\"><line x1=\"0\" y1=\"0\" x2=\"0\" y2=\"6\" stroke=\"#fff\" stroke-width=\"2.5\" \
         stroke-opacity=\"0.6\"/></pattern></defs>",
        if fits { "on-bars" } else { "below-bars" },
        w = px(WIDTH),
        h = px(height)
    );
    let step = tick_step(scale);
    let mut t = 0.0;
    while t <= longest + 1e-9 {
        let x = LABEL + t * scale;
        let _ = write!(
            s,
            "<line x1=\"{x}\" y1=\"{y1}\" x2=\"{x}\" y2=\"{y2}\" stroke=\"#e4e4e4\"/>\
             <text x=\"{x}\" y=\"{ty}\" text-anchor=\"middle\" fill=\"#555\" data-tick=\"{t}\">{t:.0} s</text>",
            x = px(x),
            y1 = px(TOP - 8.0),
            y2 = px(TOP + body),
            ty = px(TOP - 14.0)
        );
        t += step;
    }
    let mut y = TOP;
    for (i, row) in rows.iter().enumerate() {
        let mut total = match row.failure {
            Some(_) => format!("{} to the failure", seconds(row.total())),
            None => format!("{} expected", seconds(row.total())),
        };
        if row.waited() > 0.0 {
            let _ = write!(total, ", {} waiting", seconds(row.waited()));
        }
        let _ = write!(
            s,
            "<g data-row=\"{i}\" data-total=\"{:.2}\" data-estimated=\"{}\"{}><text x=\"4\" y=\"{}\" \
             font-weight=\"bold\">{}</text>\
             <text x=\"4\" y=\"{}\" fill=\"#555\" font-size=\"11\">{}</text>\
             <text x=\"4\" y=\"{}\" fill=\"#555\" font-size=\"11\">{}</text>",
            row.total(),
            row.estimated(),
            if row.waited() > 0.0 { format!(" data-waited=\"{:.2}\"", row.waited()) } else { String::new() },
            px(y + 12.0),
            esc(&row.label),
            px(y + 27.0),
            esc(&total),
            px(y + 41.0),
            esc(&row.how_measured())
        );
        // Upright names below the bars, each at its bar's middle unless the one before it is too close: then just
        // after it, with a leader from its bar.
        let mut next_free = LABEL;
        let mut x = LABEL;
        for (step_index, bar) in row.bars.iter().enumerate() {
            let w = bar.seconds * scale;
            let name = name(bar.skill);
            if bar.wait > 0.0 {
                let gap = bar.wait * scale;
                let _ = write!(
                    s,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#eeeeee\" stroke=\"#999\" \
                     stroke-dasharray=\"2 2\" data-wait=\"{:.2}\" data-waits-for=\"{}\"><title>{}. waiting {} for \
                     {}</title></rect>",
                    px(x),
                    px(y + BAR_H / 3.0),
                    px(gap.max(0.5)),
                    px(BAR_H / 3.0),
                    bar.wait,
                    esc(&name),
                    step_index + 1,
                    seconds(bar.wait),
                    esc(&name)
                );
                let words = format!("waits {}", seconds(bar.wait));
                if text_width(&words, TIME_SIZE) + 6.0 <= gap {
                    let _ = write!(
                        s,
                        "<text x=\"{}\" y=\"{}\" font-size=\"{TIME_SIZE}\" fill=\"#555\">{}</text>",
                        px(x + 3.0),
                        px(y + BAR_H / 3.0 - 3.0),
                        esc(&words)
                    );
                }
                x += gap;
                next_free = next_free.max(x);
            }
            let colour = if bar.reached { skill_colour(bar.skill) } else { "#cccccc".to_string() };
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
                 stroke=\"{stroke}\"{dash} data-skill=\"{}\" \
                          data-measured=\"{}\"><title>{}. {}: {} ({how})</title></rect>",
                px(x),
                px(y),
                px(w.max(0.5)),
                esc(&name),
                bar.measured,
                step_index + 1,
                esc(&name),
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
            let ink = if bar.reached && !bar.fails { text_on(&colour) } else { "#333" };
            let mark = if bar.fails { "\u{2715} " } else { "" };
            let time = format!("{:.1}{}", bar.seconds, if bar.measured { "" } else { " est." });
            let short = format!("{:.1}", bar.seconds);
            if fits {
                let _ = write!(
                    s,
                    "<text x=\"{}\" y=\"{}\" font-size=\"{NAME_SIZE}\" fill=\"{ink}\" \
                     data-label=\"{}\">{mark}{}</text>",
                    px(x + 3.0),
                    px(y + 13.0),
                    esc(&name),
                    esc(&name)
                );
            } else {
                let centre = (x + w / 2.0).max(next_free);
                next_free = centre + NAME_SIZE + 2.0;
                let _ = write!(
                    s,
                    "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#999\" stroke-width=\"0.8\"/>\
                     <text transform=\"translate({},{}) rotate(-90)\" text-anchor=\"end\" font-size=\"{NAME_SIZE}\" \
                     fill=\"{}\" data-label=\"{}\">{mark}{}. {}</text>",
                    px(x + w / 2.0),
                    px(y + BAR_H),
                    px(centre),
                    px(y + BAR_H + 6.0),
                    px(centre + 4.0),
                    px(y + BAR_H + 8.0),
                    if bar.fails { "#d00000" } else { "#222" },
                    esc(&name),
                    step_index + 1,
                    esc(&name)
                );
            }
            // The time on the bar where it fits, to the tenth; the tooltip has it to the hundredth.
            let shown = [time, short].into_iter().find(|t| text_width(t, TIME_SIZE) + 5.0 <= w);
            if let Some(t) = shown {
                let _ = write!(
                    s,
                    "<text x=\"{}\" y=\"{}\" font-size=\"{TIME_SIZE}\" fill=\"{ink}\" data-time=\"{}\">{}</text>",
                    px(x + 3.0),
                    px(y + if fits { 26.0 } else { 19.0 }),
                    bar.seconds,
                    esc(&t)
                );
            }
            x += w;
        }
        if let Some(why) = &row.failure {
            let _ = write!(
                s,
                "<text x=\"{}\" y=\"{}\" fill=\"#a00000\" font-size=\"11\">{}</text>",
                px(LABEL),
                px(y + (BAR_H + below).max(46.0) + 10.0),
                esc(why)
            );
        }
        s.push_str("</g>");
        y += row_h(row);
    }
    let ly = TOP + body + 8.0;
    let _ = write!(
        s,
        "<g font-size=\"11\" fill=\"#333\"><rect x=\"{LABEL}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#1f77b4\"/>\
         <text x=\"{}\" y=\"{}\">the planner's mean measured on the robot in that step</text>\
         <rect x=\"{}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#1f77b4\" fill-opacity=\"0.35\" stroke=\"#333\" \
         stroke-dasharray=\"3 2\"/><text x=\"{}\" y=\"{}\">the twin's estimate (est.: never measured in that step)</text>\
         <rect x=\"{}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"#ccc\" stroke=\"#d00000\" stroke-width=\"2\"/>\
         <text x=\"{}\" y=\"{}\">the step that fails, and the steps never reached</text>{}</g>",
        px(ly),
        px(LABEL + 32.0),
        px(ly + 10.0),
        px(LABEL + 350.0),
        px(ly),
        px(LABEL + 382.0),
        px(ly + 10.0),
        px(LABEL + 700.0),
        px(ly),
        px(LABEL + 732.0),
        px(ly + 10.0),
        if waits {
            format!(
                "<rect x=\"{}\" y=\"{}\" width=\"26\" height=\"8\" fill=\"#eeeeee\" stroke=\"#999\" \
                 stroke-dasharray=\"2 2\"/><text x=\"{}\" y=\"{}\">waiting for a part</text>",
                px(LABEL),
                px(ly + 20.0),
                px(LABEL + 32.0),
                px(ly + 28.0)
            )
        } else {
            String::new()
        }
    );
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bar(skill: usize, seconds: f64, wait: f64) -> Bar {
        Bar { skill: PartId(skill as u8), seconds, nominal: seconds, measured: true, reached: true, fails: false, wait }
    }

    #[test]
    fn a_wait_is_drawn_before_its_bar_and_counted_in_the_total() {
        let cell = ipc_types::cell::builtin::cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let waiting = Row { label: "late".into(), bars: vec![bar(0, 10.0, 0.0), bar(1, 8.0, 12.5)], failure: None };
        assert_eq!(waiting.total(), 30.5);
        assert_eq!(waiting.waited(), 12.5);
        let svg = render(&cell, std::slice::from_ref(&waiting));
        assert_eq!(svg.matches("data-wait=\"").count(), 1, "{svg}");
        assert!(svg.contains("data-wait=\"12.50\""), "{svg}");
        assert!(svg.contains("data-waited=\"12.50\""), "{svg}");
        assert!(svg.contains("waiting for a part"), "the legend says what the gap is");
        // The waited-for bar starts after the gap: to the right of where the first bar ends.
        let first_end = LABEL + 10.0 * (WIDTH - LABEL - 30.0) / 30.5;
        let second = format!("data-skill=\"{}\"", esc(&cell.part(PartId(1)).name));
        let at = svg.find(&second).unwrap_or_else(|| panic!("no bar for the second skill: {svg}"));
        let rect = svg[..at].rfind("<rect x=\"").map(|i| &svg[i + 9..at]).unwrap_or_default();
        let x: f64 = rect.split('"').next().and_then(|t| t.parse().ok()).unwrap_or(0.0);
        assert!(x > first_end + 1.0, "{x} {first_end}");

        let on_time = Row { label: "on time".into(), bars: vec![bar(0, 10.0, 0.0), bar(1, 8.0, 0.0)], failure: None };
        let svg = render(&cell, &[on_time]);
        assert!(!svg.contains("data-wait") && !svg.contains("waiting for a part"), "{svg}");
    }

    #[test]
    fn ticks_stay_apart_at_any_length() {
        for longest in [3.0, 40.0, 75.0, 200.0, 1000.0, 5000.0] {
            let scale = (WIDTH - LABEL - 30.0) / longest;
            assert!(tick_step(scale) * scale >= 70.0, "{longest} s");
        }
    }
}
