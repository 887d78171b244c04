//! The flags of `pendulum run`: every flag of `plant-proc` and of `controller-proc run`, read
//! from their clap commands (not from a list), plus the launcher's own.
//!
//! # Routing
//! A flag that only one process has goes to that process; a flag that both have goes to both.
//! A few flags the launcher decides itself, and then passes on: `--out` and `--domain` (one
//! run directory and one domain for the pair; default `runs/<UTC time>-<law>-<pid>` and a
//! random domain), `--cycles` (default: 10 s of periods, at least 10), `--priority` (default
//! 80; 0 asks for no SCHED_FIFO), `--law` (default: `ppid` where its design is stable, else
//! `gpc`, said on stderr), `--progress-s` (default: 5 s for runs longer than 10 s) and the
//! CPUs (`--plant-cpu`, `--controller-cpu`: default 0 and 1; a bare `--cpu` is refused, it
//! would not say which process). `--check` and `--config` are the launcher's: it checks the
//! pair, and it reads the file itself.
//!
//! # Precedence
//! For every flag: the command line, else the config file (a `[plant]`/`[controller]` table
//! for its process, else a top-level key), else the launcher's default above, else the
//! process's own default (shown in `pendulum run --help`).

use std::collections::BTreeMap;
use std::ffi::OsString;

use clap::parser::ValueSource;
use clap::{Arg, ArgAction, ArgMatches, Command};
use runtime::config::{ConfigFile, Entry};

/// One of the two processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Proc {
    /// `plant-proc`.
    Plant,
    /// `controller-proc run`.
    Controller,
}

impl Proc {
    /// Both, plant first.
    pub const BOTH: [Proc; 2] = [Proc::Plant, Proc::Controller];

    /// The table of a config file for this process.
    pub fn section(self) -> &'static str {
        match self {
            Proc::Plant => "plant",
            Proc::Controller => "controller",
        }
    }

    /// The program as a user types it.
    pub fn program(self) -> &'static str {
        match self {
            Proc::Plant => "plant-proc",
            Proc::Controller => "controller-proc run",
        }
    }
}

/// `plant-proc`'s command, as the process parses it ([`runtime::cli::harden`] applied).
pub fn plant_command() -> Command {
    use clap::CommandFactory;
    runtime::cli::harden(plant_proc::app::Cli::command()).bin_name("plant-proc")
}

/// `controller-proc run`'s command, as the process parses it.
pub fn controller_command() -> Command {
    use clap::CommandFactory;
    let root = runtime::cli::harden(controller_proc::cli::Cli::command());
    root.find_subcommand("run")
        .cloned()
        .expect("controller-proc has a run subcommand")
        .bin_name("controller-proc run")
}

/// The process's command.
pub fn command_of(p: Proc) -> Command {
    match p {
        Proc::Plant => plant_command(),
        Proc::Controller => controller_command(),
    }
}

/// Flags of the processes that the launcher does not pass on as given: `--cpu` is refused
/// (use `--plant-cpu`/`--controller-cpu`), `--check` and `--config` are the launcher's own.
pub const NOT_ROUTED: [&str; 5] = ["help", "version", "cpu", "check", "config"];

/// The launcher's own flags (not flags of either process).
pub const OWN: [&str; 8] = [
    "side",
    "no-pin",
    "plant-cpu",
    "controller-cpu",
    "no-record",
    "cyclictest",
    "cyclictest-loops",
    "config",
];

/// Which processes take each routed long flag, and each process's argument for it.
#[derive(Debug, Clone)]
pub struct Routes {
    /// long flag -> (process, its argument), plant first.
    pub by_long: BTreeMap<String, Vec<(Proc, Arg)>>,
}

/// Why two processes' definitions of one long flag cannot be one launcher flag.
fn conflict(a: &Arg, b: &Arg) -> Option<String> {
    let bool_a = runtime::config::is_bool(a);
    let bool_b = runtime::config::is_bool(b);
    if bool_a != bool_b {
        return Some("a boolean flag in one process and a flag with a value in the other".into());
    }
    if a.get_value_parser().type_id() != b.get_value_parser().type_id() {
        return Some("values of different types".into());
    }
    let many = |x: &Arg| matches!(x.get_action(), ArgAction::Append);
    if many(a) != many(b) {
        return Some("repeatable in one process only".into());
    }
    None
}

