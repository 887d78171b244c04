//! `--config FILE.toml`: the long flags of a process read from a TOML file, and the resolved
//! settings of a run written back as TOML.
//!
//! # The file
//! Keys are the long flags without `--` (`period-ms = 10`, `law = "gpc"`, `no-mlock = true`).
//! Top-level keys go to both processes (so put there only flags both know: `model`,
//! `period-ms`, `cycles`, `domain`, `priority`, …); a `[plant]` table goes to `plant-proc`
//! only and a `[controller]` table to `controller-proc run` only. A value is a string, a
//! number or a boolean (`true` gives the flag, `false` leaves it out); an array repeats the
//! flag. The command line overrides the file: the file's flags are placed before the command
//! line's, and a flag given twice takes its last value.
//!
//! # The resolved settings
//! [`resolved`] turns the parsed command line (defaults included) into the same format, one
//! table per process; the processes write it as `config.plant.toml` and
//! `config.controller.toml`, and `controller-proc report` merges both into `config.toml`,
//! which `--config` reads back: both processes started with `--config DIR/config.toml` (and
//! a new `--out`) rerun the run exactly. `scripts/run.sh --config FILE` hands the file to
//! both processes, but the flags run.sh always passes itself (`--model`, `--period-ms`,
//! `--cycles`, `--law`, `--scenario`, `--plant`, `--wake`, `--priority`, `--domain`, `--out`,
//! the CPUs) override it: give those on run.sh's command line.

use std::ffi::OsString;
use std::path::Path;

/// The section of a process: `plant` for `plant-proc`, `controller` for `controller-proc`.
pub fn section_of(program: &str) -> &'static str {
    if program.starts_with("plant") {
        "plant"
    } else {
        "controller"
    }
}

/// An error in a config file, as one line naming the file and the key.
#[derive(Debug, thiserror::Error)]
#[error("--config {file}: {what}")]
pub struct ConfigError {
    /// The file.
    pub file: String,
    /// What is wrong.
    pub what: String,
}

/// The flags of `file` for `section`, in order: top-level keys, then the section's.
pub fn flags_of(file: &Path, section: &str) -> Result<Vec<OsString>, ConfigError> {
    let err = |what: String| ConfigError {
        file: file.display().to_string(),
        what,
    };
    let text = std::fs::read_to_string(file).map_err(|e| err(format!("cannot read it: {e}")))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| err(e.message().to_string()))?;
    let mut out = Vec::new();
    let push = |key: &str, v: &toml::Value, out: &mut Vec<OsString>| -> Result<(), ConfigError> {
        let one = |v: &toml::Value| -> Result<Option<String>, ConfigError> {
            match v {
                toml::Value::String(s) => Ok(Some(s.clone())),
                toml::Value::Integer(i) => Ok(Some(i.to_string())),
                toml::Value::Float(f) => Ok(Some(f.to_string())),
                toml::Value::Boolean(_) => Ok(None),
                other => Err(err(format!(
                    "key {key}: {} is not a string, number or boolean",
                    other.type_str()
                ))),
            }
        };
        match v {
            toml::Value::Boolean(true) => out.push(format!("--{key}").into()),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                for it in items {
                    if let Some(s) = one(it)? {
                        out.push(format!("--{key}").into());
                        out.push(s.into());
                    }
                }
            }
            v => {
                if let Some(s) = one(v)? {
                    out.push(format!("--{key}").into());
                    out.push(s.into());
                }
            }
        }
        Ok(())
    };
    for (k, v) in &table {
        if k == "plant" || k == "controller" {
            continue;
        }
        if v.is_table() {
            return Err(err(format!(
                "table [{k}]: the tables are [plant] and [controller]"
            )));
        }
        push(k, v, &mut out)?;
    }
    if let Some(sec) = table.get(section) {
        let t = sec
            .as_table()
            .ok_or_else(|| err(format!("{section} must be a table ([{section}])")))?;
        for (k, v) in t {
            push(k, v, &mut out)?;
        }
    }
    Ok(out)
}

