//! `--config FILE.toml`: the long flags of a process read from a TOML file, and the resolved
//! settings of a run written back as TOML.
//!
//! # The file
//! Keys are the long flags without `--` (`period-ms = 10`, `law = "gpc"`, `no-mlock = true`),
//! each with the meaning of that flag. A `[plant]` table narrows its keys to `plant-proc`, a
//! `[controller]` table to `controller-proc run`; a key in both a table and the top level
//! takes the table's value for that process. A value is a string, an integer, a float or a
//! boolean (a boolean flag takes `true` or `false`, a flag with a value takes the others; an
//! array repeats a flag that may be given many times). The command line overrides the file:
//! the file's flags are placed before the command line's, and a flag given twice takes its
//! last value.
//!
//! Read by the launcher (`pendulum run --config FILE`), every top-level key goes to each
//! process that has that flag (and to the launcher, for its own); a key no one has is refused.
//! Read by one process on its own (`plant-proc --config FILE`), a top-level key must be one of
//! that process's flags: the process cannot tell another process's flag from a typo, so
//! `law = "gpc"` at the top level is refused by `plant-proc` with a hint to put it in
//! `[controller]` or to start the pair with the launcher. A key of a table that its process
//! does not have, a wrong type, a bad value or a syntax error is one line naming the file, the
//! line and column, and the key (exit status 2), before anything starts.
//!
//! # The resolved settings
//! [`resolved`] turns the parsed command line (defaults included) into the same format, one
//! table per process, each value with its TOML type (`period-ms = 20.0`, `cycles = 100`,
//! `no-mlock = false`, `law = "gpc"`); the processes write it as `config.plant.toml` and
//! `config.controller.toml`, and `controller-proc report` merges both into `config.toml`,
//! which `--config` reads back: both processes (or the launcher) started with
//! `--config DIR/config.toml` (and a new `--out`) rerun the run exactly.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The section of a process: `plant` for `plant-proc`, `controller` for `controller-proc`.
pub fn section_of(program: &str) -> &'static str {
    if program.starts_with("plant") {
        "plant"
    } else {
        "controller"
    }
}

/// The tables a config file may have: one per process.
pub const SECTIONS: [&str; 2] = ["plant", "controller"];

/// An error in a config file, as one line naming the file (with the line and column, when the
/// error has a place) and the key.
#[derive(Debug, thiserror::Error)]
#[error("--config {file}: {what}")]
pub struct ConfigError {
    /// The file, with `:LINE:COLUMN` when the error has a place in it.
    pub file: String,
    /// What is wrong.
    pub what: String,
}

/// One key of a config file, where it is.
#[derive(Debug, Clone)]
pub struct Entry {
    /// `None` for a top-level key, else the table (`plant` or `controller`).
    pub table: Option<String>,
    /// The key: a long flag without `--`.
    pub key: String,
    /// Its value.
    pub value: toml::Value,
    /// 1-based line of the key in the file.
    pub line: usize,
    /// 1-based column of the key in the file.
    pub column: usize,
}

impl Entry {
    /// `key K` or `key K of [T]`.
    pub fn name(&self) -> String {
        match &self.table {
            Some(t) => format!("key {} of [{t}]", self.key),
            None => format!("key {}", self.key),
        }
    }
}

/// A config file read and checked for its shape (its keys' meaning is checked by whoever
/// takes them: [`expand`] for one process, the launcher for the pair).
#[derive(Debug, Clone)]
pub struct ConfigFile {
    /// The file as given.
    pub path: PathBuf,
    /// Its keys: the top-level ones, then each table's (each group in key order).
    pub entries: Vec<Entry>,
}

/// 1-based line and column of byte `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map_or(before.chars().count(), |i| before[i + 1..].chars().count())
        + 1;
    (line, col)
}

