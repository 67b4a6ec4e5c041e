//! Faults the controller simulator injects on request, and the `--fault` syntax that names them.
//!
//! `KIND[@key=value,...]`. Program faults fire once (add `repeat` to fire on every match), on the first program
//! that matches `skill=K` (a program named `skill_K...`) or `program=N` (the N-th program received, from 0), from
//! the `from=N`-th program on if given, at
//! `segment=S` (the S-th `movel` of that program, from 0: the transit is 0; default 0), `at=F` of the way through
//! that move (0 < F < 1; default drawn from the simulator's seed, so the same seed fires at the same point):
//!
//! - `protective-stop@skill=3,segment=2`: the robot stops on the spot, the program is paused (not ended) and the
//!   safety mode is PROTECTIVE_STOP until the Dashboard's `unlock protective stop`, 5 s of controller time later at
//!   the earliest;
//! - `estop@skill=1`: an emergency stop: the program ends, the safety mode is ROBOT_EMERGENCY_STOP and the arm is
//!   powered off until `close safety popup`, `power on`, `brake release`;
//! - `drop@skill=2`: every client connection is closed mid-move; the program goes on;
//! - `runtime-exception@skill=0`: the program ends with a runtime exception at that `movel`'s line;
//! - `never-ends@skill=4`: the program does its moves but never ends, until stopped or replaced;
//! - `clock-back@skill=2,by=9.2`: the controller's clock (RTDE `timestamp`) steps back by `by` seconds (default
//!   10) and runs on from there, as after a clock reset; the program and its timing are unchanged;
//! - `clock-freeze@skill=2`: the controller's clock stands still from then on, the program running on.
//!
//! Controller faults: `local-mode` (the robot is in local control: programs are refused, the Dashboard's `is in
//! remote control` says false). Stream faults, counted on one connection of one interface (`conn=C`, default 1,
//! the first connection ever made to it), on its N-th package sent (`n=N`, from 1): `malformed-rtde@n=5` (the
//! data package is one byte short of its recipe, its frame still consistent), `truncated-rtde@n=5` (half the
//! package, then the connection closes), `malformed-primary@n=3` (a robot state package whose sub-package length
//! overruns it), `truncated-primary@n=3`.

use std::fmt;
use std::str::FromStr;

/// What happens to the program.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgramFaultKind {
    ProtectiveStop,
    EmergencyStop,
    Drop,
    RuntimeException,
    NeverEnds,
    ClockBack,
    ClockFreeze,
}

