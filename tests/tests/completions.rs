//! `controller-proc completions SHELL` prints a completion script that knows the subcommands
//! and the flags; a bad shell is one line and a non-zero exit.

use integration_tests::controller;

#[test]
fn completions_know_the_subcommands_and_flags_of_each_shell() {
    for shell in ["bash", "zsh", "fish"] {
        let o = controller(&["completions", shell]);
        assert!(
            o.status.success(),
            "{shell}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s = String::from_utf8_lossy(&o.stdout);
        for word in ["replay", "run", "cpu-dma-latency-us", "law"] {
            assert!(s.contains(word), "{shell}: no {word}");
        }
    }
    let o = controller(&["completions", "nope"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("'nope'") && err.lines().count() <= 3, "{err}");
}