impl ConfigFile {
    /// Reads `path`: a TOML document whose top level holds keys and at most the tables
    /// `[plant]` and `[controller]` (of keys only).
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let here = |what: String| ConfigError {
            file: path.display().to_string(),
            what,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| here(format!("cannot read it: {e}")))?;
        let at = |span: std::ops::Range<usize>, what: String| {
            let (l, c) = line_col(&text, span.start);
            ConfigError {
                file: format!("{}:{l}:{c}", path.display()),
                what,
            }
        };
        let doc = toml::de::DeTable::parse(&text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(s) => at(s, format!("not TOML: {msg}")),
                None => here(format!("not TOML: {msg}")),
            }
        })?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            here(format!(
                "not TOML: {}",
                e.message().trim().replace('\n', " ")
            ))
        })?;
        let mut entries = Vec::new();
        let mut tables = Vec::new();
        for (k, v) in doc.get_ref().iter() {
            let key = k.get_ref().to_string();
            let value = table
                .get(&key)
                .cloned()
                .unwrap_or(toml::Value::Boolean(false));
            let (line, column) = line_col(&text, k.span().start);
            if let toml::de::DeValue::Table(t) = v.get_ref() {
                if !SECTIONS.contains(&key.as_str()) {
                    return Err(at(
                        k.span(),
                        format!("table [{key}]: the tables are [plant] and [controller]"),
                    ));
                }
                tables.push((key, t.clone(), value));
                continue;
            }
            entries.push(Entry {
                table: None,
                key,
                value,
                line,
                column,
            });
        }
        for (name, t, value) in tables {
            let toml::Value::Table(values) = value else {
                continue;
            };
            for (k, v) in t.iter() {
                let key = k.get_ref().to_string();
                if matches!(v.get_ref(), toml::de::DeValue::Table(_)) {
                    return Err(at(
                        k.span(),
                        format!("[{name}].{key}: a table inside [{name}] (only keys go there)"),
                    ));
                }
                let (line, column) = line_col(&text, k.span().start);
                entries.push(Entry {
                    table: Some(name.clone()),
                    value: values
                        .get(&key)
                        .cloned()
                        .unwrap_or(toml::Value::Boolean(false)),
                    key,
                    line,
                    column,
                });
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// An error about `entry`: the file with the entry's line and column, the key, and `what`.
    pub fn error(&self, entry: &Entry, what: impl std::fmt::Display) -> ConfigError {
        ConfigError {
            file: format!("{}:{}:{}", self.path.display(), entry.line, entry.column),
            what: format!("{}: {what}", entry.name()),
        }
    }

    /// The entries that apply to `section`: its table's keys, and the top-level keys that the
    /// table does not give.
    pub fn for_section(&self, section: &str) -> Vec<&Entry> {
        let mine: Vec<&Entry> = self
            .entries
            .iter()
            .filter(|e| e.table.as_deref() == Some(section))
            .collect();
        let mut out: Vec<&Entry> = self
            .entries
            .iter()
            .filter(|e| e.table.is_none() && !mine.iter().any(|m| m.key == e.key))
            .collect();
        out.extend(mine);
        out
    }
}

/// Whether `arg` is a boolean flag (given alone, or as `--flag=true|false`).
pub fn is_bool(arg: &clap::Arg) -> bool {
    matches!(
        arg.get_action(),
        clap::ArgAction::SetTrue | clap::ArgAction::SetFalse
    ) || arg.get_value_parser().type_id() == std::any::TypeId::of::<bool>()
}

/// The command-line words of `entry` for the flag `arg`, in the `--flag=value` form (a value
/// that starts with a hyphen stays a value): a boolean for a boolean flag, a string or a
/// number for the others, an array only for a flag that may be given many times. The error is
/// what is wrong, without the key (see [`ConfigFile::error`]).
pub fn words(entry: &Entry, arg: &clap::Arg) -> Result<Vec<OsString>, String> {
    let long = arg.get_long().unwrap_or(entry.key.as_str());
    let scalar = |v: &toml::Value| -> Result<String, String> {
        match v {
            toml::Value::String(s) => Ok(s.clone()),
            toml::Value::Integer(i) => Ok(i.to_string()),
            toml::Value::Float(f) => Ok(f.to_string()),
            other => Err(format!(
                "--{long} takes a value (a string or a number), not a {}",
                other.type_str()
            )),
        }
    };
    if is_bool(arg) {
        return match &entry.value {
            toml::Value::Boolean(b) => Ok(vec![format!("--{long}={b}").into()]),
            other => Err(format!(
                "--{long} is a boolean flag: write {} = true or false, not a {}",
                entry.key,
                other.type_str()
            )),
        };
    }
    match &entry.value {
        toml::Value::Array(items) => {
            if !matches!(arg.get_action(), clap::ArgAction::Append) {
                return Err(format!("--{long} takes one value, not an array"));
            }
            items
                .iter()
                .map(|v| scalar(v).map(|s| format!("--{long}={s}").into()))
                .collect()
        }
        v => Ok(vec![format!("--{long}={}", scalar(v)?).into()]),
    }
}

/// The argument of `cmd` with the long name `long`, if any.
pub fn find_arg<'a>(cmd: &'a clap::Command, long: &str) -> Option<&'a clap::Arg> {
    cmd.get_arguments().find(|a| a.get_long() == Some(long))
}