/// Which program a fault waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selector {
    Skill(u8),
    Program(u64),
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProgramFault {
    pub kind: ProgramFaultKind,
    pub selector: Selector,
    pub segment: usize,
    pub at: Option<f64>,
    pub repeat: bool,
    /// Armed only from the `from`-th program on (from 0): `skill=K,from=N` is skill K's first program after N.
    pub from: u64,
    /// How far a `clock-back` steps the clock back, seconds (0 for the other kinds).
    pub by_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    Rtde,
    Primary,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamFaultKind {
    Malformed,
    Truncated,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamFault {
    pub kind: StreamFaultKind,
    pub interface: Interface,
    /// The package, counted from 1 on that connection.
    pub n: u64,
    /// The connection, counted from 1 on that interface.
    pub connection: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    Program(ProgramFault),
    LocalMode,
    Stream(StreamFault),
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--fault {spec:?}: {problem}")]
pub struct FaultError {
    pub spec: String,
    pub problem: String,
}

const KINDS: &str = "protective-stop, estop, drop, runtime-exception, never-ends, clock-back, clock-freeze, \
                     local-mode, malformed-rtde, truncated-rtde, malformed-primary, truncated-primary";

impl FromStr for Fault {
    type Err = FaultError;

    fn from_str(spec: &str) -> Result<Fault, FaultError> {
        let err = |problem: String| FaultError { spec: spec.to_string(), problem };
        let (kind, params) = spec.split_once('@').unwrap_or((spec, ""));
        let mut pairs = Vec::new();
        for part in params.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part.split_once('=').unwrap_or((part, ""));
            if pairs.iter().any(|(seen, _)| *seen == k) {
                return Err(err(format!("{k} is given twice")));
            }
            pairs.push((k, v));
        }
        let allow = |allowed: &[&str]| -> Result<(), FaultError> {
            match pairs.iter().find(|(k, _)| !allowed.contains(k)) {
                Some((k, _)) => Err(err(format!("{kind} takes {}, not {k}", allowed.join(", ")))),
                None => Ok(()),
            }
        };
        let get = |k: &str| pairs.iter().find(|(key, _)| *key == k).map(|(_, v)| *v);
        let int = |k: &str| -> Result<Option<u64>, FaultError> {
            get(k).map(|v| v.parse::<u64>().map_err(|_| err(format!("{k}={v:?} is not a whole number")))).transpose()
        };
        let program = |kind: ProgramFaultKind| -> Result<Fault, FaultError> {
            if kind == ProgramFaultKind::ClockBack {
                allow(&["skill", "program", "from", "segment", "at", "repeat", "by"])?;
            } else {
                allow(&["skill", "program", "from", "segment", "at", "repeat"])?;
            }
            let by_s = match (kind, get("by")) {
                (ProgramFaultKind::ClockBack, None) => 10.0,
                (_, None) => 0.0,
                (_, Some(v)) => match v.parse::<f64>() {
                    Ok(by) if by.is_finite() && by > 0.0 => by,
                    _ => return Err(err(format!("by={v:?} is not a positive number of seconds"))),
                },
            };
            let selector = match (int("skill")?, int("program")?) {
                (Some(k), None) => {
                    Selector::Skill(u8::try_from(k).map_err(|_| err(format!("skill={k} is not a part id")))?)
                }
                (None, Some(n)) => Selector::Program(n),
                _ => return Err(err("name exactly one of skill=K or program=N".into())),
            };
            let segment =
                usize::try_from(int("segment")?.unwrap_or(0)).map_err(|_| err("segment is too large".into()))?;
            let at = get("at")
                .map(|v| match v.parse::<f64>() {
                    Ok(f) if f > 0.0 && f < 1.0 => Ok(f),
                    _ => Err(err(format!("at={v:?} is not a fraction between 0 and 1"))),
                })
                .transpose()?;
            let repeat = match get("repeat") {
                None => false,
                Some("" | "true") => true,
                Some(v) => return Err(err(format!("repeat takes no value, not {v:?}"))),
            };
            let from = int("from")?.unwrap_or(0);
            Ok(Fault::Program(ProgramFault { kind, selector, segment, at, repeat, from, by_s }))
        };
        let stream = |kind: StreamFaultKind, interface: Interface| -> Result<Fault, FaultError> {
            allow(&["n", "conn"])?;
            let n = int("n")?.ok_or_else(|| err("give n=N, the package to spoil (from 1)".into()))?;
            let connection = int("conn")?.unwrap_or(1);
            if n == 0 || connection == 0 {
                return Err(err("n and conn count from 1".into()));
            }
            Ok(Fault::Stream(StreamFault { kind, interface, n, connection }))
        };
        match kind {
            "protective-stop" => program(ProgramFaultKind::ProtectiveStop),
            "estop" => program(ProgramFaultKind::EmergencyStop),
            "drop" => program(ProgramFaultKind::Drop),
            "runtime-exception" => program(ProgramFaultKind::RuntimeException),
            "never-ends" => program(ProgramFaultKind::NeverEnds),
            "clock-back" => program(ProgramFaultKind::ClockBack),
            "clock-freeze" => program(ProgramFaultKind::ClockFreeze),
            "local-mode" => {
                allow(&[])?;
                Ok(Fault::LocalMode)
            }
            "malformed-rtde" => stream(StreamFaultKind::Malformed, Interface::Rtde),
            "truncated-rtde" => stream(StreamFaultKind::Truncated, Interface::Rtde),
            "malformed-primary" => stream(StreamFaultKind::Malformed, Interface::Primary),
            "truncated-primary" => stream(StreamFaultKind::Truncated, Interface::Primary),
            other => Err(err(format!("unknown fault {other:?}; known: {KINDS}"))),
        }
    }
}

impl fmt::Display for ProgramFaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ProgramFaultKind::ProtectiveStop => "protective-stop",
            ProgramFaultKind::EmergencyStop => "estop",
            ProgramFaultKind::Drop => "drop",
            ProgramFaultKind::RuntimeException => "runtime-exception",
            ProgramFaultKind::NeverEnds => "never-ends",
            ProgramFaultKind::ClockBack => "clock-back",
            ProgramFaultKind::ClockFreeze => "clock-freeze",
        })
    }
}

/// The faults of one simulator run, with what has fired.
#[derive(Debug, Clone, Default)]
pub struct FaultPlan {
    program: Vec<(ProgramFault, bool)>,
    pub local_mode: bool,
    pub streams: Vec<StreamFault>,
}

impl FaultPlan {
    pub fn new(faults: &[Fault]) -> FaultPlan {
        let mut plan = FaultPlan::default();
        for f in faults {
            match f {
                Fault::Program(p) => plan.program.push((p.clone(), false)),
                Fault::LocalMode => plan.local_mode = true,
                Fault::Stream(s) => plan.streams.push(*s),
            }
        }
        plan
    }

    /// The program faults that the program `index`, running skill `skill`, sets off; they are marked fired.
    pub fn take_for_program(&mut self, index: u64, skill: Option<u8>) -> Vec<ProgramFault> {
        let mut out = Vec::new();
        for (f, fired) in &mut self.program {
            let matches = match f.selector {
                Selector::Skill(k) => skill == Some(k),
                Selector::Program(n) => n == index,
            };
            if matches && index >= f.from && (f.repeat || !*fired) {
                *fired = true;
                out.push(f.clone());
            }
        }
        out
    }

