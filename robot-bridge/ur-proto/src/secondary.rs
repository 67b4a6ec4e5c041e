//! Sending URScript on the secondary (or primary) interface: plain text, one program per `def`/`sec` block.
//!
//! A controller executes a program once its closing `end` line has arrived with its newline, so what is sent always
//! ends with one (docs/ur-protocols.md, "Sending URScript"). [`encode_program`] gives the bytes to write;
//! [`ScriptFramer`] is the controller's side: it cuts the byte stream into whole programs, counting the block
//! keywords (`def`, `sec`, `thread`, `if`, `while`, `for` open, `end` closes) so that a program is handed over only
//! when its outermost block is closed. Lines and programs are bounded; what exceeds a bound is reported and skipped,
//! never buffered.

/// The longest program accepted.
pub const MAX_PROGRAM_LEN: usize = 64 * 1024;
/// The longest line accepted.
pub const MAX_LINE_LEN: usize = 4096;

/// The bytes that send `program`: its text, ending with a newline.
pub fn encode_program(program: &str) -> Vec<u8> {
    let mut out = program.as_bytes().to_vec();
    if !out.ends_with(b"\n") {
        out.push(b'\n');
    }
    out
}

/// What the framer could not accept.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("a line longer than {MAX_LINE_LEN} bytes")]
    LineTooLong,
    #[error("a program longer than {MAX_PROGRAM_LEN} bytes")]
    ProgramTooLong,
    #[error("line {line} is not UTF-8")]
    NotUtf8 { line: u32 },
}

/// One unit the controller would execute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Chunk {
    /// A whole `def ...: ... end` (or `sec`) block, with its newline-terminated lines.
    Program(String),
    /// A statement outside any block (a controller runs it as a one-line program).
    Statement(String),
}

/// Cuts a stream of URScript bytes into whole programs.
#[derive(Debug, Default)]
pub struct ScriptFramer {
    partial: Vec<u8>,
    /// Skipping the rest of a line that was too long.
    skipping_line: bool,
    program: String,
    depth: usize,
    /// The rest of this program is dropped (it was too long).
    discarding: bool,
    line_number: u32,
}

fn first_word(line: &str) -> &str {
    let t = line.trim_start();
    let end = t.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(t.len());
    &t[..end]
}

/// The line without its comment and surrounding blanks (`#` outside a string starts a comment).
fn code_of(line: &str) -> &str {
    let mut in_string = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => in_string = !in_string,
            '#' if !in_string => return line[..i].trim(),
            _ => {}
        }
    }
    line.trim()
}

impl ScriptFramer {
    pub fn new() -> ScriptFramer {
        ScriptFramer::default()
    }