/// Keys that are never flags to pass on: the file cannot name itself, nor ask for help.
const NOT_KEYS: [&str; 4] = ["config", "help", "version", "check"];

/// The flags of `file` for the process `section` whose (sub)command is `cmd`, in the
/// `--flag=value` form, each with the entry it came from. A top-level key this process does
/// not have is refused (a key for the other process belongs in its table, or in a file given
/// to the launcher); so is a table key it does not have.
pub fn flags_for(
    file: &ConfigFile,
    section: &str,
    cmd: &clap::Command,
) -> Result<Vec<(OsString, Entry)>, ConfigError> {
    let program = cmd.get_bin_name().unwrap_or(cmd.get_name()).to_string();
    let mut out = Vec::new();
    for e in file.for_section(section) {
        if NOT_KEYS.contains(&e.key.as_str()) {
            return Err(file.error(e, "not a key of a config file"));
        }
        let Some(arg) = find_arg(cmd, &e.key).filter(|a| !a.is_hide_set()) else {
            let hint = if e.table.is_none() {
                format!(
                    "{program} has no --{k}; a key for one process goes in its table \
                     ([plant] or [controller]), or start the pair with `pendulum run --config \
                     FILE`, which gives each key to the process that has it",
                    k = e.key
                )
            } else {
                format!("{program} has no --{}", e.key)
            };
            return Err(file.error(e, hint));
        };
        for w in words(e, arg).map_err(|w| file.error(e, w))? {
            out.push((w, e.clone()));
        }
    }
    Ok(out)
}

/// The (sub)command that `args` selects in `cmd`: the subcommand named by the first argument,
/// if it is one, else `cmd` itself.
fn selected<'a>(cmd: &'a clap::Command, args: &[OsString]) -> (&'a clap::Command, usize) {
    match args.get(1).map(|a| a.to_string_lossy()) {
        Some(a) if !a.starts_with('-') => match cmd.find_subcommand(a.as_ref()) {
            Some(sub) => (sub, 2),
            None => (cmd, 2),
        },
        _ => (cmd, 1),
    }
}

/// A flag that came from a config file (`--law`) and its place (`FILE:LINE:COL: key law`).
pub type Blame = (String, String);

/// `args` (argv) with `--config FILE` expanded for `section` ([`section_of`] the program) and
/// the command `cmd`: the file's flags inserted after the program (and after its subcommand,
/// if the first argument is one), before the command line's own. The `--config` argument
/// itself stays (the processes show it in `--help`). Also returns the file's flags with the
/// entries they came from, to name the key, its line and column in an error about them.
pub fn expand(
    args: &[OsString],
    section: &str,
    cmd: &clap::Command,
) -> Result<(Vec<OsString>, Vec<Blame>), ConfigError> {
    let mut file = None;
    for (i, a) in args.iter().enumerate() {
        let s = a.to_string_lossy();
        if s == "--config" {
            file = args.get(i + 1).map(|f| f.to_string_lossy().into_owned());
        } else if let Some(f) = s.strip_prefix("--config=") {
            file = Some(f.to_string());
        }
    }
    let Some(file) = file else {
        return Ok((args.to_vec(), Vec::new()));
    };
    let cf = ConfigFile::read(Path::new(&file))?;
    let (sub, at) = selected(cmd, args);
    let flags = flags_for(&cf, section, sub)?;
    let from_file = flags
        .iter()
        .map(|(w, e)| {
            let flag = w.to_string_lossy();
            let flag = flag.split('=').next().unwrap_or_default().to_string();
            (
                flag,
                cf.error(e, "")
                    .to_string()
                    .trim_end_matches(": ")
                    .to_string(),
            )
        })
        .collect();
    let mut out = args[..at.min(args.len())].to_vec();
    out.extend(flags.into_iter().map(|(w, _)| w));
    out.extend_from_slice(&args[at.min(args.len())..]);
    Ok((out, from_file))
}

