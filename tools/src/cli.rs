//! The command line of docs/commands.md, as clap definitions. One job, kept in one file on purpose: the whole
//! command line's shape (every command, its arguments and their help texts) read at once; each command's work is in
//! `commands/`.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use clap::{Args, Parser, Subcommand, ValueEnum};
use ur_proto::ControllerAddress;
use ur_proto::address::AddressError;

#[derive(Debug, Parser)]
#[command(name = "twinplan", version = env!("TWINPLAN_VERSION"), about = "Finds a robot cell's fastest collision-free assembly order")]
pub struct Cli {
    #[command(flatten)]
    pub global: Global,
    #[command(subcommand)]
    pub command: Command,
}

/// Who uses which subcommand: the top-level `--help` lists them in these groups, in this order (clap lists
/// subcommands in one block; a test checks that every one is in exactly one group).
pub const GROUPS: [(&str, &[&str]); 4] = [
    (
        "The operator's commands",
        &["status", "plan", "flag", "supply", "ack", "reset-done", "doctor", "journal", "report"],
    ),
    (
        "The integrator's tools",
        &[
            "check",
            "eval",
            "feasibility",
            "optimum",
            "exec-skill",
            "teach",
            "controller-sim",
            "install",
            "uninstall",
            "completions",
        ],
    ),
    ("The process set's roles", &["run", "planner", "sim", "bridge"]),
    ("Research", &["experiment", "gen-cell"]),
];

/// The command line, its subcommands grouped by who uses them in `--help`.
pub fn command() -> clap::Command {
    let command = <Cli as clap::CommandFactory>::command();
    let mut groups = String::new();
    for (title, names) in GROUPS {
        groups += &format!("{title}:\n");
        for name in names {
            let about = command.find_subcommand(name).and_then(|c| c.get_about()).map(|a| a.to_string());
            groups += &listed(name, &about.unwrap_or_default());
        }
        groups += "\n";
    }
    command.help_template(format!(
        "{{about-with-newline}}\n{{usage-heading}} {{usage}}\n\n{groups}Options:\n{{options}}\n{{after-help}}"
    ))
    .after_help("`twinplan COMMAND --help` for a command's options and examples; docs/commands.md in the repository for its JSON keys and exit statuses.")
}

/// One subcommand's line in the grouped list: its name, then its description wrapped at 100 columns.
fn listed(name: &str, about: &str) -> String {
    const INDENT: usize = 18;
    let mut out = format!("  {name:<width$}", width = INDENT - 2);
    let mut column = INDENT;
    for word in about.split_whitespace() {
        if column + word.len() + 1 > 100 && column > INDENT {
            out += &format!("\n{:INDENT$}", "");
            column = INDENT;
        }
        if column > INDENT {
            out.push(' ');
            column += 1;
        }
        out += word;
        column += word.len();
    }
    out + "\n"
}

