//! The Dashboard server's line protocol (port 29999): one ASCII command per `\n`-terminated line, one reply line.
//!
//! The greeting, the commands and the replies checked here are listed in docs/controller.md ("The Dashboard
//! server"); an unknown command is answered `could not understand: '<line>'`.

use crate::modes::{RobotMode, SafetyMode};

pub const GREETING: &str = "Connected: Universal Robots Dashboard Server";
/// The longest line either side accepts.
pub const MAX_LINE_LEN: usize = 4096;

/// A Dashboard command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    Load(String),
    Play,
    Pause,
    Stop,
    Quit,
    Shutdown,
    Running,
    ProgramState,
    RobotMode,
    SafetyMode,
    SafetyStatus,
    UnlockProtectiveStop,
    ClosePopup,
    CloseSafetyPopup,
    RestartSafety,
    PowerOn,
    PowerOff,
    BrakeRelease,
    IsInRemoteControl,
    GetLoadedProgram,
    PolyscopeVersion,
    Version,
    AddToLog(String),
    Popup(String),
    GetRobotModel,
    GetSerialNumber,
    IsProgramSaved,
    GetOperationalMode,
    /// Anything else, as received (without its line end).
    Unknown(String),
}

const FIXED: &[(&str, Command)] = &[
    ("play", Command::Play),
    ("pause", Command::Pause),
    ("stop", Command::Stop),
    ("quit", Command::Quit),
    ("shutdown", Command::Shutdown),
    ("running", Command::Running),
    ("programState", Command::ProgramState),
    ("robotmode", Command::RobotMode),
    ("safetymode", Command::SafetyMode),
    ("safetystatus", Command::SafetyStatus),
    ("unlock protective stop", Command::UnlockProtectiveStop),
    ("close popup", Command::ClosePopup),
    ("close safety popup", Command::CloseSafetyPopup),
    ("restart safety", Command::RestartSafety),
    ("power on", Command::PowerOn),
    ("power off", Command::PowerOff),
    ("brake release", Command::BrakeRelease),
    ("is in remote control", Command::IsInRemoteControl),
    ("get loaded program", Command::GetLoadedProgram),
    ("PolyscopeVersion", Command::PolyscopeVersion),
    ("version", Command::Version),
    ("get robot model", Command::GetRobotModel),
    ("get serial number", Command::GetSerialNumber),
    ("isProgramSaved", Command::IsProgramSaved),
    ("get operational mode", Command::GetOperationalMode),
];

impl Command {
    /// Reads one line (with or without its `\n` / `\r\n`). Keywords match case-insensitively and with any run of
    /// blanks between words, as clients differ in both.
    pub fn parse(line: &str) -> Command {
        let line = line.trim_end_matches(['\n', '\r']);
        let words: Vec<&str> = line.split_whitespace().collect();
        let normal = words.join(" ").to_ascii_lowercase();
        if let Some((_, c)) = FIXED.iter().find(|(k, _)| k.to_ascii_lowercase() == normal) {
            return c.clone();
        }
        let first = words.first().map(|w| w.to_ascii_lowercase());
        let argument =
            || line.trim_start().split_once(char::is_whitespace).map_or("", |(_, rest)| rest.trim()).to_string();
        match first.as_deref() {
            Some("load") if words.len() > 1 && words[1] != "installation" => Command::Load(argument()),
            Some("addtolog") => Command::AddToLog(argument()),
            Some("popup") => Command::Popup(argument()),
            _ => Command::Unknown(line.to_string()),
        }
    }

    /// The line a client sends, with its `\n`.
    pub fn to_line(&self) -> String {
        let text = match self {
            Command::Load(p) => format!("load {p}"),
            Command::AddToLog(t) => format!("addToLog {t}"),
            Command::Popup(t) => format!("popup {t}"),
            Command::Unknown(s) => s.clone(),
            fixed => FIXED.iter().find(|(_, c)| c == fixed).map_or_else(String::new, |(k, _)| (*k).to_string()),
        };
        format!("{text}\n")
    }
}

/// The program state `programState` reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgramState {
    Stopped,
    Playing,
    Paused,
}

impl ProgramState {
    pub fn name(self) -> &'static str {
        match self {
            ProgramState::Stopped => "STOPPED",
            ProgramState::Playing => "PLAYING",
            ProgramState::Paused => "PAUSED",
        }
    }
}

/// A reply a client can act on. Replies to action commands are plain text ([`Reply::Text`]): whether they mean
/// success is the command's business (see [`Reply::is_success_for`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    Running(bool),
    ProgramState { state: ProgramState, program: String },
    RobotMode(RobotMode),
    SafetyMode(SafetyMode),
    SafetyStatus(SafetyMode),
    RemoteControl(bool),
    LoadedProgram(Option<String>),
    Text(String),
}

