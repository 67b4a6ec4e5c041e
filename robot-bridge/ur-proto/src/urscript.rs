//! The URScript subset twinplan sends, as a typed program: parsed from text (the controller's side) and written
//! to text (the bridge's side).
//!
//! A program is `def NAME():` (or `sec NAME():`), one statement per line, and `end`. The statements are the ones
//! a skill needs: `movel(pose, a=1.2, v=0.25, t=0, r=0)` (URScript's defaults; blending, `r > 0`, is refused),
//! `set_standard_digital_out(n, b)`, `set_configurable_digital_out(n, b)`, `set_tool_digital_out(n, b)`,
//! `sleep(t)`, `set_tcp(pose)`, `set_payload(m[, cog])` and `textmsg(a[, b])`; poses are `p[x, y, z, rx, ry, rz]`
//! (metres, rotation vector in radians); `#` starts a comment. Anything else is refused with the line and column
//! and a text in the form a controller's runtime exception uses (`compile_error_name_not_found:movej:`,
//! `syntax_error_on_line:3:...:`), so the controller simulator can report it the way a real controller does.
//!
//! One job, in one file on purpose: the grammar both sides share, so that what the bridge writes and what the
//! controller simulator parses cannot drift apart.

/// URScript's default tool acceleration and speed for `movel`.
pub const DEFAULT_ACCELERATION: f64 = 1.2;
pub const DEFAULT_SPEED: f64 = 0.25;

/// A pose as URScript writes it: `[x, y, z, rx, ry, rz]`.
pub type UrPose = [f64; 6];

/// Which digital outputs a `set_*_digital_out` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputBank {
    /// `set_standard_digital_out`, pins 0..=7.
    Standard,
    /// `set_configurable_digital_out`, pins 0..=7.
    Configurable,
    /// `set_tool_digital_out`, pins 0..=1.
    Tool,
}

impl OutputBank {
    fn function(self) -> &'static str {
        match self {
            OutputBank::Standard => "set_standard_digital_out",
            OutputBank::Configurable => "set_configurable_digital_out",
            OutputBank::Tool => "set_tool_digital_out",
        }
    }

    pub fn pins(self) -> u8 {
        match self {
            OutputBank::Standard | OutputBank::Configurable => 8,
            OutputBank::Tool => 2,
        }
    }
}

/// One statement of the subset.
#[derive(Debug, Clone, PartialEq)]
pub enum Instruction {
    MoveL { pose: UrPose, a: f64, v: f64, t: f64, r: f64 },
    SetDigitalOut { bank: OutputBank, pin: u8, value: bool },
    Sleep { seconds: f64 },
    SetTcp { pose: UrPose },
    SetPayload { mass: f64 },
    TextMsg { text: String },
}

/// A statement and where it stands (1-based line and column of its first character).
#[derive(Debug, Clone, PartialEq)]
pub struct Statement {
    pub line: u32,
    pub column: u32,
    pub instruction: Instruction,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgramKind {
    Def,
    Sec,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub kind: ProgramKind,
    pub name: String,
    pub statements: Vec<Statement>,
}

/// Why a program is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScriptErrorKind {
    Syntax { source_line: String },
    NameNotFound { name: String },
    TypeMismatch { function: String, message: String },
    Unsupported { function: String, message: String },
    NotAProgram,
}

/// A refused program: where, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}, column {column}: {}", self.controller_text())]
pub struct ScriptError {
    pub line: u32,
    pub column: u32,
    pub kind: ScriptErrorKind,
}

impl ScriptError {
    /// The text of the runtime exception a controller would report.
    pub fn controller_text(&self) -> String {
        match &self.kind {
            ScriptErrorKind::Syntax { source_line } => format!("syntax_error_on_line:{}:{}:", self.line, source_line),
            ScriptErrorKind::NameNotFound { name } => format!("compile_error_name_not_found:{name}:"),
            ScriptErrorKind::TypeMismatch { function, message } => {
                format!("compile_error_type_mismatch:{function}:{message}:")
            }
            ScriptErrorKind::Unsupported { function, message } => {
                format!("compile_error_unsupported:{function}:{message}:")
            }
            ScriptErrorKind::NotAProgram => {
                "compile_error_not_a_program:send statements inside def NAME(): ... end:".into()
            }
        }
    }
}