/// Options every subcommand takes.
#[derive(Debug, Args)]
#[command(next_help_heading = "Global options")]
pub struct Global {
    /// The cell file; without it, the built-in Cranfield reference cell.
    #[arg(long, global = true, env = "TWINPLAN_CELL")]
    pub cell: Option<PathBuf>,
    /// `json` prints one JSON document on stdout; logs and progress always go to stderr.
    #[arg(long, global = true, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// The iceoryx2 prefix that separates one run's services from another's.
    #[arg(long, global = true, env = "TWINPLAN_IPC_PREFIX", default_value = "twinplan_")]
    pub ipc_prefix: String,
    /// More logging on stderr: -v info, -vv debug, -vvv trace (TWINPLAN_LOG, a tracing filter such as
    /// `info` or `twinplan=debug,warn`, overrides both this and --quiet; a malformed one is refused).
    #[arg(short, long, global = true, action = clap::ArgAction::Count, conflicts_with = "quiet")]
    pub verbose: u8,
    /// Errors only on stderr.
    #[arg(short, long, global = true)]
    pub quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a cell file and summarise it.
    #[command(
        after_help = "Examples:\n  twinplan check --cell cells/cranfield/cell.toml\n  twinplan check --format json | jq .fingerprint"
    )]
    Check,
    /// Evaluate one skill, one transit, or a whole sequence in the digital twin.
    #[command(
        after_help = "Examples:\n  twinplan eval --assembled faceplate_bottom,shaft --skill pendulum\n  twinplan eval --assembled faceplate_bottom --from faceplate_bottom --skill shaft\n  twinplan eval --sequence demonstrated"
    )]
    Eval(EvalArgs),
    /// Map every state reachable from the empty assembly, evaluating each skill there once.
    #[command(after_help = "Examples:\n  twinplan feasibility\n  twinplan feasibility --list --format json > map.json")]
    Feasibility(FeasibilityArgs),
    /// The fastest complete plan of the cell, offline, with its proven lower bound and the gap between them.
    #[command(
        after_help = "Examples:\n  twinplan --cell cell.toml optimum\n  twinplan optimum --data /var/lib/twinplan --time-limit 300 --format json"
    )]
    Optimum(OptimumArgs),
    /// Generate a cell of a chosen size, for measuring growth.
    GenCell(GenCellArgs),
    /// The twin simulator role: serve evaluations of the cell over iceoryx2 until SIGTERM or SIGINT.
    Sim(SimArgs),
    /// The planner role: learn from the simulators and the robot, keeping everything in --data.
    Planner(PlannerArgs),
    /// Run seeded learning experiments of both strategies and write their figures.
    #[command(after_help = "Examples:\n  twinplan experiment --strategy model --runs 30 --figures --out /tmp/exp")]
    Experiment(ExperimentArgs),
    /// A simulated Universal Robots controller: Dashboard, primary, secondary and RTDE on TCP until SIGTERM.
    ControllerSim(ControllerSimArgs),
    /// The whole process set on this machine: controller simulator (or a real controller), bridge, simulators and
    /// planner, supervised; prints the learned plan against the demonstrated one and the first episode's.
    #[command(
        after_help = "Examples:\n  twinplan run\n  twinplan run --strategy paper --episodes 100 --data /tmp/run\n  twinplan run --robot ur://192.0.2.10 --data /var/lib/twinplan"
    )]
    Run(RunArgs),
    /// Flag a skill that failed on the real robot in a state (it is never sent there again until cleared), clear
    /// a flag, or list them.
    #[command(
        after_help = "Examples:\n  twinplan flag fail --skill pendulum --assembled faceplate_bottom,shaft --reason \"finger hits the peg\"\n  twinplan flag list\n  twinplan flag clear --skill pendulum --assembled faceplate_bottom,shaft"
    )]
    Flag(FlagArgs),
    /// Tell the running planner that a part is late (and when it is expected) or has arrived: it plans the rest of
    /// the assembly in progress with it, and the bridge holds the part's skill until then.
    #[command(
        after_help = "Examples:\n  twinplan supply late --part pendulum --eta 40\n  twinplan supply arrived --part pendulum"
    )]
    Supply(SupplyArgs),
    /// Acknowledge the protective (or emergency) stop that holds the bridge, once the cause is inspected.
    Ack(OperatorArgs),
    /// Tell the planner the cell is reset (the product is off): the next assembly may start.
    ResetDone(OperatorArgs),
    /// What runs (each role once, with its pid), the phase, the episode and step, the skill the robot runs and the
    /// parts assembled, the plan and its time, the last change of plan and why, and what waits on an operator.
    #[command(
        after_help = "Examples:\n  twinplan status\n  twinplan status --watch\n  sudo -u twinplan env TWINPLAN_IPC_ROOT=/run/twinplan/iceoryx2/ twinplan status --format json"
    )]
    Status(StatusArgs),
    /// The best plan with each skill's expected time.
    Plan(OperatorArgs),
    /// Check what the process set needs: prefix and root, shared memory and its owner, the processes, the
    /// controller and its remote control.
    Doctor(DoctorArgs),
    /// Stage the cell PC's installation under a root: binary, systemd units, sysusers.d and tmpfiles.d snippets,
    /// configuration, cell, state folder.
    Install(InstallArgs),
    /// Remove what `install` wrote under the root and prefix; the configuration and the learned data stay.
    Uninstall(InstallArgs),
    /// The robot bridge role: run skills on the controller for the planner over iceoryx2, keeping every result in
    /// an outbox until the planner has journalled it.
    Bridge(BridgeArgs),
    /// Run one skill on a controller and report its outcome, its duration on the controller clock and the final
    /// tool pose.
    #[command(
        after_help = "Examples:\n  twinplan exec-skill --controller ur://192.0.2.10 --skill faceplate_bottom --home"
    )]
    ExecSkill(ExecSkillArgs),
    /// Record a demonstrated skill: guide the robot by hand, press Enter at each waypoint, and get the skill in
    /// cell-file syntax.
    Teach(TeachArgs),
    /// Draw what a run learned as one self-contained HTML page: the plan against the demonstrated order, the
    /// learning curves, the feasibility map and a picture of every infeasible pair.
    #[command(
        after_help = "Examples:\n  twinplan run --data /tmp/run && twinplan report --data /tmp/run --out /tmp/report"
    )]
    Report(ReportArgs),
    /// What the planner's journal holds (records by kind, episodes, flags, samples per pair) and whether it is
    /// whole (checksums, a torn tail, a request recorded twice, records for another cell); exit 1 if not.
    #[command(
        after_help = "Examples:\n  twinplan journal --data /var/lib/twinplan\n  twinplan journal --data /tmp/run --format json | jq .integrity"
    )]
    Journal(JournalArgs),
    /// Print the shell completion script for bash, zsh or fish (`twinplan install` stages them system-wide).
    Completions(CompletionsArgs),
}

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(Debug, Args)]
pub struct JournalArgs {
    /// The data folder of `twinplan planner --data` or `twinplan run --data`.
    #[arg(long, env = "TWINPLAN_DATA")]
    pub data: PathBuf,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The run's data folder (of `twinplan run --data` or `twinplan planner --data`).
    #[arg(long, env = "TWINPLAN_DATA")]
    pub data: PathBuf,
    /// The folder to write `report.html` into (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct InstallArgs {
    /// The root to stage under (`/` installs for real).
    #[arg(long)]
    pub root: PathBuf,
    /// Where the binary, units, pages and completions go under the root: `/usr` for a package, `/usr/local` for a
    /// local install (the configuration stays in /etc, the data in /var/lib).
    #[arg(long, default_value = "/usr")]
    pub prefix: PathBuf,
}

