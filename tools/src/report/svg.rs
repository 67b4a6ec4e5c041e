//! Small pieces of SVG and HTML text shared by the figures drawn by hand.

use ipc_types::PartId;

/// Text safe inside an element or a quoted attribute.
pub fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A coordinate in pixels: a tenth of a pixel is finer than any screen shows and keeps the page small.
pub fn px(x: f64) -> String {
    let r = (x * 10.0).round() / 10.0;
    if r == r.trunc() { format!("{r:.0}") } else { format!("{r:.1}") }
}

/// A polygon's `points` attribute.
pub fn points(poly: impl IntoIterator<Item = (f64, f64)>) -> String {
    poly.into_iter().map(|(x, y)| format!("{},{}", px(x), px(y))).collect::<Vec<_>>().join(" ")
}

/// One colour per skill, told apart even where the cell gives two parts one colour (the Cranfield pegs).
pub fn skill_colour(skill: PartId) -> &'static str {
    const PALETTE: [&str; 12] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
        "#393b79", "#637939",
    ];
    PALETTE[skill.index() % PALETTE.len()]
}

/// `#rrggbb` darkened by `factor` (0: black, 1: the colour), for outlines; an unreadable colour gives grey.
pub fn darker(colour: &str, factor: f64) -> String {
    let channel = |i: usize| colour.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok());
    match (colour.starts_with('#') && colour.len() == 7, channel(1), channel(3), channel(5)) {
        (true, Some(r), Some(g), Some(b)) => {
            let d = |c: u8| (f64::from(c) * factor.clamp(0.0, 1.0)).round() as u8;
            format!("#{:02x}{:02x}{:02x}", d(r), d(g), d(b))
        }
        _ => "#555555".to_string(),
    }
}

/// Seconds as the report prints them.
pub fn seconds(s: f64) -> String {
    format!("{s:.2} s")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_numbers_are_short() {
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        assert_eq!(px(12.04), "12");
        assert_eq!(px(-3.26), "-3.3");
        assert_eq!(darker("#ff8000", 0.5), "#804000");
        assert_eq!(darker("red", 0.5), "#555555");
    }
}
