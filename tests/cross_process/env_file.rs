//! The shipped configuration works both ways it is read: systemd's `EnvironmentFile=` and
//! the README's operator command `sudo -u twinplan env $(cat /etc/twinplan/twinplan.env) twinplan status`, which
//! splits the file into words (a comment line there became the command `#`, exit 127). And the controller's
//! address comes from the file too, so `doctor` and `exec-skill` need no retyping.

use std::path::Path;
use std::process::Command;

use crate::TWINPLAN;

/// The README's operator command, as written there (joined where the text wraps).
fn readme_command() -> String {
    let readme = std::fs::read_to_string(twinplan_tests::workspace().join("README.md")).expect("the README");
    let start = readme.find("`sudo -u twinplan env $(cat").expect("the README shows the operator command") + 1;
    let end = start + readme[start..].find('`').expect("the command ends");
    readme[start..end].split_whitespace().collect::<Vec<_>>().join(" ")
}

#[test]
fn the_readmes_operator_command_reads_the_shipped_env_file() {
    let dir = tempfile::tempdir().expect("a folder");
    let root = dir.path().join("root");
    let staged = twinplan_tests::run(TWINPLAN, &["install", "--root", &root.display().to_string()]);
    assert_eq!(staged.code, Some(0), "{}", staged.stderr);
    let env_file = root.join("etc/twinplan/twinplan.env");
    let text = std::fs::read_to_string(&env_file).expect("the staged env file");
    for (i, line) in text.lines().enumerate() {
        let (key, value) = line.split_once('=').unwrap_or_else(|| panic!("line {}: KEY=VALUE: {line:?}", i + 1));
        assert!(key.starts_with("TWINPLAN_") && !value.contains(char::is_whitespace), "line {}: {line:?}", i + 1);
    }
    // The staged set lives under `root`: its cell there too.
    let etc = root.join("etc/twinplan/");
    std::fs::write(&env_file, text.replace("/etc/twinplan/", &etc.display().to_string())).expect("rewrite");

    // The command as the README writes it, run by this user (sudo is the only part a test cannot take), with the
    // staged file and the binary under test as `twinplan`.
    let command = readme_command();
    let command = command.strip_prefix("sudo -u twinplan ").expect("the command runs as the set's user");
    assert_eq!(command, "env $(cat /etc/twinplan/twinplan.env) twinplan status");
    let command = command.replace("/etc/twinplan/twinplan.env", &env_file.display().to_string());
    let bin = Path::new(TWINPLAN).parent().expect("the binary's folder");
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let out = Command::new("sh").arg("-c").arg(&command).env("PATH", path).output().expect("sh runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Nothing of the set runs here: the command itself runs, reads the file's prefix, and says so (exit 3).
    assert_eq!(out.status.code(), Some(3), "{command}: {:?}\n{stderr}", out.status);
    assert!(stderr.contains("nothing runs under prefix \"twinplan_\""), "the file's prefix is used:\n{stderr}");
}

#[test]
fn the_controller_address_comes_from_the_environment() {
    // A closed port on this machine: refused at once, whichever command asks.
    let address = "ur://127.0.0.1?dashboard=1&primary=1&secondary=1&rtde=1";
    let out = Command::new(TWINPLAN)
        .args(["exec-skill", "--skill", "shaft", "--format", "json"])
        .env("TWINPLAN_CONTROLLER", address)
        .env_remove("TWINPLAN_CELL")
        .output()
        .expect("exec-skill runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "the controller from the environment is not there: {stderr}");
    assert!(stderr.contains("127.0.0.1"), "{stderr}");
    let without = Command::new(TWINPLAN)
        .args(["exec-skill", "--skill", "shaft"])
        .env_remove("TWINPLAN_CONTROLLER")
        .env_remove("TWINPLAN_CELL")
        .output()
        .expect("exec-skill runs");
    assert_eq!(without.status.code(), Some(2), "without either it is bad input");
}
