//! The command line of CONTRACT.md, as clap definitions.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Debug, Parser)]
#[command(name = "twinplan", version, about = "Finds a robot cell's fastest collision-free assembly order")]
pub struct Cli {
    #[command(flatten)]
    pub global: Global,
    #[command(subcommand)]
    pub command: Command,
}

/// Options every subcommand takes.
#[derive(Debug, Args)]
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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a cell file and summarise it.
    Check,
    /// Evaluate one skill, one transit, or a whole sequence in the digital twin.
    Eval(EvalArgs),
    /// Map every state reachable from the empty assembly, evaluating each skill there once.
    Feasibility(FeasibilityArgs),
    /// Generate a cell of a chosen size, for measuring growth.
    GenCell(GenCellArgs),
}

#[derive(Debug, Args)]
pub struct GenCellArgs {
    /// The kind of cell; only `pegboard` exists.
    #[arg(value_enum)]
    pub kind: GeneratedCell,
    /// How many pegs.
    #[arg(long)]
    pub pegs: usize,
    /// The folder to write `cell.toml` into.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GeneratedCell {
    Pegboard,
}

#[derive(Debug, Args)]
pub struct FeasibilityArgs {
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also list every evaluated pair with its outcome and evidence.
    #[arg(long)]
    pub list: bool,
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
