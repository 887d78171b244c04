//! The recorder beside the loop (`pendulum-observe record`): run.mcap holds every cycle of a
//! run exactly as trace.csv has it, a replay from it reproduces the law's torques bit for bit,
//! and a stopped or killed recorder loses its own samples (counted) but never the loop's time.

use std::process::Child;
use std::time::Duration;

use integration_tests::{
    controller, logs, read_json, scratch, spawn_pair, start_recorder, terminate, wait_pair,
};

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) with the pid of a child we spawned and have not reaped.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

/// The plant's counters that say the loop ran undisturbed: every cycle, no torque lost or
/// rejected, the controller never lost.
fn assert_loop_undisturbed(out: &std::path::Path, cycles: u64, what: &str) {
    let p = read_json(&out.join("plant.json"));
    let c = &p["counters"];
    assert_eq!(c["cycles"], cycles, "{what}: {c}");
    for k in [
        "lost_samples",
        "rejected_samples",
        "controller_losses",
        "safe_state_cycles",
    ] {
        assert_eq!(c[k], 0, "{what}: {k} in {c}");
    }
}

/// A recorded `cgpc` run of `cycles` cycles at 20 ms from θ(0) = 0.1 (recorder flags
/// `rec_args`), both processes and the recorder ended with status 0: its run directory.
fn recorded_cgpc_run(tag: &str, cycles: u64, rec_args: &[&str]) -> std::path::PathBuf {
    let (domain, out) = scratch(tag);
    let rec = start_recorder(&domain, &out, rec_args);
    let cycles = cycles.to_string();
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", &cycles, "--period-ms", "20"],
        &["--theta0", "0.1"],
        &["--law", "cgpc"],
    );
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    let ro = terminate(rec);
    let err = String::from_utf8_lossy(&ro.stderr);
    assert!(ro.status.success(), "recorder: {err}");
    out
}

