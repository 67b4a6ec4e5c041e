//! The process set's roles as `twinplan run` starts them: for each child, the options the launcher sets, typed
//! after the role's own clap struct in `cli.rs`, and rendered into the child's argv with the flag names clap gives
//! those fields. So the launcher cannot drift from the command line: a field renamed, removed or retyped in
//! `cli.rs` breaks the build here (each role is built back from its clap struct field by field), and a flag renamed
//! there (`#[arg(long = ...)]`) is followed without a change here. An option a role leaves out is the child's own
//! default or environment, as under systemd.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::anyhow;

use crate::cli::{
    ArrivalsName, BridgeArgs, Command, ControllerSimArgs, Format, Global, PlannerArgs, Reset, SimArgs, StrategyName,
};

/// A value as the command line takes it: one word per occurrence of its flag (none for an absent `Option`, one
/// per element of a repeatable option).
trait Words {
    fn words(&self) -> anyhow::Result<Vec<OsString>>;
}

macro_rules! displayed_words {
    ($($ty:ty),*) => {$(
        impl Words for $ty {
            fn words(&self) -> anyhow::Result<Vec<OsString>> {
                Ok(vec![self.to_string().into()])
            }
        }
    )*};
}

// f64's `Display` writes the shortest text that parses back to the same number.
displayed_words!(String, u32, u64, f64);

impl Words for PathBuf {
    fn words(&self) -> anyhow::Result<Vec<OsString>> {
        Ok(vec![self.clone().into_os_string()])
    }
}

macro_rules! value_enum_words {
    ($($ty:ty),*) => {$(
        impl Words for $ty {
            fn words(&self) -> anyhow::Result<Vec<OsString>> {
                let value = clap::ValueEnum::to_possible_value(self)
                    .ok_or_else(|| anyhow!("{self:?} has no name on the command line"))?;
                Ok(vec![value.get_name().into()])
            }
        }
    )*};
}

value_enum_words!(StrategyName, Reset, Format, ArrivalsName);

impl<T: Words> Words for Option<T> {
    fn words(&self) -> anyhow::Result<Vec<OsString>> {
        self.as_ref().map_or(Ok(Vec::new()), Words::words)
    }
}

impl<T: Words> Words for Vec<T> {
    fn words(&self) -> anyhow::Result<Vec<OsString>> {
        let mut words = Vec::new();
        for value in self {
            words.extend(value.words()?);
        }
        Ok(words)
    }
}

/// Appends `--LONG WORD` for each word of `value`, LONG being the flag clap derived for the field `id`.
fn push(argv: &mut Vec<OsString>, options: &clap::Command, id: &str, value: &impl Words) -> anyhow::Result<()> {
    let long = options
        .get_arguments()
        .find(|arg| arg.get_id() == id)
        .and_then(clap::Arg::get_long)
        .ok_or_else(|| anyhow!("`{}` has no option `--...` for the field {id}", options.get_name()))?;
    for word in value.words()? {
        argv.push(format!("--{long}").into());
        argv.push(word);
    }
    Ok(())
}

/// The options of `Args` as clap knows them (a flattened struct's fields among them).
fn options<A: clap::Args>(name: &'static str) -> clap::Command {
    A::augment_args(clap::Command::new(name))
}

/// A subcommand's name as clap derives it from its variant: `ControllerSim` is `controller-sim`.
fn subcommand_name(variant: &str) -> String {
    let mut name = String::new();
    for (i, c) in variant.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            name.push('-');
        }
        name.extend(c.to_lowercase());
    }
    name
}

/// The clap id of a field: its own name, or a flattened struct's field's.
macro_rules! field_id {
    ($field:ident) => {
        stringify!($field)
    };
    ($field:ident . $inner:ident) => {
        stringify!($inner)
    };
}

