//! The command line of CONTRACT.md, as clap definitions.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Debug, Parser)]
#[command(
    name = "twinplan",
    version,
    about = "Finds a robot cell's fastest collision-free assembly order"
)]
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
    #[arg(
        long,
        global = true,
        env = "TWINPLAN_IPC_PREFIX",
        default_value = "twinplan_"
    )]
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
}