/// Whether `name` can name a program.
pub fn is_valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && name.len() <= 128
}

fn number(x: f64) -> String {
    // Rust prints the shortest text that reads back to the same double, without an exponent.
    if x == 0.0 { "0".to_string() } else { format!("{x}") }
}

fn pose_text(p: &UrPose) -> String {
    format!("p[{}]", p.iter().map(|x| number(*x)).collect::<Vec<_>>().join(", "))
}

fn quoted(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "'"))
}

impl Instruction {
    pub fn to_script(&self) -> String {
        match self {
            Instruction::MoveL { pose, a, v, t, r } => {
                format!(
                    "movel({}, a={}, v={}, t={}, r={})",
                    pose_text(pose),
                    number(*a),
                    number(*v),
                    number(*t),
                    number(*r)
                )
            }
            Instruction::SetDigitalOut { bank, pin, value } => {
                format!("{}({pin}, {})", bank.function(), if *value { "True" } else { "False" })
            }
            Instruction::Sleep { seconds } => format!("sleep({})", number(*seconds)),
            Instruction::SetTcp { pose } => format!("set_tcp({})", pose_text(pose)),
            Instruction::SetPayload { mass } => format!("set_payload({})", number(*mass)),
            Instruction::TextMsg { text } => format!("textmsg({})", quoted(text)),
        }
    }
}

impl Program {
    /// The program's text, newline-terminated. Statements are written one per line, indented by two spaces; the
    /// line and column stored in them are not used.
    pub fn to_script(&self) -> String {
        let keyword = match self.kind {
            ProgramKind::Def => "def",
            ProgramKind::Sec => "sec",
        };
        let mut out = format!("{keyword} {}():\n", self.name);
        for s in &self.statements {
            out.push_str("  ");
            out.push_str(&s.instruction.to_script());
            out.push('\n');
        }
        out.push_str("end\n");
        out
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Num(f64),
    Str(String),
    Punct(char),
}

struct Lexed {
    toks: Vec<(u32, Tok)>,
}

fn lex(line: &str, line_no: u32) -> Result<Lexed, ScriptError> {
    let syntax = |col: usize| ScriptError {
        line: line_no,
        column: u32::try_from(col + 1).unwrap_or(u32::MAX),
        kind: ScriptErrorKind::Syntax { source_line: line.trim().to_string() },
    };
    let bytes = line.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let col = u32::try_from(i + 1).unwrap_or(u32::MAX);
        if c == b'#' {
            break;
        } else if c.is_ascii_whitespace() {
            i += 1;
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            toks.push((col, Tok::Ident(line[start..i].to_string())));
        } else if c.is_ascii_digit() || c == b'.' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                i += 1;
                if i < bytes.len() && (bytes[i] == b'+' || bytes[i] == b'-') {
                    i += 1;
                }
                while i < bytes.len() && bytes[i].is_ascii_digit() {
                    i += 1;
                }
            }
            match line[start..i].parse::<f64>() {
                Ok(x) if x.is_finite() => toks.push((col, Tok::Num(x))),
                _ => return Err(syntax(start)),
            }
        } else if c == b'"' {
            let start = i;
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += 1;
            }
            if i >= bytes.len() {
                return Err(syntax(start));
            }
            toks.push((col, Tok::Str(line[start + 1..i].to_string())));
            i += 1;
        } else if b"()[],=:-+".contains(&c) {
            toks.push((col, Tok::Punct(char::from(c))));
            i += 1;
        } else {
            return Err(syntax(i));
        }
    }
    Ok(Lexed { toks })
}