/// The settings of a parsed command line as a TOML table of `section` (every argument with a
/// value, defaults included; `--config`, `--check`, `--help` and `--version` left out).
pub fn resolved(cmd: &clap::Command, m: &clap::ArgMatches, section: &str) -> String {
    // the deepest subcommand's arguments
    let (mut cmd, mut m) = (cmd, m);
    while let Some((name, sub)) = m.subcommand() {
        match cmd.find_subcommand(name) {
            Some(c) => {
                cmd = c;
                m = sub;
            }
            None => break,
        }
    }
    let mut t = toml::Table::new();
    for arg in cmd.get_arguments() {
        let Some(long) = arg.get_long() else { continue };
        if arg.is_hide_set() || ["config", "check", "help", "version"].contains(&long) {
            continue;
        }
        let id = arg.get_id().as_str();
        let Ok(Some(raw)) = m.try_get_raw(id) else {
            continue;
        };
        let vals: Vec<String> = raw.map(|v| v.to_string_lossy().into_owned()).collect();
        let typed = |v: String| typed_value(arg, v);
        let value = if is_bool(arg) {
            toml::Value::Boolean(vals.first().is_some_and(|v| v == "true"))
        } else if vals.len() == 1 && !matches!(arg.get_action(), clap::ArgAction::Append) {
            typed(vals[0].clone())
        } else {
            toml::Value::Array(vals.into_iter().map(typed).collect())
        };
        t.insert(long.to_string(), value);
    }
    let mut root = toml::Table::new();
    root.insert(section.to_string(), toml::Value::Table(t));
    toml::to_string(&root).unwrap_or_default()
}

/// `raw`, a value of `arg`, with the TOML type of the flag's value: an integer for an integer
/// flag (a string if it does not fit an i64), a float for a floating-point one, else a string.
pub fn typed_value(arg: &clap::Arg, raw: String) -> toml::Value {
    use std::any::TypeId;
    let t = arg.get_value_parser().type_id();
    let ints = [
        TypeId::of::<u8>(),
        TypeId::of::<u16>(),
        TypeId::of::<u32>(),
        TypeId::of::<u64>(),
        TypeId::of::<usize>(),
        TypeId::of::<i8>(),
        TypeId::of::<i16>(),
        TypeId::of::<i32>(),
        TypeId::of::<i64>(),
    ];
    if ints.iter().any(|i| t == *i) {
        if let Ok(i) = raw.trim().parse::<i64>() {
            return toml::Value::Integer(i);
        }
    } else if t == TypeId::of::<f64>() || t == TypeId::of::<f32>() {
        if let Ok(f) = raw.trim().parse::<f64>() {
            if f.is_finite() {
                return toml::Value::Float(f);
            }
        }
    }
    toml::Value::String(raw)
}

static RESOLVED: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Records this process's resolved settings ([`resolved`]), once, at parse time.
pub fn set_resolved(text: String) {
    let _ = RESOLVED.set(text);
}

/// This process's resolved settings, if recorded.
pub fn resolved_text() -> Option<&'static str> {
    RESOLVED.get().map(String::as_str)
}

/// Writes the resolved settings of this process (see [`set_resolved`]) to
/// `DIR/config.<section>.toml`, if they were recorded.
pub fn write_resolved(dir: &Path, section: &str) -> anyhow::Result<()> {
    if let Some(text) = resolved_text() {
        let p = dir.join(format!("config.{section}.toml"));
        std::fs::write(&p, text).map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
    }
    Ok(())
}

