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

/// The most skills the page tells apart by colour alone; beyond it each skill's name is written on it.
pub const DISTINCT_COLOURS: usize = 12;

/// One colour per skill, told apart even where the cell gives two parts one colour (the Cranfield pegs): a
/// qualitative palette for the first twelve, then hues a golden angle apart at three lightnesses, so that no two
/// skills of a cell of up to 64 parts share one (they come closer, so beyond twelve the figures write the names).
pub fn skill_colour(skill: PartId) -> String {
    const PALETTE: [&str; DISTINCT_COLOURS] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
        "#393b79", "#637939",
    ];
    if let Some(c) = PALETTE.get(skill.index()) {
        return (*c).to_string();
    }
    let i = (skill.index() - DISTINCT_COLOURS) as f64;
    let hue = (i * 137.507_764) % 360.0;
    let lightness = [0.42, 0.58, 0.32][skill.index() % 3];
    hsl(hue, 0.62, lightness)
}

/// `#rrggbb` of a hue (degrees), saturation and lightness (0 to 1).
fn hsl(hue: f64, saturation: f64, lightness: f64) -> String {
    let c = (1.0 - (2.0 * lightness - 1.0).abs()) * saturation;
    let h = hue / 60.0;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = lightness - c / 2.0;
    let byte = |v: f64| ((v + m).clamp(0.0, 1.0) * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

/// Black or white, whichever reads better on `colour` (`#rrggbb`).
pub fn text_on(colour: &str) -> &'static str {
    let channel = |i: usize| colour.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok()).map_or(0.0, f64::from);
    let luminance = 0.299 * channel(1) + 0.587 * channel(3) + 0.114 * channel(5);
    if luminance > 150.0 { "#111" } else { "#fff" }
}

/// How wide `text` is at `size` pixels, about (the page's sans-serif averages 0.56 em a character).
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * size * 0.56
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
        assert_eq!(text_on("#ffffff"), "#111");
        assert_eq!(text_on("#1f77b4"), "#fff");
    }

    #[test]
    fn every_skill_of_a_large_cell_has_its_own_colour() {
        let colours: std::collections::BTreeSet<String> = (0..64u8).map(|k| skill_colour(PartId(k))).collect();
        assert_eq!(colours.len(), 64);
        assert!(colours.iter().all(|c| c.len() == 7 && c.starts_with('#')), "{colours:?}");
    }
}