/// How an operator command finds the process set.
#[derive(Debug, Args)]
pub struct OperatorArgs {
    /// iceoryx2's root folder of the set (the systemd units use /run/twinplan/iceoryx2/).
    #[arg(long, env = "TWINPLAN_IPC_ROOT")]
    pub ipc_root: Option<String>,
}

#[derive(Debug, Args)]
pub struct StatusArgs {
    #[command(flatten)]
    pub operator: OperatorArgs,
    /// Ask again every second until interrupted: on a terminal the view is redrawn in place, otherwise each view
    /// (each JSON document with --format json) follows the last.
    #[arg(long)]
    pub watch: bool,
}

#[derive(Debug, Args)]
pub struct FlagArgs {
    #[command(subcommand)]
    pub command: FlagCommand,
    #[command(flatten)]
    pub operator: OperatorArgs,
}

#[derive(Debug, Subcommand)]
pub enum FlagCommand {
    /// The skill fails on the real robot in this state: take it out of the allowed set.
    Fail {
        /// The skill, named by its part.
        #[arg(long)]
        skill: String,
        /// The parts already assembled, comma-separated ('' or omitted: none).
        #[arg(long, default_value = "")]
        assembled: String,
        /// Why, for the journal.
        #[arg(long)]
        reason: Option<String>,
        /// Cover this state alone. Without it the flag covers every state with the same key: the parts the twin
        /// said the skill's outcome depends on, as they are here (for the rare cause the twin's set misses).
        #[arg(long)]
        exact_state: bool,
    },
    /// Allow the skill again in this state (and every state its flag covers).
    Clear {
        /// The flagged skill, named by its part.
        #[arg(long)]
        skill: String,
        /// The parts assembled in a state the flag covers, comma-separated ('' or omitted: none): every flag of
        /// the skill that covers this state is cleared.
        #[arg(long, default_value = "")]
        assembled: String,
        /// Why it is allowed again, for the journal.
        #[arg(long)]
        reason: Option<String>,
    },
    /// Every flag in force.
    List,
}

#[derive(Debug, Args)]
pub struct SupplyArgs {
    #[command(subcommand)]
    pub command: SupplyCommand,
    #[command(flatten)]
    pub operator: OperatorArgs,
}

#[derive(Debug, Subcommand)]
pub enum SupplyCommand {
    /// The part is not in its kit: it is expected this many seconds from now (from when the planner takes the
    /// word, between two skills), for the assembly in progress, or the next one between two.
    Late {
        /// The part, by name.
        #[arg(long)]
        part: String,
        /// Seconds from now, 0 or more.
        #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
        eta: f64,
    },
    /// The part is in its kit now.
    Arrived {
        /// The part, by name.
        #[arg(long)]
        part: String,
    },
}