/// The merge of both processes' settings into `DIR/config.toml` (crate `runfiles`).
pub use runfiles::report::merge_resolved;

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Arg, ArgAction, Command};

    fn file(name: &str, text: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("cfg-{}-{name}.toml", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    fn plant() -> Command {
        crate::cli::harden(
            Command::new("plant-proc")
                .arg(
                    Arg::new("period_ms")
                        .long("period-ms")
                        .value_parser(clap::value_parser!(f64)),
                )
                .arg(
                    Arg::new("cycles")
                        .long("cycles")
                        .value_parser(clap::value_parser!(u64)),
                )
                .arg(
                    Arg::new("theta0")
                        .long("theta0")
                        .value_parser(clap::value_parser!(f64)),
                )
                .arg(
                    Arg::new("no_probe")
                        .long("no-probe")
                        .action(ArgAction::SetTrue),
                ),
        )
    }

    fn controller() -> Command {
        crate::cli::harden(
            Command::new("controller-proc").subcommand(
                Command::new("run")
                    .arg(
                        Arg::new("period_ms")
                            .long("period-ms")
                            .value_parser(clap::value_parser!(f64)),
                    )
                    .arg(
                        Arg::new("cycles")
                            .long("cycles")
                            .value_parser(clap::value_parser!(u64)),
                    )
                    .arg(Arg::new("law").long("law")),
            ),
        )
    }

    fn strings(v: Vec<(OsString, Entry)>) -> Vec<String> {
        v.into_iter()
            .map(|(w, _)| w.to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn top_level_keys_go_to_a_process_that_has_them_and_tables_narrow() {
        let p = file(
            "a",
            "period-ms = 10\ncycles = 50\n[plant]\ntheta0 = 0.1\nno-probe = true\ncycles = 60\n[controller]\nlaw = \"gpc\"\n",
        );
        let cf = ConfigFile::read(&p).unwrap();
        assert_eq!(
            strings(flags_for(&cf, "plant", &plant()).unwrap()),
            [
                "--period-ms=10",
                "--cycles=60",
                "--no-probe=true",
                "--theta0=0.1"
            ]
        );
        let c = controller();
        let run = c.find_subcommand("run").unwrap();
        assert_eq!(
            strings(flags_for(&cf, "controller", run).unwrap()),
            ["--cycles=50", "--period-ms=10", "--law=gpc"]
        );
    }

    #[test]
    fn a_top_level_key_of_the_other_process_is_refused_with_the_way_out() {
        let p = file("b", "period-ms = 20\n\nlaw = \"gpc\"\n");
        let cf = ConfigFile::read(&p).unwrap();
        let e = flags_for(&cf, "plant", &plant()).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:3:1", p.display()))
                && e.contains("key law")
                && e.contains("[controller]")
                && !e.contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn the_file_goes_after_the_subcommand_and_before_the_command_line() {
        let p = file("c", "[controller]\nlaw = \"gpc\"\n");
        let args: Vec<OsString> = [
            "controller-proc",
            "run",
            "--config",
            p.to_str().unwrap(),
            "--law",
            "ppid",
        ]
        .iter()
        .map(OsString::from)
        .collect();
        let (out, from) = expand(&args, "controller", &controller()).unwrap();
        let out: Vec<String> = out
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(&out[..3], ["controller-proc", "run", "--law=gpc"]);
        assert_eq!(out.last().unwrap(), "ppid");
        assert_eq!(from[0].0, "--law");
        assert!(
            from[0].1.contains(":2:1") && from[0].1.contains("key law of [controller]"),
            "{from:?}"
        );
    }

    #[test]
    fn a_bad_file_is_one_line_naming_it_with_the_line_and_column() {
        for (name, text, needle) in [
            ("d1", "period-ms = [1, [2]]\n", "takes one value"),
            ("d2", "[other]\nx = 1\n", "[other]"),
            ("d3", "cycles = 1\nno-probe = \"yes\"\n", "boolean flag"),
            ("d4", "cycles = \n", "not TOML"),
            ("d5", "[plant]\nlaw = \"gpc\"\n", "plant-proc has no --law"),
        ] {
            let p = file(name, text);
            let e = ConfigFile::read(&p)
                .and_then(|cf| flags_for(&cf, "plant", &plant()).map(|_| ()))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&p.display().to_string()) && e.contains(needle) && !e.contains('\n'),
                "{text}: {e}"
            );
            assert!(e.contains(&format!("{}:", p.display())), "no line: {e}");
        }
        let e = ConfigFile::read(Path::new("/nonexistent.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent.toml") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn resolved_values_keep_their_toml_types() {
        let cmd = plant();
        let m = cmd
            .clone()
            .try_get_matches_from([
                "plant-proc",
                "--period-ms",
                "20",
                "--cycles",
                "7",
                "--no-probe",
            ])
            .unwrap();
        let text = resolved(&cmd, &m, "plant");
        assert!(text.contains("period-ms = 20.0"), "{text}");
        assert!(text.contains("cycles = 7\n"), "{text}");
        assert!(text.contains("no-probe = true"), "{text}");
        let m = cmd
            .clone()
            .try_get_matches_from(["plant-proc", "--no-probe=false"])
            .unwrap();
        assert!(resolved(&cmd, &m, "plant").contains("no-probe = false"));
    }
}