/// A set of options, typed after the clap struct `$args`: each field `name: T` (or `name.inner: T` for a
/// flattened struct's field) must be `$args`'s, of type T, or the `From` below does not compile.
macro_rules! options {
    (
        $(#[$doc:meta])*
        $name:ident of $args:ty {
            $($(#[$field_doc:meta])* $field:ident $(. $inner:ident)?: $ty:ty),* $(,)?
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            $($(#[$field_doc])* pub $field: $ty,)*
        }

        impl From<&$args> for $name {
            fn from(args: &$args) -> $name {
                $name { $($field: Clone::clone(&args.$field $(.$inner)?),)* }
            }
        }

        impl $name {
            /// `--FLAG VALUE` for every option set.
            pub fn options(&self) -> anyhow::Result<Vec<OsString>> {
                let options = options::<$args>(stringify!($args));
                let mut argv = Vec::new();
                $(push(&mut argv, &options, field_id!($field $(. $inner)?), &self.$field)?;)*
                Ok(argv)
            }
        }
    };
}

/// A role: its options, and the subcommand `Command::$variant` that takes them.
macro_rules! role {
    (
        $(#[$doc:meta])*
        $name:ident = Command::$variant:ident($args:ty) { $($fields:tt)* }
    ) => {
        options! { $(#[$doc])* $name of $args { $($fields)* } }

        // The subcommand exists and takes these options.
        const _: fn($args) -> Command = Command::$variant;

        impl $name {
            /// The subcommand and its options.
            pub fn argv(&self) -> anyhow::Result<Vec<OsString>> {
                let mut argv = vec![OsString::from(subcommand_name(stringify!($variant)))];
                argv.extend(self.options()?);
                Ok(argv)
            }

            /// The role's options as the command line parsed them, if `command` is this role.
            #[cfg(test)]
            pub fn parsed(command: &Command) -> Option<$name> {
                match command {
                    Command::$variant(args) => Some($name::from(args)),
                    _ => None,
                }
            }
        }
    };
}

options! {
    /// The global options a child gets from the launcher.
    GlobalOptions of Global {
        cell: Option<PathBuf>,
        format: Format,
        ipc_prefix: String,
    }
}

role! {
    /// The simulated controller, listening where the launcher reads its address from the first stdout line.
    ControllerSimRole = Command::ControllerSim(ControllerSimArgs) {
        listen: String,
        time_scale: f64,
        seed: u64,
        noise_seed: Option<u64>,
        log: Option<PathBuf>,
        fault: Vec<String>,
        arrivals: ArrivalsName,
        arrival_seed: u64,
        late_probability: f64,
        late_mean: f64,
    }
}

role! {
    /// The robot bridge, on the simulated controller or a real one.
    BridgeRole = Command::Bridge(BridgeArgs) {
        controller.address: String,
        data: PathBuf,
    }
}

role! {
    /// One twin simulator.
    SimRole = Command::Sim(SimArgs) {
        instance: u32,
    }
}

role! {
    /// The planner.
    PlannerRole = Command::Planner(PlannerArgs) {
        data: PathBuf,
        seed: u64,
        episodes: u64,
        strategy: StrategyName,
        reset: Reset,
    }
}

/// One of the process set's roles.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    ControllerSim(ControllerSimRole),
    Bridge(BridgeRole),
    Sim(SimRole),
    Planner(PlannerRole),
}

/// A child of `twinplan run`: a role with the global options.
#[derive(Debug, Clone, PartialEq)]
pub struct Child {
    pub global: GlobalOptions,
    pub role: Role,
}

impl Child {
    /// The child's argv after the binary's name.
    pub fn argv(&self) -> anyhow::Result<Vec<OsString>> {
        let mut argv = match &self.role {
            Role::ControllerSim(role) => role.argv()?,
            Role::Bridge(role) => role.argv()?,
            Role::Sim(role) => role.argv()?,
            Role::Planner(role) => role.argv()?,
        };
        argv.extend(self.global.options()?);
        Ok(argv)
    }

    /// The child that a parsed command line is, if it is one of the process set's roles.
    #[cfg(test)]
    pub fn parsed(cli: &crate::cli::Cli) -> Option<Child> {
        let command = &cli.command;
        let role = ControllerSimRole::parsed(command)
            .map(Role::ControllerSim)
            .or_else(|| BridgeRole::parsed(command).map(Role::Bridge))
            .or_else(|| SimRole::parsed(command).map(Role::Sim))
            .or_else(|| PlannerRole::parsed(command).map(Role::Planner))?;
        Some(Child { global: GlobalOptions::from(&cli.global), role })
    }
}

/// Parsing as a process would: `Cli::try_parse_from` with the environment given here instead of this process's.
#[cfg(test)]
pub mod parse {
    use std::collections::BTreeMap;
    use std::ffi::OsString;

    use clap::{CommandFactory, FromArgMatches};

    use crate::cli::Cli;

    /// Each option's `env = ...` answered from `environment` alone (a value found there stands in as the
    /// option's default, which is how clap ranks an environment variable: under the command line).
    fn with_environment(command: clap::Command, environment: &BTreeMap<String, String>) -> clap::Command {
        let subcommands: Vec<String> = command.get_subcommands().map(|s| s.get_name().to_string()).collect();
        let mut command = command.mut_args(|arg| {
            let value = arg.get_env().and_then(|name| environment.get(name.to_str()?)).cloned();
            let arg = arg.env(None);
            match value {
                Some(value) => arg.required(false).default_value(value),
                None => arg,
            }
        });
        for name in subcommands {
            command = command.mut_subcommand(name, |s| with_environment(s, environment));
        }
        command
    }

    /// The command line `argv` (the binary's name first), in `environment`.
    pub fn parse<I, T>(argv: I, environment: &BTreeMap<String, String>) -> Result<Cli, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<OsString> + Clone,
    {
        let matches = with_environment(Cli::command(), environment).try_get_matches_from(argv)?;
        Cli::from_arg_matches(&matches)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::path::Path;

    use super::parse::parse;
    use super::*;

    fn deploy() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy")
    }

    /// deploy/twinplan.env as systemd's `EnvironmentFile=` reads it.
    fn environment_file() -> BTreeMap<String, String> {
        let path = deploy().join("twinplan.env");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        text.lines()
            .map(str::trim)
            .filter(|line| !line.is_empty() && !line.starts_with('#'))
            .map(|line| {
                let (key, value) = line.split_once('=').unwrap_or_else(|| panic!("KEY=VALUE: {line:?}"));
                (key.to_string(), value.to_string())
            })
            .collect()
    }

    /// A unit's `ExecStart=` as systemd would run it: `${NAME}` from the environment file, `%i` an instance.
    fn exec_start(unit: &str, environment: &BTreeMap<String, String>) -> Vec<String> {
        let line = unit
            .lines()
            .find_map(|line| line.strip_prefix("ExecStart="))
            .unwrap_or_else(|| panic!("no ExecStart= in\n{unit}"));
        let mut line = line.replace("%i", "3");
        assert!(!line.contains('%'), "a specifier this test does not stand in for: {line}");
        while let Some(start) = line.find("${") {
            let end = start + line[start..].find('}').unwrap_or_else(|| panic!("unclosed ${{ in {line}"));
            let name = &line[start + 2..end];
            let value = environment.get(name).unwrap_or_else(|| panic!("{name} is not in deploy/twinplan.env"));
            line.replace_range(start..=end, value);
        }
        assert!(!line.contains('$') && !line.contains(['"', '\'', '\\']), "a form of ExecStart= not handled: {line}");
        line.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn every_unit_file_starts_its_role_with_a_command_line_the_cli_parses() {
        let environment = environment_file();
        let dir = deploy().join("systemd");
        let mut units: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|entry| entry.map(|e| e.path()).unwrap_or_else(|e| panic!("{}: {e}", dir.display())))
            .filter(|path| path.extension().is_some_and(|e| e == "service"))
            .collect();
        units.sort();
        assert!(units.len() >= 3, "the bridge, planner and sim units: {units:?}");
        for path in units {
            let unit = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let argv = exec_start(&unit, &environment);
            assert!(argv[0].ends_with("/twinplan"), "{}: the binary first: {argv:?}", path.display());
            let cli = parse(&argv, &environment).unwrap_or_else(|e| panic!("{}: {argv:?}:\n{e}", path.display()));
            // twinplan-ROLE.service or twinplan-ROLE@.service runs `twinplan ROLE`.
            let file = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
            let role = file.trim_start_matches("twinplan-").trim_end_matches('@');
            assert_eq!(argv.get(1).map(String::as_str), Some(role), "{}", path.display());
            assert!(Child::parsed(&cli).is_some(), "{}: {argv:?} is no role of the process set", path.display());
        }
    }

    #[test]
    fn a_role_renders_the_flags_clap_derives_for_its_fields_then_the_global_options() {
        let role = Child {
            global: GlobalOptions { cell: Some("cell.toml".into()), format: Format::Json, ipc_prefix: "p_".into() },
            role: Role::Bridge(BridgeRole { controller: "ur://192.0.2.10".into(), data: "/d".into() }),
        };
        let argv: Vec<String> = role.argv().unwrap().into_iter().map(|w| w.into_string().unwrap()).collect();
        assert_eq!(
            argv,
            [
                "bridge",
                "--controller",
                "ur://192.0.2.10",
                "--data",
                "/d",
                "--cell",
                "cell.toml",
                "--format",
                "json",
                "--ipc-prefix",
                "p_"
            ]
        );
        assert_eq!(subcommand_name("ControllerSim"), "controller-sim");
    }
}
