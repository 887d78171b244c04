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