    /// Feeds bytes; returns every unit completed by them, in order, and the problems met on the way.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Result<Chunk, FrameError>> {
        let mut out = Vec::new();
        for &b in bytes {
            if b != b'\n' {
                if self.skipping_line {
                    continue;
                }
                if self.partial.len() >= MAX_LINE_LEN {
                    self.partial.clear();
                    self.skipping_line = true;
                    out.push(Err(FrameError::LineTooLong));
                    self.abandon_program();
                    continue;
                }
                self.partial.push(b);
                continue;
            }
            self.line_number = self.line_number.saturating_add(1);
            if std::mem::take(&mut self.skipping_line) {
                continue;
            }
            let raw = std::mem::take(&mut self.partial);
            match String::from_utf8(raw) {
                Ok(line) => {
                    if let Some(chunk) = self.line(line, &mut out) {
                        out.push(Ok(chunk));
                    }
                }
                Err(_) => {
                    out.push(Err(FrameError::NotUtf8 { line: self.line_number }));
                    self.abandon_program();
                }
            }
        }
        out
    }

    fn abandon_program(&mut self) {
        if self.depth > 0 {
            self.discarding = true;
        }
    }

    fn line(&mut self, line: String, out: &mut Vec<Result<Chunk, FrameError>>) -> Option<Chunk> {
        let line = line.strip_suffix('\r').map(str::to_string).unwrap_or(line);
        let code = code_of(&line);
        let word = first_word(code);
        let opens = matches!(word, "def" | "sec" | "thread" | "if" | "while" | "for") && code.ends_with(':');
        let closes = word == "end" && code == "end";
        if self.depth == 0 {
            if code.is_empty() {
                return None;
            }
            if !opens {
                return Some(Chunk::Statement(code.to_string()));
            }
        }
        if !self.discarding {
            if self.program.len() + line.len() + 1 > MAX_PROGRAM_LEN {
                self.discarding = true;
                self.program.clear();
                out.push(Err(FrameError::ProgramTooLong));
            } else {
                self.program.push_str(&line);
                self.program.push('\n');
            }
        }
        if opens {
            self.depth += 1;
        } else if closes {
            self.depth = self.depth.saturating_sub(1);
            if self.depth == 0 {
                let program = std::mem::take(&mut self.program);
                return (!std::mem::take(&mut self.discarding)).then_some(Chunk::Program(program));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROGRAM: &str = "def skill_3():\n  movel(p[0.1,0.2,0.3,0,3.14,0], a=1.2, v=0.25, r=0)\n  sleep(0.35)\nend\n";

    #[test]
    fn a_program_is_its_text_with_a_final_newline() {
        assert_eq!(encode_program("def a():\nend"), b"def a():\nend\n");
        assert_eq!(encode_program(PROGRAM), PROGRAM.as_bytes());
    }

    #[test]
    fn a_program_comes_out_only_when_its_end_line_is_complete() {
        let mut f = ScriptFramer::new();
        let bytes = PROGRAM.as_bytes();
        let (a, b) = bytes.split_at(bytes.len() - 1);
        assert!(f.push(a).is_empty());
        assert_eq!(f.push(b), vec![Ok(Chunk::Program(PROGRAM.to_string()))]);
    }

    #[test]
    fn byte_by_byte_and_back_to_back_programs_frame_the_same() {
        let two = format!("{PROGRAM}\n# comment\n{PROGRAM}");
        let mut f = ScriptFramer::new();
        let mut out = Vec::new();
        for b in two.as_bytes() {
            out.extend(f.push(&[*b]));
        }
        assert_eq!(out, vec![Ok(Chunk::Program(PROGRAM.into())), Ok(Chunk::Program(PROGRAM.into()))]);
    }

    #[test]
    fn nested_blocks_and_comments_do_not_close_the_program() {
        let src = "def a():\n  if True: # an end here\n    sleep(1)\n  end\n  textmsg(\"# end\")\nend\n";
        let mut f = ScriptFramer::new();
        assert_eq!(f.push(src.as_bytes()), vec![Ok(Chunk::Program(src.into()))]);
    }

    #[test]
    fn statements_outside_blocks_come_out_alone() {
        let mut f = ScriptFramer::new();
        assert_eq!(f.push(b"stopl(2.0)\r\n\n"), vec![Ok(Chunk::Statement("stopl(2.0)".into()))]);
    }

    #[test]
    fn overlong_lines_and_programs_are_reported_and_skipped() {
        let mut f = ScriptFramer::new();
        let mut long = b"def a():\n  ".to_vec();
        long.extend(std::iter::repeat_n(b'x', MAX_LINE_LEN + 10));
        long.extend_from_slice(b"\nend\n");
        assert_eq!(f.push(&long), vec![Err(FrameError::LineTooLong)]);
        // The framer is usable again afterwards.
        assert_eq!(f.push(PROGRAM.as_bytes()), vec![Ok(Chunk::Program(PROGRAM.into()))]);
        let mut f = ScriptFramer::new();
        let mut huge = b"def a():\n".to_vec();
        for _ in 0..(MAX_PROGRAM_LEN / 10) {
            huge.extend_from_slice(b"  sleep(1)\n");
        }
        huge.extend_from_slice(b"end\n");
        assert_eq!(f.push(&huge), vec![Err(FrameError::ProgramTooLong)]);
        assert_eq!(
            f.push(&[0xff, b'\n']),
            vec![Err(FrameError::NotUtf8 { line: u32::try_from(MAX_PROGRAM_LEN / 10 + 3).unwrap() })]
        );
    }
}