/// A reply that does not read as the answer to its command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{command:?} expects a reply like {expected:?}, got {got:?}")]
pub struct UnexpectedReply {
    pub command: Command,
    pub expected: &'static str,
    pub got: String,
}

impl Reply {
    /// The line a server sends, with its `\n`.
    pub fn to_line(&self) -> String {
        let text = match self {
            Reply::Running(r) => format!("Program running: {r}"),
            Reply::ProgramState { state, program } => format!("{} {program}", state.name()),
            Reply::RobotMode(m) => format!("Robotmode: {}", m.name()),
            Reply::SafetyMode(m) => format!("Safetymode: {}", m.name()),
            Reply::SafetyStatus(m) => format!("Safetystatus: {}", m.name()),
            Reply::RemoteControl(r) => r.to_string(),
            Reply::LoadedProgram(Some(p)) => format!("Loaded program: {p}"),
            Reply::LoadedProgram(None) => "No program loaded".to_string(),
            Reply::Text(t) => t.clone(),
        };
        format!("{text}\n")
    }

    /// Reads the reply to `command`; queries give their typed value, anything else is text.
    pub fn parse(command: &Command, line: &str) -> Result<Reply, UnexpectedReply> {
        let line = line.trim_end_matches(['\n', '\r']);
        let bad =
            |expected: &'static str| UnexpectedReply { command: command.clone(), expected, got: line.to_string() };
        let boolean = |s: &str| match s.trim() {
            "true" => Some(true),
            "false" => Some(false),
            _ => None,
        };
        Ok(match command {
            Command::Running => Reply::Running(
                line.strip_prefix("Program running: ").and_then(boolean).ok_or_else(|| bad("Program running: true"))?,
            ),
            Command::ProgramState => {
                let (state, program) = line.split_once(' ').unwrap_or((line, ""));
                let state = match state {
                    "STOPPED" => ProgramState::Stopped,
                    "PLAYING" => ProgramState::Playing,
                    "PAUSED" => ProgramState::Paused,
                    _ => return Err(bad("PLAYING <program>")),
                };
                Reply::ProgramState { state, program: program.to_string() }
            }
            Command::RobotMode => Reply::RobotMode(
                line.strip_prefix("Robotmode: ")
                    .and_then(|m| RobotMode::from_name(m.trim()))
                    .ok_or_else(|| bad("Robotmode: RUNNING"))?,
            ),
            Command::SafetyMode => Reply::SafetyMode(
                line.strip_prefix("Safetymode: ")
                    .and_then(|m| SafetyMode::from_name(m.trim()))
                    .ok_or_else(|| bad("Safetymode: NORMAL"))?,
            ),
            Command::SafetyStatus => Reply::SafetyStatus(
                line.strip_prefix("Safetystatus: ")
                    .and_then(|m| SafetyMode::from_name(m.trim()))
                    .ok_or_else(|| bad("Safetystatus: NORMAL"))?,
            ),
            Command::IsInRemoteControl => Reply::RemoteControl(boolean(line).ok_or_else(|| bad("true"))?),
            Command::GetLoadedProgram => {
                if let Some(p) = line.strip_prefix("Loaded program: ") {
                    Reply::LoadedProgram(Some(p.to_string()))
                } else if line.starts_with("No program loaded") {
                    Reply::LoadedProgram(None)
                } else {
                    return Err(bad("Loaded program: <path>"));
                }
            }
            _ => Reply::Text(line.to_string()),
        })
    }

    /// Whether a text reply means that the action command was carried out.
    pub fn is_success_for(&self, command: &Command) -> bool {
        let Reply::Text(t) = self else { return true };
        match command {
            Command::Load(_) => t.starts_with("Loading program: "),
            Command::Play => t == "Starting program",
            Command::Pause => t == "Pausing program",
            Command::Stop => t == "Stopped",
            Command::UnlockProtectiveStop => t == "Protective stop releasing",
            Command::CloseSafetyPopup => t == "closing safety popup",
            Command::RestartSafety => t == "Restarting safety",
            Command::PowerOn => t == "Powering on",
            Command::PowerOff => t == "Powering off",
            Command::BrakeRelease => t == "Brake releasing",
            Command::AddToLog(_) => t == "Added log message",
            Command::Quit => t == "Disconnected",
            _ => !t.starts_with("could not understand"),
        }
    }
}

/// Cuts a byte stream into lines, bounded: a line over [`MAX_LINE_LEN`] is reported once and skipped.
#[derive(Debug, Default)]
pub struct LineFramer {
    partial: Vec<u8>,
    skipping: bool,
}