#[derive(Debug, Clone, PartialEq)]
enum Val {
    Num(f64),
    Bool(bool),
    Pose(UrPose),
    List(Vec<f64>),
    Str(String),
}

impl Val {
    fn kind(&self) -> &'static str {
        match self {
            Val::Num(_) => "number",
            Val::Bool(_) => "bool",
            Val::Pose(_) => "pose",
            Val::List(_) => "list",
            Val::Str(_) => "string",
        }
    }
}

struct Parser<'a> {
    toks: &'a [(u32, Tok)],
    pos: usize,
    line: u32,
    source: &'a str,
}

/// The longest list literal accepted (a payload's centre of gravity has three numbers).
const MAX_LIST: usize = 16;

impl Parser<'_> {
    fn col(&self) -> u32 {
        self.toks
            .get(self.pos)
            .map_or_else(|| u32::try_from(self.source.trim_end().len() + 1).unwrap_or(u32::MAX), |(c, _)| *c)
    }

    fn syntax(&self) -> ScriptError {
        ScriptError {
            line: self.line,
            column: self.col(),
            kind: ScriptErrorKind::Syntax { source_line: self.source.trim().to_string() },
        }
    }

    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|(_, t)| t)
    }

    fn next(&mut self) -> Option<Tok> {
        let t = self.toks.get(self.pos).map(|(_, t)| t.clone());
        self.pos += 1;
        t
    }

    fn punct(&mut self, c: char) -> Result<(), ScriptError> {
        match self.peek() {
            Some(Tok::Punct(p)) if *p == c => {
                self.pos += 1;
                Ok(())
            }
            _ => Err(self.syntax()),
        }
    }

    fn is_punct(&self, c: char) -> bool {
        matches!(self.peek(), Some(Tok::Punct(p)) if *p == c)
    }

    fn signed_number(&mut self) -> Result<f64, ScriptError> {
        let sign = if self.is_punct('-') {
            self.pos += 1;
            -1.0
        } else {
            if self.is_punct('+') {
                self.pos += 1;
            }
            1.0
        };
        match self.next() {
            Some(Tok::Num(x)) => Ok(sign * x),
            _ => {
                self.pos -= 1;
                Err(self.syntax())
            }
        }
    }

    fn numbers_until_bracket(&mut self) -> Result<Vec<f64>, ScriptError> {
        let mut xs = Vec::new();
        if self.is_punct(']') {
            self.pos += 1;
            return Ok(xs);
        }
        loop {
            if xs.len() >= MAX_LIST {
                return Err(self.syntax());
            }
            xs.push(self.signed_number()?);
            if self.is_punct(',') {
                self.pos += 1;
                continue;
            }
            self.punct(']')?;
            return Ok(xs);
        }
    }

    fn value(&mut self) -> Result<Val, ScriptError> {
        match self.peek().cloned() {
            Some(Tok::Ident(id)) if id == "p" => {
                self.pos += 1;
                self.punct('[')?;
                let start = self.pos;
                let xs = self.numbers_until_bracket()?;
                let pose: UrPose = xs.try_into().map_err(|_| {
                    self.pos = start;
                    self.syntax()
                })?;
                Ok(Val::Pose(pose))
            }
            Some(Tok::Ident(id)) if id == "True" || id == "False" => {
                self.pos += 1;
                Ok(Val::Bool(id == "True"))
            }
            Some(Tok::Ident(id)) => Err(ScriptError {
                line: self.line,
                column: self.col(),
                kind: ScriptErrorKind::NameNotFound { name: id },
            }),
            Some(Tok::Str(s)) => {
                self.pos += 1;
                Ok(Val::Str(s))
            }
            Some(Tok::Punct('[')) => {
                self.pos += 1;
                Ok(Val::List(self.numbers_until_bracket()?))
            }
            _ => Ok(Val::Num(self.signed_number()?)),
        }
    }
}

/// A call's arguments bound to a signature's parameter names.
struct Bound {
    function: String,
    values: Vec<Option<Val>>,
    line: u32,
    column: u32,
}