#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// Also check this controller: reachable, and in remote control.
    #[arg(long, value_name = "ADDR", env = "TWINPLAN_CONTROLLER")]
    pub controller: Option<String>,
    #[command(flatten)]
    pub operator: OperatorArgs,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// `sim` (the controller simulator, started here) or a controller address (ur://HOST...).
    #[arg(long, default_value = "sim", value_name = "sim|ADDR")]
    pub robot: Robot,
    /// Twin simulator processes.
    #[arg(long, default_value_t = 2)]
    pub sims: u32,
    /// `model` (the default: fewest physical episodes) or `paper`.
    #[arg(long, value_enum, default_value_t = StrategyName::Model)]
    pub strategy: StrategyName,
    /// Physical episodes.
    #[arg(long, default_value_t = 20)]
    pub episodes: u64,
    /// How many times faster than real time the simulated controller runs.
    #[arg(long, default_value_t = 200.0)]
    pub time_scale: f64,
    /// The run's seed: the planner's learning and the simulated controller's robot, as `experiment --seed` run 0.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The data folder (journal, outbox, logs); default: a new `twinplan-run-PID` folder here.
    #[arg(long, env = "TWINPLAN_DATA")]
    pub data: Option<PathBuf>,
    /// For the simulated controller: when a part's presence input (`present_input`) rises: `fixed` (the cell's available_at after each move home)
    /// or `random` (that, each part of each assembly late with --late-probability by an exponential delay of mean
    /// --late-mean seconds, drawn from --arrival-seed).
    #[arg(long, value_enum, default_value_t = ArrivalsName::Fixed)]
    pub arrivals: ArrivalsName,
    /// The seed of `--arrivals random`.
    #[arg(long, default_value_t = 1)]
    pub arrival_seed: u64,
    /// With `--arrivals random`: the probability that a part is late in an assembly.
    #[arg(long, default_value_t = 0.3)]
    pub late_probability: f64,
    /// With `--arrivals random`: a late part's mean delay, seconds (exponentially distributed).
    #[arg(long, default_value_t = 30.0)]
    pub late_mean: f64,
    /// A fault for the simulated controller to inject (repeatable; `twinplan controller-sim --help` lists them).
    #[arg(long, value_name = "FAULT")]
    pub fault: Vec<String>,
}

/// Which controller a command talks to.
#[derive(Debug, Args)]
pub struct ControllerArg {
    /// The controller: ur://HOST (UR's standard ports) or ur://HOST?dashboard=P&primary=P&secondary=P&rtde=P.
    #[arg(long = "controller", value_name = "ADDR", env = "TWINPLAN_CONTROLLER")]
    pub address: String,
}

#[derive(Debug, Args)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub controller: ControllerArg,
    /// The data folder; the outbox is its `outbox/` folder.
    #[arg(long, env = "TWINPLAN_DATA")]
    pub data: PathBuf,
    /// iceoryx2's root folder (default: iceoryx2's own, /tmp/iceoryx2/).
    #[arg(long, env = "TWINPLAN_IPC_ROOT")]
    pub ipc_root: Option<String>,
}

#[derive(Debug, Args)]
pub struct ExecSkillArgs {
    #[command(flatten)]
    pub controller: ControllerArg,
    /// The skill, named by its part.
    #[arg(long)]
    pub skill: String,
    /// Move home first, as an episode's first skill starts.
    #[arg(long)]
    pub home: bool,
}

#[derive(Debug, Args)]
pub struct TeachArgs {
    #[command(flatten)]
    pub controller: ControllerArg,
    /// The part whose skill is demonstrated.
    #[arg(long)]
    pub part: String,
    /// Tool speed (m/s) of every move after the first waypoint (default: the cell's robot.transit_speed).
    #[arg(long, value_name = "V")]
    pub speed: Option<f64>,
    /// Tool acceleration (m/s²) of every move after the first waypoint (default: robot.transit_acceleration).
    #[arg(long, value_name = "A")]
    pub acceleration: Option<f64>,
}

#[derive(Debug, Args)]
pub struct SimArgs {
    /// This simulator's instance number; each serves `twinplan/<cell>/twin/<instance>/eval`.
    #[arg(long, default_value_t = 0, env = "TWINPLAN_SIM_INSTANCE")]
    pub instance: u32,
    /// iceoryx2's root folder (default: iceoryx2's own, /tmp/iceoryx2/).
    #[arg(long, env = "TWINPLAN_IPC_ROOT")]
    pub ipc_root: Option<String>,
}

#[derive(Debug, Args)]
pub struct PlannerArgs {
    /// The data folder: journal and snapshots. A planner started again on the same folder carries on.
    #[arg(long, env = "TWINPLAN_DATA")]
    pub data: PathBuf,
    /// The seed of every random choice (a snapshot's own generator state wins over it on restart).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Phase 1 stops after this many twin episodes even if it has not settled.
    #[arg(long, default_value_t = 20_000)]
    pub phase1_episodes: u64,
    /// How long to wait for a simulator's answer before asking again elsewhere, in milliseconds.
    #[arg(long, default_value_t = 2000)]
    pub eval_timeout_ms: u64,
    /// A snapshot every this many twin episodes.
    #[arg(long, default_value_t = 25)]
    pub snapshot_every: u64,
    /// iceoryx2's root folder (default: iceoryx2's own, /tmp/iceoryx2/).
    #[arg(long, env = "TWINPLAN_IPC_ROOT")]
    pub ipc_root: Option<String>,
    /// Physical episodes on the robot, through the bridge (0: phase 1 alone, until it settles).
    #[arg(long, default_value_t = 0, env = "TWINPLAN_EPISODES")]
    pub episodes: u64,
    /// The learning strategy: `model` (the twin's map, a timing model with the twin's estimate as prior,
    /// exploration by the knowledge gradient) or `paper` (the paper's Q-learning).
    #[arg(long, value_enum, default_value_t = StrategyName::Model, env = "TWINPLAN_STRATEGY")]
    pub strategy: StrategyName,
    /// How long one skill may go unanswered by the bridge before the planner asks it what it holds, in seconds.
    #[arg(long, default_value_t = 300.0)]
    pub exec_timeout_s: f64,
    /// Who says the cell is ready for the next assembly: `operator` (`twinplan reset-done`) or `auto` (the
    /// simulated robot's products are virtual).
    #[arg(long, value_enum, default_value_t = Reset::Operator)]
    pub reset: Reset,
}