impl Routes {
    /// Every long flag of both processes but [`NOT_ROUTED`]. Errors name a flag that both
    /// processes have with different meanings (the launcher could not pass one value to
    /// both), or one that clashes with a launcher flag.
    pub fn new() -> Result<Self, String> {
        let mut by_long: BTreeMap<String, Vec<(Proc, Arg)>> = BTreeMap::new();
        for p in Proc::BOTH {
            let cmd = command_of(p);
            for a in cmd.get_arguments() {
                let Some(long) = a.get_long() else {
                    return Err(format!(
                        "{}'s argument {} has no long name: the launcher cannot pass it",
                        p.program(),
                        a.get_id()
                    ));
                };
                if NOT_ROUTED.contains(&long) {
                    continue;
                }
                if OWN.contains(&long) {
                    return Err(format!(
                        "--{long} of {} clashes with the launcher's own --{long}",
                        p.program()
                    ));
                }
                let e = by_long.entry(long.to_string()).or_default();
                if let Some((q, b)) = e.first() {
                    if let Some(why) = conflict(b, a) {
                        return Err(format!(
                            "--{long}: {} and {} define it differently ({why})",
                            q.program(),
                            p.program()
                        ));
                    }
                }
                e.push((p, a.clone()));
            }
        }
        Ok(Self { by_long })
    }

    /// The processes that take `long`.
    pub fn targets(&self, long: &str) -> Vec<Proc> {
        self.by_long
            .get(long)
            .map(|v| v.iter().map(|(p, _)| *p).collect())
            .unwrap_or_default()
    }

    /// `p`'s argument for `long`.
    pub fn arg(&self, long: &str, p: Proc) -> Option<&Arg> {
        self.by_long
            .get(long)?
            .iter()
            .find(|(q, _)| *q == p)
            .map(|(_, a)| a)
    }
}

/// The heading of a routed flag in `pendulum run --help`.
fn heading(targets: &[Proc]) -> &'static str {
    match targets {
        [Proc::Plant] => "plant-proc flags (the plant only)",
        [Proc::Controller] => "controller-proc run flags (the controller only)",
        _ => "Flags of both processes (each gets the same value)",
    }
}

/// What the launcher says of a flag whose default is its own.
fn launcher_default(long: &str) -> Option<&'static str> {
    Some(match long {
        "out" => {
            "[launcher default: runs/<UTC time>-<law>-<pid> ($PENDULUM_RT_RUNS_DIR instead of runs/ if set; scripts/run.sh sets the repository's runs/)]"
        }
        "domain" => "[launcher default: pendulum-<pid>-<random>]",
        "cycles" => "[launcher default: 10 s of periods, at least 10]",
        "priority" => "[launcher default: 80]",
        "law" => {
            "[launcher default: ppid where its design is stable at the period, else gpc (said on stderr)]"
        }
        "progress-s" => "[launcher default: 5 for runs longer than 10 s, else 0]",
        _ => return None,
    })
}

