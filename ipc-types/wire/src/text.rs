//! Text in fixed-size byte fields: UTF-8, NUL-padded, cut at a character boundary when too long.

use super::WireError;

/// Writes `text` into `field`, padding with NULs; text that does not fit is cut at a character boundary.
pub fn write_text(field: &mut [u8], text: &str) {
    field.fill(0);
    let mut end = text.len().min(field.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
}

/// Reads the text in `field`: up to the first NUL, which must be valid UTF-8.
pub fn read_text(field: &[u8], name: &'static str) -> Result<String, WireError> {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    std::str::from_utf8(&field[..end]).map(str::to_string).map_err(|_| WireError::NotText { field: name })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_is_cut_at_a_character_boundary() {
        let mut field = [0u8; 8];
        write_text(&mut field, "finger");
        assert_eq!(read_text(&field, "t").unwrap(), "finger");
        write_text(&mut field, "ääääää"); // 12 bytes, 2 per character
        assert_eq!(read_text(&field, "t").unwrap(), "ääää");
        assert!(read_text(&[0xff, 0xfe], "t").is_err());
    }
}