    /// The stream fault for the `connection`-th connection (from 1) of `interface`, if any.
    pub fn stream_fault(&self, interface: Interface, connection: u64) -> Option<StreamFault> {
        self.streams.iter().find(|s| s.interface == interface && s.connection == connection).copied()
    }
}

/// The `--fault` values, for the command's help.
pub const HELP: &str = "protective-stop@skill=K[,segment=S][,at=F][,repeat] | estop@... | drop@... | \
runtime-exception@... | never-ends@... | clock-back@...[,by=S] | clock-freeze@... (each also with program=N instead of skill=K, and from=N to arm it from \
the N-th program on) | local-mode | \
malformed-rtde@n=N[,conn=C] | truncated-rtde@n=N | malformed-primary@n=N | truncated-primary@n=N";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_faults_parse_and_only_clock_back_takes_a_step() {
        let back = "clock-back@skill=2,by=9.2".parse::<Fault>();
        assert!(
            matches!(back, Ok(Fault::Program(ProgramFault { kind: ProgramFaultKind::ClockBack, by_s, .. })) if by_s == 9.2)
        );
        let default = "clock-back@program=0".parse::<Fault>();
        assert!(matches!(default, Ok(Fault::Program(ProgramFault { by_s, .. })) if by_s == 10.0));
        assert!("clock-back@skill=2,by=-1".parse::<Fault>().is_err());
        assert!("clock-freeze@skill=2,by=3".parse::<Fault>().is_err());
        assert!(matches!(
            "clock-freeze@skill=1".parse::<Fault>(),
            Ok(Fault::Program(ProgramFault { kind: ProgramFaultKind::ClockFreeze, .. }))
        ));
    }

    #[test]
    fn program_faults_parse_with_their_defaults() {
        assert_eq!(
            "protective-stop@skill=3,segment=2".parse::<Fault>(),
            Ok(Fault::Program(ProgramFault {
                kind: ProgramFaultKind::ProtectiveStop,
                selector: Selector::Skill(3),
                segment: 2,
                at: None,
                repeat: false,
                from: 0,
                by_s: 0.0
            }))
        );
        assert_eq!(
            "runtime-exception@skill=6,from=4000".parse::<Fault>().map(|f| match f {
                Fault::Program(p) => (p.selector, p.from),
                _ => (Selector::Program(0), 0),
            }),
            Ok((Selector::Skill(6), 4000))
        );
        assert_eq!(
            "never-ends@program=4,at=0.5,repeat".parse::<Fault>(),
            Ok(Fault::Program(ProgramFault {
                kind: ProgramFaultKind::NeverEnds,
                selector: Selector::Program(4),
                segment: 0,
                at: Some(0.5),
                repeat: true,
                from: 0,
                by_s: 0.0
            }))
        );
        assert_eq!("local-mode".parse::<Fault>(), Ok(Fault::LocalMode));
        assert_eq!(
            "truncated-primary@n=3".parse::<Fault>(),
            Ok(Fault::Stream(StreamFault {
                kind: StreamFaultKind::Truncated,
                interface: Interface::Primary,
                n: 3,
                connection: 1
            }))
        );
    }

    #[test]
    fn bad_specs_say_why() {
        for (spec, says) in [
            ("explode", "unknown fault"),
            ("estop", "exactly one of skill=K or program=N"),
            ("estop@skill=1,program=2", "exactly one"),
            ("estop@skill=1,at=1.5", "not a fraction"),
            ("estop@skill=x", "not a whole number"),
            ("estop@skill=1,skill=2", "given twice"),
            ("estop@skill=1,n=2", "not n"),
            ("malformed-rtde", "give n=N"),
            ("malformed-rtde@n=0", "count from 1"),
            ("local-mode@skill=1", "not skill"),
        ] {
            let e = spec.parse::<Fault>().unwrap_err();
            assert!(e.to_string().contains(says), "{spec}: {e}");
        }
    }

    #[test]
    fn a_fault_fires_once_unless_repeated() {
        let faults: Vec<Fault> =
            ["estop@skill=1", "drop@program=2,repeat"].iter().map(|s| s.parse().unwrap()).collect();
        let mut plan = FaultPlan::new(&faults);
        assert!(plan.take_for_program(0, Some(0)).is_empty());
        assert_eq!(plan.take_for_program(1, Some(1)).len(), 1);
        assert!(plan.take_for_program(2, Some(1)).iter().all(|f| f.kind == ProgramFaultKind::Drop));
        assert_eq!(plan.take_for_program(3, Some(1)).len(), 0);
    }
}