/// A line the framer could not accept.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    #[error("a line longer than {MAX_LINE_LEN} bytes")]
    TooLong,
    #[error("a line that is not UTF-8")]
    NotUtf8,
}

impl LineFramer {
    pub fn new() -> LineFramer {
        LineFramer::default()
    }

    /// Feeds bytes; returns each completed line without its `\n` (or `\r\n`).
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Result<String, LineError>> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == b'\n' {
                if std::mem::take(&mut self.skipping) {
                    continue;
                }
                let raw = std::mem::take(&mut self.partial);
                out.push(
                    String::from_utf8(raw)
                        .map(|s| s.strip_suffix('\r').map(str::to_string).unwrap_or(s))
                        .map_err(|_| LineError::NotUtf8),
                );
            } else if !self.skipping {
                if self.partial.len() >= MAX_LINE_LEN {
                    self.partial.clear();
                    self.skipping = true;
                    out.push(Err(LineError::TooLong));
                } else {
                    self.partial.push(b);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_read_and_write_as_lines() {
        assert_eq!(Command::parse("unlock protective stop\n"), Command::UnlockProtectiveStop);
        assert_eq!(Command::parse("Unlock  Protective Stop\r\n"), Command::UnlockProtectiveStop);
        assert_eq!(Command::parse("load /programs/a b.urp"), Command::Load("/programs/a b.urp".into()));
        assert_eq!(Command::parse("addToLog hello  world"), Command::AddToLog("hello  world".into()));
        assert_eq!(Command::parse("polyscopeversion"), Command::PolyscopeVersion);
        assert_eq!(Command::parse("frobnicate"), Command::Unknown("frobnicate".into()));
        assert_eq!(Command::parse("load installation x"), Command::Unknown("load installation x".into()));
        for (k, c) in FIXED {
            assert_eq!(c.to_line(), format!("{k}\n"));
            assert_eq!(Command::parse(&c.to_line()), *c);
        }
        assert_eq!(Command::Load("x.urp".into()).to_line(), "load x.urp\n");
    }

    #[test]
    fn query_replies_are_typed() {
        let cases = [
            (Command::Running, "Program running: true", Reply::Running(true)),
            (
                Command::ProgramState,
                "PLAYING skill_2",
                Reply::ProgramState { state: ProgramState::Playing, program: "skill_2".into() },
            ),
            (Command::RobotMode, "Robotmode: POWER_OFF", Reply::RobotMode(RobotMode::PowerOff)),
            (Command::SafetyMode, "Safetymode: PROTECTIVE_STOP", Reply::SafetyMode(SafetyMode::ProtectiveStop)),
            (
                Command::SafetyStatus,
                "Safetystatus: ROBOT_EMERGENCY_STOP",
                Reply::SafetyStatus(SafetyMode::RobotEmergencyStop),
            ),
            (Command::IsInRemoteControl, "false", Reply::RemoteControl(false)),
            (Command::GetLoadedProgram, "Loaded program: /a.urp", Reply::LoadedProgram(Some("/a.urp".into()))),
            (Command::GetLoadedProgram, "No program loaded", Reply::LoadedProgram(None)),
            (Command::Stop, "Stopped", Reply::Text("Stopped".into())),
        ];
        for (command, line, reply) in cases {
            assert_eq!(Reply::parse(&command, &format!("{line}\n")), Ok(reply.clone()), "{line}");
            assert_eq!(reply.to_line(), format!("{line}\n"));
        }
        assert!(Reply::parse(&Command::Running, "Program running: maybe").is_err());
        assert!(Reply::parse(&Command::RobotMode, "could not understand: 'robotmode'").is_err());
    }

    #[test]
    fn action_replies_tell_success() {
        let ok = Reply::Text("Protective stop releasing".into());
        assert!(ok.is_success_for(&Command::UnlockProtectiveStop));
        let no = Reply::Text("Cannot unlock protective stop until 5s after occurrence".into());
        assert!(!no.is_success_for(&Command::UnlockProtectiveStop));
        assert!(!Reply::Text("could not understand: 'x'".into()).is_success_for(&Command::Unknown("x".into())));
    }

    #[test]
    fn lines_are_framed_and_bounded() {
        let mut f = LineFramer::new();
        assert_eq!(f.push(b"play\r\nsto"), vec![Ok("play".to_string())]);
        assert_eq!(f.push(b"p\n"), vec![Ok("stop".to_string())]);
        let mut long = vec![b'x'; MAX_LINE_LEN + 1];
        long.extend_from_slice(b"\nrunning\n\xff\n");
        assert_eq!(f.push(&long), vec![Err(LineError::TooLong), Ok("running".to_string()), Err(LineError::NotUtf8)]);
    }
}