impl Bound {
    fn mismatch(&self, message: String) -> ScriptError {
        ScriptError {
            line: self.line,
            column: self.column,
            kind: ScriptErrorKind::TypeMismatch { function: self.function.clone(), message },
        }
    }

    fn take(&mut self, i: usize, name: &str) -> Result<Val, ScriptError> {
        self.values[i].take().ok_or_else(|| self.mismatch(format!("missing argument {name}")))
    }

    fn num(&mut self, i: usize, name: &str, default: Option<f64>) -> Result<f64, ScriptError> {
        match (self.values[i].take(), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => Err(self.mismatch(format!("missing argument {name}"))),
            (Some(Val::Num(x)), _) => Ok(x),
            (Some(v), _) => Err(self.mismatch(format!("{name} must be a number, not a {}", v.kind()))),
        }
    }

    fn pose(&mut self, i: usize, name: &str) -> Result<UrPose, ScriptError> {
        match self.take(i, name)? {
            Val::Pose(p) => Ok(p),
            v => Err(self.mismatch(format!("{name} must be a pose p[...], not a {}", v.kind()))),
        }
    }
}

fn call(p: &mut Parser<'_>) -> Result<Instruction, ScriptError> {
    let column = p.col();
    let Some(Tok::Ident(function)) = p.next() else {
        p.pos = 0;
        return Err(p.syntax());
    };
    let params: &[&str] = match function.as_str() {
        "movel" => &["pose", "a", "v", "t", "r"],
        "set_standard_digital_out" | "set_configurable_digital_out" | "set_tool_digital_out" => &["n", "b"],
        "sleep" => &["t"],
        "set_tcp" => &["pose"],
        "set_payload" => &["m", "cog"],
        "textmsg" => &["s1", "s2"],
        "def" | "sec" | "if" | "while" | "for" | "thread" | "end" | "elif" | "else" | "return" | "global" => {
            p.pos = 0;
            return Err(p.syntax());
        }
        _ => {
            return Err(ScriptError { line: p.line, column, kind: ScriptErrorKind::NameNotFound { name: function } });
        }
    };
    p.punct('(')?;
    let mut values: Vec<Option<Val>> = vec![None; params.len()];
    let mut positional = 0;
    let mut seen_keyword = false;
    if !p.is_punct(')') {
        loop {
            let keyword = match (p.peek(), p.toks.get(p.pos + 1).map(|(_, t)| t)) {
                (Some(Tok::Ident(name)), Some(Tok::Punct('='))) => Some(name.clone()),
                _ => None,
            };
            let index = if let Some(name) = keyword {
                let arg_col = p.col();
                p.pos += 2;
                seen_keyword = true;
                params.iter().position(|q| *q == name).ok_or_else(|| ScriptError {
                    line: p.line,
                    column: arg_col,
                    kind: ScriptErrorKind::TypeMismatch {
                        function: function.clone(),
                        message: format!("no parameter called {name}"),
                    },
                })?
            } else {
                if seen_keyword || positional >= params.len() {
                    return Err(p.syntax());
                }
                positional += 1;
                positional - 1
            };
            let v = p.value()?;
            if values[index].replace(v).is_some() {
                return Err(ScriptError {
                    line: p.line,
                    column,
                    kind: ScriptErrorKind::TypeMismatch {
                        function: function.clone(),
                        message: format!("{} given twice", params[index]),
                    },
                });
            }
            if p.is_punct(',') {
                p.pos += 1;
                continue;
            }
            break;
        }
    }
    p.punct(')')?;
    if p.peek().is_some() {
        return Err(p.syntax());
    }
    let mut b = Bound { function: function.clone(), values, line: p.line, column };
    let instruction = match function.as_str() {
        "movel" => {
            let pose = b.pose(0, "pose")?;
            let a = b.num(1, "a", Some(DEFAULT_ACCELERATION))?;
            let v = b.num(2, "v", Some(DEFAULT_SPEED))?;
            let t = b.num(3, "t", Some(0.0))?;
            let r = b.num(4, "r", Some(0.0))?;
            if a <= 0.0 || v <= 0.0 || t < 0.0 || r < 0.0 {
                return Err(b.mismatch("a and v must be positive, t and r not negative".into()));
            }
            if r > 0.0 {
                return Err(ScriptError {
                    line: b.line,
                    column,
                    kind: ScriptErrorKind::Unsupported {
                        function,
                        message: format!("r={} blends, and this controller runs movel without blending", number(r)),
                    },
                });
            }
            Instruction::MoveL { pose, a, v, t, r }
        }
        "set_standard_digital_out" | "set_configurable_digital_out" | "set_tool_digital_out" => {
            let bank = match function.as_str() {
                "set_standard_digital_out" => OutputBank::Standard,
                "set_configurable_digital_out" => OutputBank::Configurable,
                _ => OutputBank::Tool,
            };
            let n = b.num(0, "n", None)?;
            let pins = bank.pins();
            if n.fract() != 0.0 || n < 0.0 || n >= f64::from(pins) {
                return Err(b.mismatch(format!("n must be an output number from 0 to {}", pins - 1)));
            }
            let value = match b.take(1, "b")? {
                Val::Bool(v) => v,
                v => return Err(b.mismatch(format!("b must be True or False, not a {}", v.kind()))),
            };
            // In range 0..8, checked above.
            Instruction::SetDigitalOut { bank, pin: n as u8, value }
        }
        "sleep" => {
            let seconds = b.num(0, "t", None)?;
            if seconds < 0.0 {
                return Err(b.mismatch("t must not be negative".into()));
            }
            Instruction::Sleep { seconds }
        }
        "set_tcp" => Instruction::SetTcp { pose: b.pose(0, "pose")? },
        "set_payload" => {
            let mass = b.num(0, "m", None)?;
            if mass < 0.0 {
                return Err(b.mismatch("m must not be negative".into()));
            }
            match b.values[1].take() {
                None => {}
                Some(Val::List(cog)) if cog.len() == 3 => {}
                Some(v) => return Err(b.mismatch(format!("cog must be a list of 3 numbers, not a {}", v.kind()))),
            }
            Instruction::SetPayload { mass }
        }
        _ => {
            let text = |v: Val| match v {
                Val::Str(s) => s,
                Val::Num(x) => number(x),
                Val::Bool(x) => if x { "True" } else { "False" }.to_string(),
                Val::Pose(p) => pose_text(&p),
                Val::List(xs) => format!("[{}]", xs.iter().map(|x| number(*x)).collect::<Vec<_>>().join(", ")),
            };
            let first = text(b.take(0, "s1")?);
            let second = b.values[1].take().map(text).unwrap_or_default();
            Instruction::TextMsg { text: first + &second }
        }
    };
    Ok(instruction)
}