/// `pendulum run`'s command: the launcher's flags, then every routed flag of both processes
/// (without their defaults, so that a value present is one the user gave; each process's
/// default is in the help text).
pub fn run_command(routes: &Routes) -> Command {
    let mut cmd = Command::new("run")
        .args_override_self(true)
        .about("Run the plant and the controller as one run, with the recorder, and print the report")
        .long_about(
            "Run the plant and the controller as two real-time processes (the plant on CPU 0, \
             the controller on CPU 1, both SCHED_FIFO 80 when permitted), with the recorder \
             (run.mcap), hold them until the run ends, merge and print the report. Every flag \
             of plant-proc and controller-proc run is a flag here: one that only one process \
             has goes to it, one that both have goes to both. Ctrl-C, SIGTERM or SIGHUP stop \
             both cleanly: the results are written, merged and printed, and the exit status is \
             128 + the signal (130 for Ctrl-C). The plant's exit status is the run's (3: the run \
             ended with the controller lost); a controller that fails stops the plant. The \
             domain is cleaned on every way out.",
        )
        .after_help(
            "Examples:\n  pendulum run\n  pendulum run --law gpc --period-ms 20 --cycles 500\n  \
             pendulum run --config pair.toml --scenario ramp --no-record",
        )
        .arg(
            Arg::new("config")
                .long("config")
                .value_name("FILE.toml")
                .value_parser(clap::value_parser!(std::path::PathBuf))
                .help(
                    "Read flags from this TOML file: keys are long flags without --, top-level \
                     keys go to each process that has the flag, [plant] and [controller] tables \
                     narrow them to one; the command line overrides the file, the file \
                     overrides every default",
                ),
        )
        .arg(
            Arg::new("plant-cpu")
                .long("plant-cpu")
                .value_name("N")
                .value_parser(clap::value_parser!(usize))
                .help("Pin the plant to this CPU [default: 0]"),
        )
        .arg(
            Arg::new("controller-cpu")
                .long("controller-cpu")
                .value_name("N")
                .value_parser(clap::value_parser!(usize))
                .help("Pin the controller to this CPU [default: 1, or 0 on a 1-CPU machine]"),
        )
        .arg(
            Arg::new("no-pin")
                .long("no-pin")
                .action(ArgAction::SetTrue)
                .help("Pin neither process to a CPU (the kernel places them)"),
        )
        .arg(
            Arg::new("no-record")
                .long("no-record")
                .action(ArgAction::SetTrue)
                .help("Run without the recorder (no run.mcap)"),
        )
        .arg(
            Arg::new("cyclictest")
                .long("cyclictest")
                .action(ArgAction::SetTrue)
                .help(
                    "Run cyclictest (rt-tests) on the plant's CPU at the same period and priority \
                     before and after the loop, then pendulum-analyze floor DIR",
                ),
        )
        .arg(
            Arg::new("cyclictest-loops")
                .long("cyclictest-loops")
                .value_name("N")
                .value_parser(clap::value_parser!(u64).range(1..))
                .help("cyclictest's loops (implies --cyclictest) [default: the run's cycles, at most 1000]"),
        )
        .arg(
            Arg::new("side")
                .long("side")
                .value_parser(["plant", "controller"])
                .help(
                    "Start only this process (the other runs elsewhere, e.g. on another host: \
                     scripts/run_two_hosts.sh starts each host's side so): no recorder, no \
                     report merge; its stderr is the launcher's; the launcher's exit status is \
                     the process's",
                ),
        )
        .arg(
            Arg::new("check")
                .long("check")
                .action(ArgAction::SetTrue)
                .help(
                    "Only check: the flags, the config file and each process's --check; exit 0, \
                     or 2 with one line. Starts nothing",
                ),
        )
        .arg(
            Arg::new("cpu")
                .long("cpu")
                .hide(true)
                .value_parser(clap::value_parser!(String))
                .allow_hyphen_values(true),
        );
    for (long, defs) in &routes.by_long {
        let targets: Vec<Proc> = defs.iter().map(|(p, _)| *p).collect();
        let a = &defs[0].1;
        let mut help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
        if let Some(d) = launcher_default(long) {
            help = format!("{help} {d}");
        } else {
            let defaults: Vec<String> = a
                .get_default_values()
                .iter()
                .map(|v| v.to_string_lossy().into_owned())
                .collect();
            if !defaults.is_empty() && !runtime::config::is_bool(a) {
                help = format!("{help} [default: {}]", defaults.join(", "));
            }
        }
        let arg = a
            .clone()
            .default_value(None::<&'static str>)
            .required(false)
            .help(help)
            .long_help(None::<&'static str>)
            .help_heading(heading(&targets));
        cmd = cmd.arg(arg);
    }
    cmd
}

/// What the user gave for one flag: the command line's raw values, or a config file's entry.
#[derive(Debug, Clone)]
pub enum Given {
    /// From the command line.
    Cli(Vec<OsString>),
    /// From the config file.
    File(Entry),
}

/// The resolved flags of one run: per process, each routed flag's source.
#[derive(Debug)]
pub struct Resolved {
    /// (process, long) -> what was given.
    pub given: BTreeMap<(Proc, String), Given>,
    /// The config file, if any.
    pub file: Option<ConfigFile>,
}

/// A resolution error: one line, exit status 2.
pub type ResolveError = String;

impl Resolved {
    /// Resolves `m` (matches of [`run_command`]) and the config file it names.
    pub fn new(routes: &Routes, m: &ArgMatches) -> Result<Self, ResolveError> {
        let mut given = BTreeMap::new();
        let file = match m.get_one::<std::path::PathBuf>("config") {
            Some(path) => Some(ConfigFile::read(path).map_err(|e| e.to_string())?),
            None => None,
        };
        if let Some(f) = &file {
            for p in Proc::BOTH {
                for e in f.for_section(p.section()) {
                    if e.table.is_none() && OWN.contains(&e.key.as_str()) {
                        continue;
                    }
                    if e.key == "cpu" && e.table.is_some() {
                        // [plant] cpu = 0: that process's CPU
                        continue;
                    }
                    let Some(arg) = routes.arg(&e.key, p) else {
                        let known =
                            !routes.targets(&e.key).is_empty() || OWN.contains(&e.key.as_str());
                        if e.table.is_none() && known {
                            continue; // the other process's flag
                        }
                        let why = if e.key == "cpu" {
                            "a top-level cpu would not say which process: give plant-cpu and \
                             controller-cpu, or cpu in [plant] and [controller]"
                                .to_string()
                        } else if e.table.is_some() && known {
                            format!(
                                "{} has no --{}; it is a flag of {}",
                                p.program(),
                                e.key,
                                routes
                                    .targets(&e.key)
                                    .iter()
                                    .map(|q| q.program())
                                    .collect::<Vec<_>>()
                                    .join(" and ")
                            )
                        } else {
                            format!("no process has --{} (see pendulum run --help)", e.key)
                        };
                        return Err(f.error(e, why).to_string());
                    };
                    let words =
                        runtime::config::words(e, arg).map_err(|w| f.error(e, w).to_string())?;
                    // the value itself, checked by the process's own parser
                    let mut probe = command_of(p).no_binary_name(true);
                    probe = probe.mut_args(|a| a.required(false));
                    if let Err(err) = probe.try_get_matches_from(&words) {
                        let line = runtime::cli::one_line(&err.render().to_string());
                        return Err(f.error(e, line.trim_start_matches("error: ")).to_string());
                    }
                    given.insert((p, e.key.clone()), Given::File(e.clone()));
                }
            }
            for e in &f.entries {
                if e.table.is_none() && OWN.contains(&e.key.as_str()) && e.key == "config" {
                    return Err(f.error(e, "a config file cannot name another").to_string());
                }
            }
        }
        for (long, defs) in &routes.by_long {
            let id = defs[0].1.get_id().as_str();
            if m.value_source(id) != Some(ValueSource::CommandLine) {
                continue;
            }
            let raw: Vec<OsString> = m
                .get_raw(id)
                .map(|r| r.map(|v| v.to_os_string()).collect())
                .unwrap_or_default();
            for p in routes.targets(long) {
                given.insert((p, long.clone()), Given::Cli(raw.clone()));
            }
        }
        Ok(Self { given, file })
    }

    /// The last value given for `long` to `p` (command line, else file), as text.
    pub fn value(&self, p: Proc, long: &str) -> Option<String> {
        match self.given.get(&(p, long.to_string()))? {
            Given::Cli(v) => v.last().map(|s| s.to_string_lossy().into_owned()),
            Given::File(e) => match &e.value {
                toml::Value::String(s) => Some(s.clone()),
                toml::Value::Integer(i) => Some(i.to_string()),
                toml::Value::Float(f) => Some(f.to_string()),
                toml::Value::Boolean(b) => Some(b.to_string()),
                toml::Value::Array(a) => a.last().map(|v| match v {
                    toml::Value::String(s) => s.clone(),
                    other => other.to_string(),
                }),
                other => Some(other.to_string()),
            },
        }
    }

    /// One value for the pair: the plant's and the controller's must agree (else an error
    /// naming both); `None` if neither was given.
    pub fn pair_value(&self, long: &str) -> Result<Option<String>, ResolveError> {
        let (a, b) = (
            self.value(Proc::Plant, long),
            self.value(Proc::Controller, long),
        );
        match (a, b) {
            (Some(a), Some(b)) if a != b => Err(format!(
                "--{long}: the plant would get {a} and the controller {b}; the pair needs one value"
            )),
            (a, b) => Ok(a.or(b)),
        }
    }

    /// The CPU that the config file's `[plant]`/`[controller]` table gives `p` (`cpu = N`).
    pub fn table_cpu(&self, p: Proc) -> Result<Option<usize>, ResolveError> {
        let Some(f) = &self.file else { return Ok(None) };
        for e in &f.entries {
            if e.key == "cpu" && e.table.as_deref() == Some(p.section()) {
                return match &e.value {
                    toml::Value::Integer(i) if *i >= 0 => Ok(Some(*i as usize)),
                    other => Err(f.error(e, format!("a CPU number, not {other}")).to_string()),
                };
            }
        }
        Ok(None)
    }

    /// The config file's value of one of the launcher's own keys (top level).
    pub fn own(&self, key: &str) -> Option<&toml::Value> {
        self.file
            .as_ref()?
            .entries
            .iter()
            .find_map(|e| (e.table.is_none() && e.key == key).then_some(&e.value))
    }

    /// The words to pass to `p` for every flag given (command line or file), in flag order:
    /// `--flag value` (a value that starts with `-` as `--flag=value`), `--flag` for a boolean
    /// that is true (`--flag=false` for one given false).
    pub fn words(&self, routes: &Routes, p: Proc, skip: &[&str]) -> Vec<OsString> {
        let mut out = Vec::new();
        for ((q, long), g) in &self.given {
            if *q != p || skip.contains(&long.as_str()) {
                continue;
            }
            let Some(arg) = routes.arg(long, p) else {
                continue;
            };
            let vals: Vec<String> = match g {
                Given::Cli(v) => v.iter().map(|s| s.to_string_lossy().into_owned()).collect(),
                Given::File(e) => runtime::config::words(e, arg)
                    .unwrap_or_default()
                    .iter()
                    .filter_map(|w| {
                        w.to_string_lossy()
                            .split_once('=')
                            .map(|(_, v)| v.to_string())
                    })
                    .collect(),
            };
            push_flag(&mut out, long, arg, &vals);
        }
        out
    }
}

/// Appends `--long` with `vals` to `out` in the form the process reads back unchanged.
pub fn push_flag(out: &mut Vec<OsString>, long: &str, arg: &Arg, vals: &[String]) {
    if runtime::config::is_bool(arg) {
        match vals.last().map(String::as_str) {
            Some("false") => out.push(format!("--{long}=false").into()),
            _ => out.push(format!("--{long}").into()),
        }
        return;
    }
    for v in vals {
        if v.starts_with('-') {
            out.push(format!("--{long}={v}").into());
        } else {
            out.push(format!("--{long}").into());
            out.push(v.into());
        }
    }
}

/// `pendulum route`: the words of `args` (flags of `pendulum run`, a config file included)
/// that the plant (`plant`) or the controller takes, as given: no launcher default is added,
/// and the launcher's own flags are refused (they mean nothing to a script that starts the
/// processes itself).
pub fn route(routes: &Routes, plant: bool, args: &[OsString]) -> Result<Vec<OsString>, String> {
    let mut argv: Vec<OsString> = vec!["run".into()];
    argv.extend(args.iter().cloned());
    let m = run_command(routes)
        .try_get_matches_from(&argv)
        .map_err(|e| runtime::cli::one_line(&e.render().to_string()).replace("error: ", ""))?;
    for own in OWN.iter().chain(["cpu", "check"].iter()) {
        if *own != "config" && m.value_source(own) == Some(ValueSource::CommandLine) {
            return Err(format!(
                "--{own} is a flag of pendulum run itself, not of a process"
            ));
        }
    }
    let r = Resolved::new(routes, &m)?;
    let p = if plant { Proc::Plant } else { Proc::Controller };
    Ok(r.words(routes, p, &[]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flag_of_both_processes_is_a_launcher_flag_routed_to_who_has_it() {
        let routes = Routes::new().expect("the two processes' flags can be one launcher's");
        let run = run_command(&routes);
        run.clone().debug_assert();
        for p in Proc::BOTH {
            for a in command_of(p).get_arguments() {
                let long = a.get_long().expect("a long name");
                if NOT_ROUTED.contains(&long) {
                    continue;
                }
                assert!(
                    run.get_arguments().any(|b| b.get_long() == Some(long)),
                    "--{long} of {} is not a pendulum run flag",
                    p.program()
                );
                assert!(
                    routes.targets(long).contains(&p),
                    "--{long} not routed to {p:?}"
                );
            }
        }
        // the shared ones go to both, one-sided ones to one
        assert_eq!(routes.targets("period-ms"), Proc::BOTH);
        assert_eq!(routes.targets("law"), [Proc::Controller]);
        assert_eq!(routes.targets("no-probe"), [Proc::Plant]);
    }

    #[test]
    fn a_flag_both_define_differently_is_refused() {
        let a = Arg::new("x").long("x").action(ArgAction::SetTrue);
        let b = Arg::new("x")
            .long("x")
            .value_parser(clap::value_parser!(f64));
        assert!(conflict(&a, &b).is_some());
        let c = Arg::new("x")
            .long("x")
            .value_parser(clap::value_parser!(u64));
        assert!(conflict(&b, &c).is_some());
        assert!(conflict(&b, &b.clone()).is_none());
    }

    fn resolve(argv: &[&str], file: Option<&str>) -> Result<Resolved, String> {
        let routes = Routes::new().unwrap();
        let mut args: Vec<String> = vec!["run".into()];
        if let Some(text) = file {
            let p = std::env::temp_dir().join(format!(
                "launcher-cfg-{}-{}.toml",
                std::process::id(),
                text.len()
            ));
            std::fs::write(&p, text).unwrap();
            args.push("--config".into());
            args.push(p.display().to_string());
        }
        args.extend(argv.iter().map(|s| s.to_string()));
        let m = run_command(&routes)
            .try_get_matches_from(&args)
            .map_err(|e| e.to_string())?;
        Resolved::new(&routes, &m)
    }

    #[test]
    fn a_top_level_key_goes_to_each_process_that_has_it_and_the_command_line_wins() {
        let r = resolve(
            &["--cycles", "12"],
            Some("period-ms = 20\ncycles = 100\nlaw = \"gpc\"\nno-probe = true\n"),
        )
        .unwrap();
        assert_eq!(r.value(Proc::Plant, "period-ms").as_deref(), Some("20"));
        assert_eq!(
            r.value(Proc::Controller, "period-ms").as_deref(),
            Some("20")
        );
        assert_eq!(r.value(Proc::Controller, "law").as_deref(), Some("gpc"));
        assert_eq!(r.value(Proc::Plant, "law"), None);
        assert_eq!(r.value(Proc::Plant, "cycles").as_deref(), Some("12"));
        assert_eq!(r.pair_value("cycles").unwrap().as_deref(), Some("12"));
        let routes = Routes::new().unwrap();
        let w: Vec<String> = r
            .words(&routes, Proc::Plant, &[])
            .iter()
            .map(|w| w.to_string_lossy().into_owned())
            .collect();
        assert!(w.windows(2).any(|x| x == ["--period-ms", "20"]), "{w:?}");
        assert!(w.contains(&"--no-probe".to_string()), "{w:?}");
    }

    #[test]
    fn bad_keys_and_values_of_the_file_are_one_line_with_the_place() {
        for (text, needle) in [
            ("lwa = \"gpc\"\n", "no process has --lwa"),
            ("[plant]\nlaw = \"gpc\"\n", "plant-proc has no --law"),
            ("period-ms = \"fast\"\n", "fast"),
            ("no-probe = 1\n", "boolean flag"),
            ("law = \"nope\"\n", "nope"),
            ("cpu = 1\n", "plant-cpu"),
            ("period-ms = \n", "not TOML"),
        ] {
            let e = resolve(&[], Some(text)).unwrap_err();
            assert!(e.contains(needle) && !e.contains('\n'), "{text}: {e}");
            assert!(e.contains(".toml:"), "no line and column: {e}");
        }
    }

    #[test]
    fn tables_narrow_and_differing_pair_values_are_refused() {
        let r = resolve(
            &[],
            Some("[plant]\ncycles = 10\n[controller]\ncycles = 20\n"),
        )
        .unwrap();
        assert!(r.pair_value("cycles").unwrap_err().contains("10"));
        let r = resolve(&[], Some("[plant]\ncpu = 1\n")).unwrap();
        assert_eq!(r.table_cpu(Proc::Plant).unwrap(), Some(1));
        let r = resolve(&["--no-probe=false"], None).unwrap();
        assert_eq!(r.value(Proc::Plant, "no-probe").as_deref(), Some("false"));
    }
}
