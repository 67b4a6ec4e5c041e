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
    out.extend(exit_status_section());
    out.extend(environment_section(command));
    out.extend(files_section());
    pages.push((format!("{name}.1"), out));
    for sub in command.get_subcommands().filter(|s| s.get_name() != "help") {
        page(sub, &format!("{name}-{}", sub.get_name()), pages)?;
    }
    Ok(())
}

/// Text for a roff paragraph: backslashes doubled, and a line that would start with a control character guarded.
fn roff_text(text: &str) -> String {
    let escaped = text.replace('\\', "\\e").replace('-', "\\-");
    match escaped.chars().next() {
        Some('.' | '\'') => format!("\\&{escaped}"),
        _ => escaped,
    }
}

fn section(title: &str, entries: &[(String, String)]) -> Vec<u8> {
    let mut out = format!(".SH \"{title}\"\n");
    for (tag, text) in entries {
        out += &format!(".TP\n\\fB{}\\fR\n{}\n", roff_text(tag), roff_text(text));
    }
    out.into_bytes()
}

/// The exit statuses of docs/codes.md, the same for every command.
fn exit_status_section() -> Vec<u8> {
    let entries = [
        ("0", "done"),
        (
            "1",
            "the operation ran and failed: a skill or sequence failed, a check or the journal's verdict found a fault",
        ),
        ("2", "bad input: arguments, the cell file (each finding names file, line and field), the environment"),
        ("3", "a needed peer is not there: the planner, the bridge, a controller, a simulator"),
        ("4", "refused, with the reason: an operator command the planner will not take, a second bridge or planner"),
        ("70", "a bug in twinplan: please report it with the command that caused it"),
    ];
    section("EXIT STATUS", &entries.map(|(a, b)| (a.to_string(), b.to_string())))
}

/// Every variable this command (or one of its options) reads, from the clap definitions, and the log filter.
fn environment_section(command: &clap::Command) -> Vec<u8> {
    let mut entries: Vec<(String, String)> = command
        .get_arguments()
        .filter_map(|arg| {
            let env = arg.get_env()?.to_string_lossy().into_owned();
            let long = arg.get_long().map_or(String::new(), |l| format!("--{l}"));
            let help = arg.get_help().map_or(String::new(), |h| h.to_string());
            Some((env, format!("the default of {long}: {help}")))
        })
        .collect();
    entries.push((
        "TWINPLAN_LOG".into(),
        "the log filter, as tracing's EnvFilter reads it (twinplan=debug, warn, ...); -v and -q override it".into(),
    ));
    entries.sort();
    entries.dedup_by(|a, b| a.0 == b.0);
    section("ENVIRONMENT", &entries)
}

/// The files of an installed cell PC and of a data folder (docs/data-folder.md).
fn files_section() -> Vec<u8> {
    let entries = [
        ("/etc/twinplan/twinplan.env", "the configuration every systemd unit reads (KEY=VALUE lines)"),
        ("/etc/twinplan/cell.toml", "the cell file the installed units load"),
        ("/var/lib/twinplan", "the data folder under systemd: journal.tpj, phase2.jsonl, outbox/, the locks"),
        ("/run/twinplan/iceoryx2/", "iceoryx2's root folder of the installed process set (TWINPLAN_IPC_ROOT)"),
        (
            "DIR/journal.tpj",
            "everything a planner learned, checksummed and fsynced; read by twinplan journal and report",
        ),
        ("DIR/phase2.jsonl", "one JSON line per physical episode"),
        ("DIR/logs/ROLE.log", "with twinplan run, each child's log"),
    ];
    section("FILES", &entries.map(|(a, b)| (a.to_string(), b.to_string())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_man_page_has_exit_status_environment_and_files() {
        let pages = man_pages().unwrap();
        assert!(pages.len() > 20, "a page per subcommand");
        for (name, roff) in &pages {
            let text = String::from_utf8(roff.clone()).unwrap();
            for title in ["EXIT STATUS", "ENVIRONMENT", "FILES"] {
                assert!(text.contains(&format!(".SH \"{title}\"")), "{name} lacks {title}");
            }
            assert!(text.contains("TWINPLAN_LOG"), "{name}");
        }
        let status = pages.iter().find(|(n, _)| n == "twinplan-status.1").unwrap();
        let status = String::from_utf8(status.1.clone()).unwrap();
        assert!(status.contains("TWINPLAN_IPC_ROOT") && status.contains("TWINPLAN_IPC_PREFIX"), "{status}");
    }
}