fn header(line: &str) -> Option<(ProgramKind, String)> {
    let code = line.split('#').next().unwrap_or("").trim();
    let (kind, rest) = if let Some(r) = code.strip_prefix("def ") {
        (ProgramKind::Def, r)
    } else {
        (ProgramKind::Sec, code.strip_prefix("sec ")?)
    };
    let name = rest.trim().strip_suffix(':')?.trim_end().strip_suffix("()")?.trim_end();
    is_valid_name(name).then(|| (kind, name.to_string()))
}

/// Parses one whole program (as [`crate::secondary::ScriptFramer`] hands it over).
pub fn parse(source: &str) -> Result<Program, ScriptError> {
    let mut lines = source.lines().enumerate().map(|(i, l)| (u32::try_from(i + 1).unwrap_or(u32::MAX), l));
    let blank = |l: &str| {
        let t = l.trim();
        t.is_empty() || t.starts_with('#')
    };
    let Some((first_no, first)) = lines.by_ref().find(|(_, l)| !blank(l)) else {
        return Err(ScriptError { line: 1, column: 1, kind: ScriptErrorKind::NotAProgram });
    };
    let Some((kind, name)) = header(first) else {
        let not_a_program = !first.trim_start().starts_with("def") && !first.trim_start().starts_with("sec");
        return Err(ScriptError {
            line: first_no,
            column: 1,
            kind: if not_a_program {
                ScriptErrorKind::NotAProgram
            } else {
                ScriptErrorKind::Syntax { source_line: first.trim().to_string() }
            },
        });
    };
    let mut statements = Vec::new();
    let mut ended = false;
    for (no, line) in lines {
        if blank(line) {
            continue;
        }
        if ended {
            return Err(ScriptError {
                line: no,
                column: 1,
                kind: ScriptErrorKind::Syntax { source_line: line.trim().to_string() },
            });
        }
        if line.split('#').next().unwrap_or("").trim() == "end" {
            ended = true;
            continue;
        }
        let lexed = lex(line, no)?;
        let mut p = Parser { toks: &lexed.toks, pos: 0, line: no, source: line };
        let column = p.col();
        let instruction = call(&mut p)?;
        statements.push(Statement { line: no, column, instruction });
    }
    if !ended {
        let last = u32::try_from(source.lines().count()).unwrap_or(u32::MAX);
        return Err(ScriptError { line: last, column: 1, kind: ScriptErrorKind::Syntax { source_line: "end".into() } });
    }
    Ok(Program { kind, name, statements })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SKILL: &str = "\
def skill_3_17():
  # transit
  movel(p[0.1, -0.2, 0.3, 0, 2.5, 0], a=1.5, v=0.5, t=0, r=0)
  set_standard_digital_out(0, True)
  sleep(0.35)
  movel(p[0.1,-0.2,0.25,0,2.5,0], 4.0, 1.0)
  set_tool_digital_out(1, False)
  textmsg(\"done \", 3)
end
";

    fn mv(pose: UrPose, a: f64, v: f64) -> Instruction {
        Instruction::MoveL { pose, a, v, t: 0.0, r: 0.0 }
    }

    #[test]
    fn the_skill_subset_parses_with_lines_and_columns() {
        let p = parse(SKILL).unwrap();
        assert_eq!(p.name, "skill_3_17");
        assert_eq!(p.kind, ProgramKind::Def);
        let got: Vec<_> = p.statements.iter().map(|s| (s.line, s.column, s.instruction.clone())).collect();
        assert_eq!(
            got,
            vec![
                (3, 3, mv([0.1, -0.2, 0.3, 0.0, 2.5, 0.0], 1.5, 0.5)),
                (4, 3, Instruction::SetDigitalOut { bank: OutputBank::Standard, pin: 0, value: true }),
                (5, 3, Instruction::Sleep { seconds: 0.35 }),
                (6, 3, mv([0.1, -0.2, 0.25, 0.0, 2.5, 0.0], 4.0, 1.0)),
                (7, 3, Instruction::SetDigitalOut { bank: OutputBank::Tool, pin: 1, value: false }),
                (8, 3, Instruction::TextMsg { text: "done 3".into() }),
            ]
        );
    }

    #[test]
    fn movel_defaults_are_urscripts() {
        let p = parse("def a():\n movel(p[1,2,3,0,0,0])\nend\n").unwrap();
        assert_eq!(p.statements[0].instruction, mv([1.0, 2.0, 3.0, 0.0, 0.0, 0.0], 1.2, 0.25));
        let p = parse("def a():\n movel(p[1e-3,+2,-3.5E1,0,0,0], v=0.1, t=2)\nend\n").unwrap();
        assert_eq!(
            p.statements[0].instruction,
            Instruction::MoveL { pose: [0.001, 2.0, -35.0, 0.0, 0.0, 0.0], a: 1.2, v: 0.1, t: 2.0, r: 0.0 }
        );
    }

    #[test]
    fn written_programs_parse_back_to_themselves() {
        let p = parse(SKILL).unwrap();
        let text = p.to_script();
        let back = parse(&text).unwrap();
        let strip = |p: &Program| p.statements.iter().map(|s| s.instruction.clone()).collect::<Vec<_>>();
        assert_eq!(strip(&back), strip(&p));
        assert!(text.starts_with("def skill_3_17():\n  movel(p[0.1, -0.2, 0.3, 0, 2.5, 0], a=1.5, v=0.5, t=0, r=0)\n"));
        // Awkward doubles survive the round trip exactly.
        let x = [0.1 + 0.2, -1e-9, 123456.789, 1.0 / 3.0, 0.0, 7e-300];
        let p = Program {
            kind: ProgramKind::Def,
            name: "x".into(),
            statements: vec![Statement { line: 0, column: 0, instruction: mv(x, 1.2, 0.25) }],
        };
        assert_eq!(parse(&p.to_script()).unwrap().statements[0].instruction, mv(x, 1.2, 0.25));
    }

    fn err(src: &str) -> (u32, u32, String) {
        let e = parse(src).unwrap_err();
        (e.line, e.column, e.controller_text())
    }

    #[test]
    fn other_functions_are_names_not_found() {
        assert_eq!(
            err("def a():\n  movej([0,0,0,0,0,0])\nend\n"),
            (2, 3, "compile_error_name_not_found:movej:".into())
        );
        assert_eq!(err("def a():\n  movel(pose)\nend\n"), (2, 9, "compile_error_name_not_found:pose:".into()));
    }

    #[test]
    fn syntax_errors_name_the_line() {
        assert_eq!(
            err("def a():\n  movel(p[1,2,3,0,0,0]\nend\n"),
            (2, 23, "syntax_error_on_line:2:movel(p[1,2,3,0,0,0]:".into())
        );
        assert_eq!(
            err("def a():\n  movel(p[1,2,3,0,0], a=1)\nend\n").2,
            "syntax_error_on_line:2:movel(p[1,2,3,0,0], a=1):"
        );
        assert_eq!(err("def a():\n  if True:\n  end\nend\n").0, 2);
        assert_eq!(err("def a():\n  sleep(1) $\nend\n"), (2, 12, "syntax_error_on_line:2:sleep(1) $:".into()));
        assert_eq!(err("def a():\n  sleep(1)\n").2, "syntax_error_on_line:2:end:");
        assert_eq!(err("def a():\nend\nsleep(1)\n").0, 3);
        assert_eq!(err("def a(x):\nend\n").2, "syntax_error_on_line:1:def a(x)::");
        assert_eq!(
            err("sleep(1)\n").2,
            ScriptError { line: 1, column: 1, kind: ScriptErrorKind::NotAProgram }.controller_text()
        );
    }

    #[test]
    fn bad_arguments_are_type_mismatches_and_blending_is_refused() {
        assert_eq!(
            err("def a():\n  set_standard_digital_out(8, True)\nend\n").2,
            "compile_error_type_mismatch:set_standard_digital_out:n must be an output number from 0 to 7:"
        );
        assert_eq!(
            err("def a():\n  sleep(True)\nend\n").2,
            "compile_error_type_mismatch:sleep:t must be a number, not a bool:"
        );
        assert_eq!(
            err("def a():\n  movel(p[0,0,0,0,0,0], q=1)\nend\n").2,
            "compile_error_type_mismatch:movel:no parameter called q:"
        );
        assert_eq!(err("def a():\n  movel(p[0,0,0,0,0,0], v=0)\nend\n").0, 2);
        assert_eq!(err("def a():\n  sleep(1, 2)\nend\n").0, 2);
        assert_eq!(
            err("def a():\n  movel(p[0,0,0,0,0,0], r=0.01)\nend\n").2,
            "compile_error_unsupported:movel:r=0.01 blends, and this controller runs movel without blending:"
        );
    }
}
