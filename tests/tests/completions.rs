//! Completion scripts that complete: each program's bash script is loaded into a real bash
//! (`bash --norc --noprofile`), its completion function is called with the words of a command
//! line as bash's programmable completion would (`COMP_WORDS`, `COMP_CWORD`), and `COMPREPLY`
//! is read back. Before the mend (clap-rs/clap#6421) `controller-proc run --la<Tab>` gave
//! nothing.

use std::process::Command;

use integration_tests::*;

/// The launcher, built once.
fn pendulum() -> std::path::PathBuf {
    let _ = binaries();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(workspace_root())
        .args(["build", "--release", "-q", "-p", "launcher"])
        .status()
        .expect("cargo build");
    assert!(status.success(), "cargo build -p launcher failed");
    target_dir().join("release").join("pendulum")
}

/// What bash completes for `words` (the last is the word under the cursor) with `script`.
fn complete(script: &str, words: &[&str]) -> Vec<String> {
    let dir = std::env::temp_dir().join(format!("compl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{}.bash", words[0]));
    std::fs::write(&file, script).unwrap();
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    let prog = format!(
        "source '{}'\n\
         f=$(complete -p {} | sed -E 's/.*-F ([^ ]+).*/\\1/')\n\
         COMP_WORDS=({})\n\
         COMP_CWORD={}\n\
         COMP_LINE=\"${{COMP_WORDS[*]}}\"\n\
         COMP_POINT=${{#COMP_LINE}}\n\
         \"$f\" {} \"${{COMP_WORDS[COMP_CWORD]}}\" \"${{COMP_WORDS[COMP_CWORD-1]}}\"\n\
         printf '%s\\n' \"${{COMPREPLY[@]}}\"\n",
        file.display(),
        words[0],
        quoted.join(" "),
        words.len() - 1,
        words[0],
    );
    let o = Command::new("bash")
        .args(["--norc", "--noprofile", "-c", &prog])
        .output()
        .expect("bash");
    assert!(
        o.status.success(),
        "bash: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

fn script(bin: &str) -> String {
    let o = Command::new(pendulum())
        .args(["completions", "bash", "--bin", bin])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn controller_proc_completes_flags_and_values_after_its_subcommand() {
    // from the launcher and from controller-proc itself: the same mended script
    let own = controller(&["completions", "bash"]);
    assert!(own.status.success());
    let own = String::from_utf8(own.stdout).unwrap();
    assert_eq!(own, script("controller-proc"));
    let got = complete(&own, &["controller-proc", "ru"]);
    assert_eq!(got, ["run"]);
    let got = complete(&own, &["controller-proc", "run", "--la"]);
    assert_eq!(got, ["--law"], "run --la<Tab>");
    let got = complete(&own, &["controller-proc", "run", "--law", ""]);
    for law in ["ppid", "gpc", "cgpc"] {
        assert!(got.iter().any(|g| g == law), "--law <Tab>: {got:?}");
    }
}

#[test]
fn every_program_completes_its_flags() {
    for (words, want) in [
        (&["plant-proc", "--on-l"][..], "--on-loss"),
        (&["plant-proc", "--on-loss", ""][..], "ramp"),
        (&["pendulum", "run", "--la"][..], "--law"),
        (&["pendulum", "run", "--plant-c"][..], "--plant-cpu"),
        (&["pendulum", "run", "--law", ""][..], "gpc"),
        (&["pendulum-observe", "rec"][..], "record"),
        (&["pendulum-analyze", "comp"][..], "compare"),
    ] {
        let got = complete(&script(words[0]), words);
        assert!(got.iter().any(|g| g == want), "{words:?}: {got:?}");
    }
}