#[derive(Debug, Args)]
pub struct GenCellArgs {
    /// The kind of cell: `pegboard` (a plate, pegs and a cover), `structured` (independent groups of stacks,
    /// pins with caps, covers on posts and finger traps), `bridged` (one row of posts bridged by beams with
    /// stacks on them, every part in one interaction group), `capped` (the same row with caps over the beams'
    /// ends on the inner posts, trapping the fingers that place the stacks), `housed` (a row of walls roofed in
    /// pairs, each roof closing over a stack between its walls) or `grid` (posts on a grid, beams along its lines,
    /// ties across from a beam to the next line's, stacks on the ties).
    #[arg(value_enum)]
    pub kind: GeneratedCell,
    /// How many pegs (pegboard only).
    #[arg(long)]
    pub pegs: Option<usize>,
    /// How many parts: 1 to 48 (structured), 12 to 128 (bridged, capped, housed, grid).
    #[arg(long)]
    pub parts: Option<usize>,
    /// How many rows (grids, for `grid`), each one group of at least 12 parts, one behind the other (the coupled
    /// kinds; default: one for up to 48 parts, else as many as keep each within 48; 32 for housed).
    #[arg(long)]
    pub rows: Option<usize>,
    /// The seed that chooses the structures and their places (structured and the coupled kinds; the same seed
    /// writes the same text).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The folder to write `cell.toml` into.
    #[arg(long)]
    pub out: PathBuf,
}

/// What `run --robot` drives: the controller simulator that `run` starts, or a controller at its address
/// (docs/controller.md). Parsed by clap, so a bad address is an argument error that says what was expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Robot {
    Sim,
    Controller(ControllerAddress),
}

impl FromStr for Robot {
    type Err = RobotError;

    fn from_str(text: &str) -> Result<Robot, RobotError> {
        if text == "sim" { Ok(Robot::Sim) } else { text.parse().map(Robot::Controller).map_err(RobotError) }
    }
}

/// `--robot` the command line renders it: `sim`, or the address as `--controller` takes it.
impl fmt::Display for Robot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Robot::Sim => f.write_str("sim"),
            Robot::Controller(address) => address.fmt(f),
        }
    }
}

/// A `--robot` that is neither `sim` nor a controller address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotError(AddressError);

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "expected `sim` or a controller address ur://HOST[?dashboard=P&primary=P&secondary=P&rtde=P]: {}",
            self.0
        )
    }
}

impl std::error::Error for RobotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// When the simulated controller raises a part's `present_input`, counted from the move home that starts each
/// assembly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ArrivalsName {
    /// At the cell's `available_at`.
    Fixed,
    /// At `available_at`, each part of each assembly late with --late-probability by an exponential delay of mean
    /// --late-mean seconds, drawn from --arrival-seed.
    Random,
}

/// A learning strategy as the command line names it; the learning's own is `planner::Strategy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StrategyName {
    Model,
    Paper,
}

