//! Shell completions and man pages, generated from the clap definitions in `cli.rs`, so that they can never
//! disagree with the command line: `twinplan completions SHELL` prints one, `twinplan install` stages them all.

use clap::CommandFactory;
use clap_complete::Shell;

use crate::cli::Cli;

/// The shells a completion is installed for, with where a distribution's packages put it.
pub const SHELLS: [(Shell, &str); 3] = [
    (Shell::Bash, "usr/share/bash-completion/completions/twinplan"),
    (Shell::Zsh, "usr/share/zsh/vendor-completions/_twinplan"),
    (Shell::Fish, "usr/share/fish/vendor_completions.d/twinplan.fish"),
];

/// The completion script for `shell`.
pub fn completion(shell: Shell) -> Vec<u8> {
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "twinplan", &mut out);
    out
}

/// Every man page: `twinplan.1` and one `twinplan-SUBCOMMAND.1` per subcommand (nested ones joined by `-`), as
/// (file name, roff).
pub fn man_pages() -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let mut command = Cli::command();
    command.build();
    let mut pages = Vec::new();
    page(&command, "twinplan", &mut pages)?;
    Ok(pages)
}

fn page(command: &clap::Command, name: &str, pages: &mut Vec<(String, Vec<u8>)>) -> std::io::Result<()> {
    let mut out = Vec::new();
    clap_mangen::Man::new(command.clone().name(name.to_string())).render(&mut out)?;
    pages.push((format!("{name}.1"), out));
    for sub in command.get_subcommands().filter(|s| s.get_name() != "help") {
        page(sub, &format!("{name}-{}", sub.get_name()), pages)?;
    }
    Ok(())
}
