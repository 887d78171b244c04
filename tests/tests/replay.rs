//! `controller-proc replay`: a run's recorded measurements fed into a law open-loop reproduce
//! the recorded law's torques bit for bit, and show what another law would have commanded.

use integration_tests::{controller, logs, scratch, spawn_pair, wait_pair, workspace_root};

fn replay_of(law: &str) {
    let (domain, out) = scratch(&format!("replay-{law}"));
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "100", "--period-ms", "20"],
        &["--theta0", "0.1"],
        &["--law", law],
    );
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    let dir = out.to_str().unwrap();
    let csv = out.join("replay.csv");
    let o = controller(&["replay", "--run", dir, "--csv", csv.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // every cycle the plant applied unchanged is reproduced exactly
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut compared = 0;
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let altered: Vec<bool> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').rev().take(3).any(|f| f == "1"))
        .collect();
    for (i, l) in text.lines().skip(1).enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), 4, "{l}");
        if !altered[i] {
            assert_eq!(
                f[1], f[2],
                "{law}: cycle {i}: recorded and replayed torque differ"
            );
            compared += 1;
        }
    }
    assert!(
        compared >= 90,
        "{law}: only {compared} comparable cycles\n{err}"
    );
    assert!(err.contains(" 0 different"), "{err}");
    // another law on the same data commands something else
    let other = if law == "ppid" { "gpc" } else { "ppid" };
    let o = controller(&["replay", "--run", dir, "--law", other]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && err.contains(&format!("replayed with {other}")),
        "{err}"
    );
    assert!(
        !err.contains(" 0 different"),
        "{other} on {law}'s data: {err}"
    );
}

#[test]
fn replaying_the_recorded_ppid_reproduces_its_torques_bit_for_bit() {
    replay_of("ppid");
}

#[test]
fn replaying_the_recorded_cgpc_reproduces_its_torques_bit_for_bit() {
    replay_of("cgpc");
}

#[test]
fn a_run_without_a_recorded_command_line_is_refused_with_one_line() {
    let dir = workspace_root().join("docs/results/runs/ppid");
    let o = controller(&["replay", "--run", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("no recorded `controller-proc run` command line"),
        "{err}"
    );
}

#[test]
fn a_committed_version_1_recording_still_replays_bit_for_bit() {
    // docs/results/warm/recorder-ab/rec1/run.mcap was written before message version 2 (ids as
    // numbers, no {sec, nsec} stamps, no version in its metadata, uncompressed chunks)
    let dir = workspace_root().join("docs/results/warm/recorder-ab/rec1");
    let r = recording::read(&dir.join("run.mcap")).expect("the committed run.mcap reads");
    assert_eq!(
        r.message_version().unwrap(),
        1,
        "no pendulum.recording metadata"
    );
    assert!(r.cut.is_none(), "{:?}", r.cut);
    assert!(r.states.len() >= 1000, "{} states", r.states.len());
    // upgraded on reading: the stamps are there, equal to the ns fields
    let s = &r.states[0];
    assert_eq!(
        s.publish_time,
        recording::Stamp::from_ns(s.publish_ns),
        "{s:?}"
    );
    let o = controller(&["replay", "--run", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("run.mcap replayed with"), "{err}");
    assert!(
        err.contains(&format!(
            "{} torques bit for bit equal, 0 different",
            r.torques.len()
        )),
        "{err}"
    );
}