/// `args` (argv) with `--config FILE` expanded for `section` ([`section_of`] the program):
/// the file's flags inserted after the program
/// (and after its subcommand, if the first argument is one), before the command line's own.
/// The `--config` argument itself stays (the processes show it in `--help`). Also returns the
/// flags that came from the file, to name the file in an error about them.
pub fn expand(
    args: &[OsString],
    section: &str,
) -> Result<(Vec<OsString>, Vec<String>), ConfigError> {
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
    let flags = flags_of(Path::new(&file), section)?;
    let from_file: Vec<String> = flags
        .iter()
        .map(|f| f.to_string_lossy().into_owned())
        .filter(|f| f.starts_with("--"))
        .collect();
    let at = match args.get(1) {
        Some(a) if !a.to_string_lossy().starts_with('-') => 2,
        _ => 1,
    };
    let mut out = args[..at.min(args.len())].to_vec();
    out.extend(flags);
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
        let flag = matches!(
            arg.get_action(),
            clap::ArgAction::SetTrue | clap::ArgAction::SetFalse
        );
        let value = if flag {
            toml::Value::Boolean(vals.first().is_some_and(|v| v == "true"))
        } else if vals.len() == 1 {
            toml::Value::String(vals[0].clone())
        } else {
            toml::Value::Array(vals.into_iter().map(toml::Value::String).collect())
        };
        t.insert(long.to_string(), value);
    }
    let mut root = toml::Table::new();
    root.insert(section.to_string(), toml::Value::Table(t));
    toml::to_string(&root).unwrap_or_default()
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

/// Writes `config.<section>.toml` into `results` from the recorded settings (nothing if none).
pub fn write_resolved_into(results: &mut crate::results::Results, section: &str) {
    if let Some(text) = resolved_text() {
        results.write(&format!("config.{section}.toml"), text.as_bytes());
    }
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

/// Merges `DIR/config.plant.toml` and `DIR/config.controller.toml` into `DIR/config.toml`
/// (whatever of the two exists).
pub fn merge_resolved(dir: &Path) -> anyhow::Result<()> {
    let mut text = String::from(
        "# the resolved settings of this run (every flag, defaults included), written by the\n# processes. Rerun it exactly with both processes reading it (--out for a new directory):\n#   plant-proc --config THIS_FILE --out NEW & controller-proc run --config THIS_FILE --out NEW\n",
    );
    let mut any = false;
    for s in ["plant", "controller"] {
        if let Ok(t) = std::fs::read_to_string(dir.join(format!("config.{s}.toml"))) {
            text.push('\n');
            text.push_str(&t);
            any = true;
        }
    }
    if any {
        std::fs::write(dir.join("config.toml"), text)
            .map_err(|e| anyhow::anyhow!("writing {}/config.toml: {e}", dir.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> std::path::PathBuf {
        let p =
            std::env::temp_dir().join(format!("cfg-{}-{}.toml", std::process::id(), text.len()));
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn top_level_keys_go_to_both_and_tables_to_their_process() {
        let p = file(
            "period-ms = 10\ncycles = 50\n[plant]\ntheta0 = 0.1\nno-probe = true\n[controller]\nlaw = \"gpc\"\n",
        );
        let f = |s| {
            flags_of(&p, s)
                .unwrap()
                .iter()
                .map(|a| a.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            f("plant"),
            [
                "--cycles",
                "50",
                "--period-ms",
                "10",
                "--no-probe",
                "--theta0",
                "0.1"
            ]
        );
        assert_eq!(
            f("controller"),
            ["--cycles", "50", "--period-ms", "10", "--law", "gpc"]
        );
    }

    #[test]
    fn the_file_goes_after_the_subcommand_and_before_the_command_line() {
        let p = file("[controller]\nlaw = \"gpc\"\n");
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
        let (out, from) = expand(&args, "controller").unwrap();
        let out: Vec<String> = out
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(&out[..4], ["controller-proc", "run", "--law", "gpc"]);
        assert_eq!(out.last().unwrap(), "ppid");
        assert_eq!(from, ["--law"]);
    }

    #[test]
    fn a_bad_file_is_one_line_naming_it() {
        let p = file("period-ms = [1, [2]]\n");
        let e = flags_of(&p, "plant").unwrap_err().to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains("period-ms"),
            "{e}"
        );
        let p = file("[other]\nx = 1\n");
        let e = flags_of(&p, "plant").unwrap_err().to_string();
        assert!(e.contains("[other]"), "{e}");
        let e = flags_of(Path::new("/nonexistent.toml"), "plant")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent.toml") && !e.contains('\n'), "{e}");
    }
}
