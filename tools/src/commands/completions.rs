//! `twinplan completions SHELL`: the completion script on stdout, for a user's own install
//! (`twinplan completions bash > ~/.local/share/bash-completion/completions/twinplan`).

use std::io::Write;

use anyhow::anyhow;

use crate::Outcome;
use crate::cli::CompletionsArgs;
use crate::exit::Failure;

pub fn run(args: &CompletionsArgs) -> Outcome {
    std::io::stdout()
        .write_all(&crate::manuals::completion(args.shell))
        .map_err(|e| Failure::Failed(anyhow!("cannot write the completion script: {e}")))
}
