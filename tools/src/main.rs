//! `twinplan`: one binary for every role and every operator command.
//!
//! This file only parses arguments, sets up logging (and the daemon roles' umask) and turns results into the exit
//! codes of docs/codes.md; each command's logic lives in its crate, and `commands/` holds the thin glue that calls it
//! and prints.

mod cli;
mod commands;
mod exit;
mod logging;
mod manuals;
mod output;
mod progress;
mod roles;
mod supervisor;

use std::process::ExitCode;

use clap::FromArgMatches;

use cli::{Cli, Command};
use exit::Failure;

fn main() -> ExitCode {
    exit::quiet_on_broken_pipe();
    let cli = match cli::command().try_get_matches().and_then(|m| Cli::from_arg_matches(&m)) {
        Ok(cli) => cli,
        Err(e) => return exit::argument_error(e),
    };
    match logging::filter(cli.global.verbose, cli.global.quiet) {
        Ok(filter) => logging::init(filter),
        Err(why) => return Failure::BadInput(anyhow::anyhow!(why)).report(&cli.global),
    }
    if matches!(cli.command, Command::Planner(_) | Command::Bridge(_) | Command::Sim(_) | Command::Run(_)) {
        private_files();
    }
    let result = match &cli.command {
        Command::Check => commands::check::run(&cli.global),
        Command::Eval(args) => commands::eval::run(&cli.global, args),
        Command::Feasibility(args) => commands::feasibility::run(&cli.global, args),
        Command::Optimum(args) => commands::optimum::run(&cli.global, args),
        Command::GenCell(args) => commands::gen_cell::run(&cli.global, args),
        Command::Sim(args) => commands::sim::run(&cli.global, args),
        Command::Planner(args) => commands::planner::run(&cli.global, args),
        Command::Experiment(args) => commands::experiment::run(&cli.global, args),
        Command::ControllerSim(args) => commands::controller_sim::run(&cli.global, args),
        Command::Install(args) => commands::install::run(&cli.global, args),
        Command::Uninstall(args) => commands::install::uninstall(&cli.global, args),
        Command::Flag(args) => commands::operator::flag(&cli.global, args),
        Command::Supply(args) => commands::operator::supply(&cli.global, args),
        Command::Ack(args) => commands::operator::ack(&cli.global, args),
        Command::ResetDone(args) => commands::operator::reset_done(&cli.global, args),
        Command::Status(args) => commands::operator::status(&cli.global, args),
        Command::Plan(args) => commands::operator::plan(&cli.global, args),
        Command::Doctor(args) => commands::operator::doctor(&cli.global, args),
        Command::Run(args) => commands::run::run(&cli.global, args),
        Command::Bridge(args) => commands::bridge::run(&cli.global, args),
        Command::ExecSkill(args) => commands::exec_skill::run(&cli.global, args),
        Command::Teach(args) => commands::teach::run(&cli.global, args),
        Command::Report(args) => commands::report::run(&cli.global, args),
        Command::Journal(args) => commands::journal::run(&cli.global, args),
        Command::Completions(args) => commands::completions::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => failure.report(&cli.global),
    }
}

// `Failure` is the binary's error type; commands return it so the exit code is decided in one place.
type Outcome = Result<(), Failure>;

/// The daemon roles and `run` keep what was learned (journal, outbox, snapshot, logs) readable by their own user
/// only, however they are started: by the units (whose `UMask=0077` says the same), by `run`, or by hand. Every
/// folder they create is 0700 and every file 0600; the children `run` starts inherit the mask.
fn private_files() {
    rustix::process::umask(rustix::fs::Mode::from_raw_mode(0o077));
}
