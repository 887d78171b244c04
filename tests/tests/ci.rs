//! The README's test command is the one CI runs: `.ci/run` calls exactly the `cargo test`
//! line of the README's "Two commands" block.

use integration_tests::workspace_root;

/// The command of the README's `cargo test` line (without its comment).
fn readme_test_command() -> String {
    let readme = std::fs::read_to_string(workspace_root().join("README.md")).unwrap();
    let block = readme
        .split("## Two commands")
        .nth(1)
        .expect("README has a \"Two commands\" section");
    let line = block
        .lines()
        .find(|l| l.trim_start().starts_with("cargo test"))
        .expect("a cargo test line in the Two commands section");
    line.split('#').next().unwrap().trim().to_string()
}

#[test]
fn ci_runs_the_readme_test_command_exactly() {
    let cmd = readme_test_command();
    assert!(cmd.ends_with("-- --include-ignored"), "{cmd}");
    let ci = std::fs::read_to_string(workspace_root().join(".ci/run")).unwrap();
    let found = ci.lines().any(|l| l.trim() == cmd);
    assert!(
        found,
        ".ci/run does not run the README's test command `{cmd}`"
    );
}

/// The real-time binaries carry the loop and nothing of the offline tools: with every package
/// that a user builds together (run.sh's set, so that feature unification is the one a run
/// sees), the dependency trees of `plant-proc` and `controller-proc` hold neither the MCAP
/// crate nor clap_complete nor the live server's foxglove/tokio stack (`cargo tree -e normal`,
/// not a grep of the source). The tools that need them are `recording` (run.mcap), the
/// recorder, the live server (`pendulum-observe serve`) and the launcher (`pendulum replay`,
/// `pendulum completions`).
#[test]
fn the_real_time_binaries_hold_neither_mcap_nor_clap_complete_nor_a_websocket_stack() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = std::process::Command::new(cargo)
        .current_dir(workspace_root())
        .args([
            "tree",
            "-e",
            "normal",
            "--no-dedupe",
            "--prefix",
            "depth",
            "--format",
            "{p}",
        ])
        .args([
            "-p",
            "plant-proc",
            "-p",
            "controller-proc",
            "-p",
            "observer",
        ])
        .args(["-p", "analysis", "-p", "launcher", "-p", "runfiles"])
        .output()
        .expect("cargo tree");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    // one tree per package: a line with depth 0 starts it
    let mut trees: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    let mut root = String::new();
    for l in text.lines().filter(|l| !l.trim().is_empty()) {
        let (depth, name) = l.split_at(l.find(|c: char| !c.is_ascii_digit()).unwrap_or(0));
        let name = name.split_whitespace().next().unwrap_or("").to_string();
        if depth == "0" {
            root = name.clone();
        }
        trees.entry(root.clone()).or_default().push(name);
    }
    for rt in ["plant-proc", "controller-proc"] {
        let deps = trees
            .get(rt)
            .unwrap_or_else(|| panic!("no tree for {rt}: {text}"));
        assert!(deps.len() > 20, "{rt}: {deps:?}");
        for banned in [
            "mcap",
            "clap_complete",
            "recording",
            "plotters",
            "foxglove",
            "tokio",
            "tokio-tungstenite",
        ] {
            assert!(
                !deps.iter().any(|d| d == banned),
                "{rt} depends on {banned}"
            );
        }
    }
    // and the tools do hold them (the check can fail)
    assert!(trees["launcher"].iter().any(|d| d == "mcap"));
    assert!(trees["launcher"].iter().any(|d| d == "clap_complete"));
    // the live server's WebSocket stack is in pendulum-observe only
    assert!(trees["observer"].iter().any(|d| d == "foxglove"));
    assert!(trees["observer"].iter().any(|d| d == "tokio"));
    // the run directory's data has no real-time layer, no flags and no libc beneath it, and
    // the offline reader (pendulum-analyze) none of the real-time layer: the seam of
    // docs/ARCHITECTURE.md, kept by the package graph itself
    for (pkg, banned) in [
        ("runfiles", &["iceoryx2", "clap", "libc", "runtime"][..]),
        (
            "analysis",
            &["iceoryx2", "thread-priority", "signal-hook", "runtime"][..],
        ),
    ] {
        let deps = &trees[pkg];
        assert!(deps.len() > 10, "{pkg}: {deps:?}");
        for b in banned {
            assert!(!deps.iter().any(|d| d == b), "{pkg} depends on {b}");
        }
    }
    // while the real-time binaries do hold the real-time layer (the check can fail)
    assert!(trees["plant-proc"].iter().any(|d| d == "iceoryx2"));
}

/// The engine tables of docs/results/two-hosts/engine/README.md (zenoh alone beside the loop's
/// two-host runs) are what `scripts/engine_table.sh` computes from the run directories
/// committed there: a figure typed into them, or a run added without regenerating, fails.
#[test]
fn the_engine_tables_are_the_ones_the_committed_runs_give() {
    // the script is python3 under a bash wrapper: installed as strace is (.ci/run too)
    integration_tests::ensure_installed("python3", "python3").unwrap_or_else(|e| panic!("{e}"));
    let root = workspace_root();
    let o = std::process::Command::new(root.join("scripts/engine_table.sh"))
        .arg("--check")
        .arg(root.join("docs/results/two-hosts/engine/README.md"))
        .output()
        .expect("running scripts/engine_table.sh (needs bash and python3)");
    assert!(
        o.status.success(),
        "docs/results/two-hosts/engine/README.md differs from its runs; regenerate with \
         `scripts/engine_table.sh --into docs/results/two-hosts/engine/README.md`\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}