impl From<StrategyName> for planner::Strategy {
    fn from(name: StrategyName) -> planner::Strategy {
        match name {
            StrategyName::Model => planner::Strategy::Model,
            StrategyName::Paper => planner::Strategy::Paper,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Reset {
    Operator,
    Auto,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GeneratedCell {
    Pegboard,
    Structured,
    Bridged,
    Capped,
    Housed,
    Grid,
}

#[derive(Debug, Args)]
pub struct FeasibilityArgs {
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also list every evaluated key (a skill and the state masked by its interaction set) with its outcome and
    /// evidence.
    #[arg(long)]
    pub list: bool,
    /// Also list every transit a learning agent can ask (into each feasible skill, from home or from each skill
    /// that led into the state) by key, with its outcome and evidence, and every transit's interaction set: with
    /// --list, a twin's every answer.
    #[arg(long)]
    pub list_transits: bool,
    /// The most reachable states one group of interacting parts may have for its states to be walked and counted
    /// exactly (16 bytes a state while it is counted); a larger group's figures become bounds.
    #[arg(long, default_value_t = twin_sim::key_map::STATES_PER_GROUP, value_name = "N")]
    pub max_states: usize,
    /// The most states of one group kept to check the transits on its complete paths (the check goes through the
    /// group's states once for each pair of its skills); a larger group is counted exactly, its transits unchecked.
    #[arg(long, default_value_t = twin_sim::key_map::STATES_KEPT_FOR_TRANSITS, value_name = "N")]
    pub kept_states: usize,
}

#[derive(Debug, Args)]
pub struct OptimumArgs {
    /// A data folder of `twinplan run --data` or `twinplan planner --data`: plan with its measured times (the
    /// learner's estimate from them) instead of the twin's nominal estimate alone.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Seconds the search may take before it answers with its best plan and the gap it has proven.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub time_limit: f64,
    /// Megabytes the search may hold before it answers with its best plan and the gap it has proven.
    #[arg(long, default_value_t = 1024, value_name = "MB")]
    pub memory_limit: usize,
    /// Stop once the plan is proven within this many percent of the optimum (0: prove the optimum itself).
    #[arg(long, default_value_t = 0.0, value_name = "PCT")]
    pub gap: f64,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The assembled parts, comma-separated part names (empty: nothing assembled).
    #[arg(long, value_name = "PARTS", conflicts_with = "sequence")]
    pub assembled: Option<String>,
    /// The skill to evaluate (named by its part).
    #[arg(long, value_name = "SKILL", required_unless_present = "sequence")]
    pub skill: Option<String>,
    /// Evaluate the transit from the end of this skill to the start of --skill instead of the skill itself.
    #[arg(long, value_name = "SKILL", requires = "skill", conflicts_with = "sequence")]
    pub from: Option<String>,
    /// A sequence from the empty state: `demonstrated`, or comma-separated skills.
    #[arg(long, value_name = "ORDER", conflicts_with = "skill")]
    pub sequence: Option<String>,
}

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Seeded runs per variant.
    #[arg(long, default_value_t = 30)]
    pub runs: usize,
    /// The experiment's seed: run i learns with a seed derived from it, and the simulated controller's hidden
    /// timing parameters are drawn from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only this strategy (default: every strategy): `paper` (the paper's Q-learning) or `model` (the twin's
    /// complete map, a timing model with the twin's estimate as prior, exploration by the knowledge gradient, a
    /// stopping rule).
    #[arg(long, value_enum)]
    pub strategy: Option<StrategyName>,
    /// Only these variants (repeatable; default: pretrained_parallel, pretrained_sequential, no_pretraining).
    #[arg(long, value_name = "NAME")]
    pub variant: Vec<String>,
    /// Physical episodes per run.
    #[arg(long, default_value_t = 3000)]
    pub episodes: usize,
    /// The folder for summary.json, runs.json and runs/*.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Worker threads for the runs (default: the machine's cores); the result does not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Phase 1's learning rate α (Table 2: 1.0).
    #[arg(long)]
    pub phase1_alpha: Option<f64>,
    /// Phase 1's discount γ (Table 2: 1.0).
    #[arg(long)]
    pub phase1_gamma: Option<f64>,
    /// Phase 1's exploration ε (Table 2: 0.0).
    #[arg(long)]
    pub phase1_epsilon: Option<f64>,
    /// How phase 1 reads a failed skill: the episode ends there (terminal), or goes on (continue).
    #[arg(long, value_enum, default_value_t = Phase1Reading::Terminal)]
    pub phase1_reading: Phase1Reading,
    /// Phase 1 gives up after this many twin episodes without its goal.
    #[arg(long, default_value_t = 20_000)]
    pub phase1_max_episodes: usize,
    /// Phase 2's learning rate α (Table 2: 0.88).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Phase 2's discount γ (Table 2: 0.68).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Phase 2's exploration ε (Table 2: 0.01).
    #[arg(long)]
    pub epsilon: Option<f64>,
    /// The weight w of a mistake (default: twice a bound of any complete assembly's time, so that a mistake
    /// costs more than any assembly).
    #[arg(long)]
    pub mistake_weight: Option<f64>,
    /// Twin episodes per physical episode in phase 2b.
    #[arg(long, default_value_t = 4)]
    pub twin_episodes: usize,
    /// The simulated controller's relative timing noise σ.
    #[arg(long, default_value_t = 0.02)]
    pub noise: f64,
    /// Model strategy: optimism, the standard deviations below the mean of an exploring episode's costs.
    #[arg(long, value_name = "BETA", default_value_t = planner::ModelParams::default().beta)]
    pub model_beta: f64,
    /// Model strategy: stop exploring once the posterior probability that the greedy plan is within 0.5 % of the
    /// best reaches this.
    #[arg(long, value_name = "P", default_value_t = planner::ModelParams::default().confidence)]
    pub model_confidence: f64,
    /// Model strategy: the stopping rule's tolerance, relative (0.005: within 0.5 % of the best).
    #[arg(long, value_name = "T", default_value_t = planner::ModelParams::default().tolerance)]
    pub model_tolerance: f64,
    /// Model strategy: how an exploring episode chooses its plan, by the knowledge gradient (the plan whose
    /// measurement is expected to improve the chosen plan the most) or by optimism (least mean - beta sd).
    #[arg(long, value_enum, default_value_t = ExploreMode::KnowledgeGradient)]
    pub model_explore: ExploreMode,
    /// Model strategy: after the stopping rule fires, follow the greedy plan (exploit) or keep exploring.
    #[arg(long, value_enum, default_value_t = AfterStopMode::Exploit)]
    pub after_stop: AfterStopMode,
    /// Also draw the paper's figures (Fig. 5, 7, 9, 10, each with every strategy run) as SVG in DIR/figures/.
    #[arg(long)]
    pub figures: bool,
    /// The hyper-parameter search of the paper's section 4.6 instead of one experiment: every combination of
    /// phase 2's α, γ and ε given as `alpha=A,B;gamma=G,H;epsilon=E,F` (a name left out keeps its value from
    /// --alpha/--gamma/--epsilon or Table 2), over the simulated robot, each with --runs runs of --episodes
    /// physical episodes of the paper's strategy (variant pretrained_parallel unless --variant is given), ranked
    /// by median convergence into DIR/sweep.json. Without a value: a default grid of 36 combinations.
    #[arg(long, value_name = "GRID", num_args = 0..=1, default_missing_value = "default")]
    pub sweep: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExploreMode {
    KnowledgeGradient,
    Optimism,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AfterStopMode {
    Exploit,
    Explore,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Phase1Reading {
    Terminal,
    Continue,
}

#[derive(Debug, Args)]
pub struct ControllerSimArgs {
    /// Where to listen: HOST binds UR's standard ports (29999, 30001, 30002, 30004), HOST:0 free ones; a ur://
    /// address names each port (0: a free one). The first line on stdout is the address to connect to.
    #[arg(long, value_name = "HOST[:0]")]
    pub listen: String,
    /// How many times faster than real time the controller clock runs.
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// The controller's seed: its hidden timing parameters, its timing noise, where faults strike.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The relative standard deviation of skill execution times.
    #[arg(long, default_value_t = 0.02)]
    pub noise: f64,
    /// Inject a fault (repeatable).
    ///
    /// Program faults strike the first program that matches skill=K (named skill_K...) or program=N (the N-th
    /// received, from 0), in its segment=S-th movel (from 0, the transit; default 0), at=F of the way through it
    /// (default: drawn from --seed), once unless `repeat` is given: protective-stop@skill=3,segment=2 (the program
    /// pauses, unlock after 5 s from the Dashboard), estop@skill=1, drop@skill=2 (every connection is closed),
    /// runtime-exception@skill=0, never-ends@skill=4. Controller: local-mode (programs refused). Streams, on the
    /// N-th package (from 1) of the conn=C-th connection (default 1): malformed-rtde@n=5, truncated-rtde@n=5,
    /// malformed-primary@n=3, truncated-primary@n=3.
    #[arg(long, value_name = "FAULT")]
    pub fault: Vec<String>,
    /// Write the run log: one JSON line per program (program, name, skill, start, end, outcome), controller time.
    #[arg(long, value_name = "PATH")]
    pub log: Option<PathBuf>,
    /// Seed the timing noise on its own (default: derived from --seed). `twinplan run` sets it so that the
    /// simulator's robot is the one of `experiment`'s run 0.
    #[arg(long)]
    pub noise_seed: Option<u64>,
    /// When a part's presence input (`present_input`) rises: `fixed` (the cell's available_at after each move home)
    /// or `random` (that, each part of each assembly late with --late-probability by an exponential delay of mean
    /// --late-mean seconds, drawn from --arrival-seed).
    #[arg(long, value_enum, default_value_t = ArrivalsName::Fixed)]
    pub arrivals: ArrivalsName,
    /// The seed of `--arrivals random`.
    #[arg(long, default_value_t = 1)]
    pub arrival_seed: u64,
    /// With `--arrivals random`: the probability that a part is late in an assembly.
    #[arg(long, default_value_t = 0.3)]
    pub late_probability: f64,
    /// With `--arrivals random`: a late part's mean delay, seconds (exponentially distributed).
    #[arg(long, default_value_t = 30.0)]
    pub late_mean: f64,
    /// iceoryx2's root folder of the process set: the simulator holds a node under --ipc-prefix there, so that
    /// `twinplan status` lists it with its pid.
    #[arg(long, env = "TWINPLAN_IPC_ROOT")]
    pub ipc_root: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_args(line: &[&str]) -> Result<RunArgs, clap::Error> {
        let cli = Cli::try_parse_from(["twinplan", "run"].iter().chain(line))?;
        match cli.command {
            Command::Run(args) => Ok(args),
            other => panic!("run parsed as {other:?}"),
        }
    }

    #[test]
    fn robot_is_sim_by_default_or_a_controller_address_and_anything_else_is_an_argument_error() {
        assert_eq!(run_args(&[]).map(|a| a.robot).ok(), Some(Robot::Sim));
        assert_eq!(run_args(&["--robot", "sim"]).map(|a| a.robot).ok(), Some(Robot::Sim));
        let standard = run_args(&["--robot", "ur://192.0.2.10"]).map(|a| a.robot).ok();
        assert_eq!(standard, Some(Robot::Controller(ControllerAddress::standard("192.0.2.10"))));
        let named = "ur://127.0.0.1?dashboard=4000&primary=4001&secondary=4002&rtde=4004";
        let parsed = run_args(&["--robot", named]).map(|a| a.robot).ok();
        assert_eq!(parsed.as_ref().map(ToString::to_string).as_deref(), Some(named), "rendered as it was given");
        for bad in ["simulator", "192.0.2.10", "ur://", "ur://x?rtde=70000"] {
            let Err(e) = run_args(&["--robot", bad]) else { panic!("--robot {bad} parsed") };
            assert_eq!(e.kind(), clap::error::ErrorKind::ValueValidation, "--robot {bad}");
            let text = e.to_string();
            assert!(text.contains("--robot") && text.contains("expected `sim` or a controller address"), "{text}");
        }
    }

    #[test]
    fn every_subcommand_is_listed_in_exactly_one_group() {
        let command = command();
        for sub in command.get_subcommands().map(|c| c.get_name()).filter(|n| *n != "help") {
            let groups = GROUPS.iter().filter(|(_, names)| names.contains(&sub)).count();
            assert_eq!(groups, 1, "{sub} is in {groups} groups of the help");
        }
        for (_, names) in GROUPS {
            for name in names {
                assert!(command.find_subcommand(name).is_some(), "the help lists {name}, which is no subcommand");
            }
        }
    }

    /// docs/commands.md's sections: each `### ` heading with the text under it (and its group's introduction).
    fn documented_sections() -> Vec<(String, String)> {
        let page = include_str!("../../docs/commands.md");
        let mut sections: Vec<(String, String)> = Vec::new();
        // What a `## ` group says before its first command holds for each of them (the operator's --ipc-root).
        let mut intro = String::new();
        for line in page.lines() {
            if let Some(heading) = line.strip_prefix("### ") {
                if let Some((h, text)) = sections.last()
                    && h.starts_with("## ")
                {
                    intro = text.clone();
                }
                sections.push((heading.to_string(), intro.clone()));
            } else if line.starts_with("## ") {
                intro.clear();
                sections.push((line.to_string(), String::new()));
            } else if let Some((_, text)) = sections.last_mut() {
                *text += line;
                *text += "\n";
            }
        }
        sections
    }

    /// Every long option of `command` and its subcommands, as `(subcommand path, --option)`.
    fn options_of(command: &clap::Command, path: &str, out: &mut Vec<(String, String)>) {
        for arg in command.get_arguments().filter(|a| !a.is_global_set()) {
            if let Some(long) = arg.get_long().filter(|l| !["help", "version"].contains(l)) {
                out.push((path.to_string(), format!("--{long}")));
            }
        }
        for sub in command.get_subcommands().filter(|s| s.get_name() != "help") {
            out.push((path.to_string(), sub.get_name().to_string()));
            options_of(sub, &format!("{path} {}", sub.get_name()), out);
        }
    }

    #[test]
    fn every_subcommand_and_option_is_in_docs_commands_md() {
        let sections = documented_sections();
        let mut command = command();
        command.build();
        let mut missing = Vec::new();
        for (name, global) in command.get_arguments().filter_map(|a| a.get_long().map(|l| (l, a.is_global_set()))) {
            let options = &sections.iter().find(|(h, _)| h.starts_with("## Options every command takes")).unwrap().1;
            if global && !options.contains(&format!("`--{name}")) {
                missing.push(format!("global option --{name}"));
            }
        }
        for sub in command.get_subcommands().filter(|s| s.get_name() != "help") {
            let top = format!("twinplan {}", sub.get_name());
            // A subcommand's sections: those whose heading names it.
            let text: String = sections
                .iter()
                .filter(|(heading, _)| heading.contains(&format!("`{top}")) || heading.contains(&format!("{top} ")))
                .map(|(heading, text)| format!("{heading}\n{text}"))
                .collect();
            if text.is_empty() {
                missing.push(format!("{top}: no section"));
                continue;
            }
            let mut options = Vec::new();
            options_of(sub, &top, &mut options);
            for (path, option) in options {
                if !text.contains(&option) {
                    missing.push(format!("{path}: {option}"));
                }
            }
        }
        assert!(missing.is_empty(), "docs/commands.md lacks:\n{}", missing.join("\n"));
    }
}