#[test]
fn run_mcap_holds_every_cycle_as_the_trace_and_replays_bit_for_bit() {
    let out = recorded_cgpc_run("rec-all", 100, &[]);
    assert_loop_undisturbed(&out, 100, "with the recorder");

    let r = recording::read(&out.join("run.mcap")).expect("run.mcap reads");
    assert!(r.cut.is_none(), "{:?}", r.cut);
    let counters = r.counters().expect("recorder metadata").unwrap();
    assert_eq!(
        (
            counters.states_lost,
            counters.torques_lost,
            counters.torques_unpaired
        ),
        (0, 0, 0),
        "{counters:?}"
    );
    let (_, trace) =
        integration_tests::parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert_eq!(r.states.len(), 100);
    // every answered state has its torque and its timing (a stale-skipped one has neither)
    assert_eq!(r.torques.len(), r.timings.len());
    assert!(r.torques.len() >= 90, "{} torques", r.torques.len());
    // trace.csv columns: k,t,r,y,u,du,theta,theta_dot,...
    for (s, row) in r.states.iter().zip(&trace) {
        assert_eq!(s.seq, row[0] as u64);
        assert_eq!(s.y.to_bits(), row[3].to_bits(), "y at k={}", s.seq);
        assert_eq!(s.theta.to_bits(), row[6].to_bits(), "theta at k={}", s.seq);
        assert_eq!(
            s.theta_dot.to_bits(),
            row[7].to_bits(),
            "theta_dot at k={}",
            s.seq
        );
    }
    for t in &r.torques {
        let row = &trace[t.seq as usize];
        assert_eq!(t.r.to_bits(), row[2].to_bits(), "r at k={}", t.seq);
    }
    for m in &r.timings {
        assert!(m.state_to_torque_ns >= m.state_latency_ns, "{m:?}");
        assert!(m.state_to_torque_ns < 20_000_000, "{m:?}");
    }
    // the run's resolved settings ride along as metadata
    let cfg = &r.metadata[recording::CONFIG_METADATA];
    assert_eq!(
        cfg["plant"],
        std::fs::read_to_string(out.join("config.plant.toml")).unwrap()
    );
    assert!(cfg["controller"].contains("cgpc"), "{cfg:?}");

    // replay from run.mcap (the default when it exists): every answered cycle, bit for bit
    let o = controller(&["replay", "--run", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("run.mcap replayed with cgpc"), "{err}");
    assert!(
        err.contains(&format!(
            "{} torques bit for bit equal, 0 different",
            r.torques.len()
        )),
        "{err}"
    );
}

#[test]
fn a_stopped_recorder_loses_its_own_samples_counted_and_the_loop_none() {
    let (domain, out) = scratch("rec-stop");
    let rec = start_recorder(&domain, &out, &[]);
    // 300 cycles at 10 ms with a rehearsal each: the recorder's 128-sample buffer per
    // service holds 0.64 s; it is stopped for 1.2 s of the run
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "300", "--period-ms", "10"],
        &[],
        &["--law", "ppid"],
    );
    std::thread::sleep(Duration::from_millis(800));
    signal(&rec, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1200));
    signal(&rec, libc::SIGCONT);
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    let ro = terminate(rec);
    assert!(
        ro.status.success(),
        "{}",
        String::from_utf8_lossy(&ro.stderr)
    );
    assert_loop_undisturbed(&out, 300, "with a stopped recorder");
    let r = recording::read(&out.join("run.mcap")).unwrap();
    let c = r.counters().unwrap().unwrap();
    assert!(
        c.states_lost + c.states_missed_at_start > 0,
        "the stop overflowed nothing: {c:?}"
    );
    // nothing vanished unseen: written + counted as lost = every state up to the last one
    // recorded (the recorder drained its buffer after SIGCONT, so that is the run's last)
    let last = r.states.last().map_or(0, |s| s.seq);
    assert_eq!(last, 299, "{c:?}");
    assert_eq!(
        c.states + c.states_lost + c.states_missed_at_start,
        last + 1,
        "{c:?}"
    );
    assert_eq!(r.states.len() as u64, c.states);
    // a replay refuses a recording with holes
    let o = controller(&["replay", "--run", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("the recorder lost"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn a_killed_recorder_never_disturbs_the_loop_and_leaves_a_readable_file() {
    let (domain, out) = scratch("rec-kill");
    let rec = start_recorder(&domain, &out, &["--flush-ms", "100"]);
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "100", "--period-ms", "20"],
        &[],
        &["--law", "gpc"],
    );
    std::thread::sleep(Duration::from_millis(1000));
    signal(&rec, libc::SIGKILL);
    let (po, co) = wait_pair(p, c);
    let _ = rec.wait_with_output();
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    assert_loop_undisturbed(&out, 100, "with a killed recorder");
    let r = recording::read(&out.join("run.mcap")).unwrap();
    assert!(r.cut.is_some(), "a killed recorder's file is marked cut");
    // flushed every 100 ms and killed after about 1 s (the pair starts within it)
    assert!(!r.states.is_empty(), "nothing of the first second on disk");
    for (i, s) in r.states.iter().enumerate() {
        assert_eq!(
            s.seq, i as u64,
            "the states on disk are the run's first, in order"
        );
    }
    let o = controller(&["replay", "--run", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--from trace"), "{err}");
    // the trace still replays
    let o = controller(&["replay", "--run", out.to_str().unwrap(), "--from", "trace"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The top-level records of an MCAP file: (opcode, offset of the opcode, offset past the end).
fn mcap_records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8; // the magic
    while pos + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((bytes[pos], pos, pos + 9 + len));
        pos += 9 + len;
    }
    out
}

#[test]
fn a_flipped_digit_in_a_chunk_is_refused_by_replay_with_one_line_and_exit_2() {
    // several chunks: one closed every 200 ms
    let out = recorded_cgpc_run("rec-crc", 60, &["--flush-ms", "200"]);
    let file = out.join("run.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let chunks: Vec<_> = mcap_records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    assert!(chunks.len() >= 2, "{} chunks", chunks.len());
    // one digit of a state's `"y":` value in the second chunk
    let (_, at, end) = chunks[1];
    let key = b"\"y\":";
    let i = at
        + bytes[at..end]
            .windows(key.len())
            .position(|w| w == key)
            .expect("a state in chunk 2")
        + key.len();
    let d = (i..end)
        .find(|&j| bytes[j].is_ascii_digit() && bytes[j] != b'0')
        .unwrap();
    bytes[d] = if bytes[d] == b'9' { b'8' } else { bytes[d] + 1 };
    std::fs::write(&file, &bytes).unwrap();

    let dir = out.to_str().unwrap();
    let o = controller(&["replay", "--run", dir]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(&format!(
            "{}: chunk 2 at byte {at} is damaged: saved CRC 0x",
            file.display()
        )) && err.contains(", computed 0x")
            && err.contains("--no-verify"),
        "{err}"
    );
    // told not to check, it replays (the flipped measurement and all), and says so
    let o = controller(&["replay", "--run", dir, "--no-verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("--no-verify") && err.contains("without checking its CRCs"),
        "{err}"
    );
    assert!(err.contains("run.mcap replayed with cgpc"), "{err}");
}

#[test]
fn bad_recorder_flags_get_one_line_and_exit_2_before_any_shared_memory() {
    let bin = integration_tests::observer_binary();
    for (args, needle) in [
        (
            vec!["--domain", "bad domain!", "--out", "/tmp/x.mcap"],
            "--domain",
        ),
        (
            vec!["--domain", "ok", "--out", "/nonexistent-dir/x.mcap"],
            "/nonexistent-dir",
        ),
        (
            vec!["--domain", "ok", "--out", "/tmp/x.mcap", "--poll-ms", "0"],
            "--poll-ms 0",
        ),
        (
            vec!["--domain", "ok", "--out", "/tmp/x.mcap", "--chunk-kib", "1"],
            "--chunk-kib 1",
        ),
    ] {
        let o = std::process::Command::new(bin)
            .arg("record")
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle) && err.trim().lines().count() == 1,
            "{args:?}: {err}"
        );
    }
}
