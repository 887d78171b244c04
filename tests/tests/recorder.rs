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
    // every message of the run validates against its channel's schema as the file carries
    // it (the one generated from the message types), which `{}` does not
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut validators = std::collections::BTreeMap::new();
    let mut counted = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        let topic = m.channel.topic.clone();
        assert_eq!(m.channel.message_encoding, "json", "{topic}");
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema", "{topic}");
        let channel = recording::CHANNELS
            .iter()
            .find(|c| c.topic == topic)
            .expect("one of the three channels");
        assert_eq!(schema.name, channel.schema_name);
        let text = std::str::from_utf8(&schema.data).unwrap();
        assert_eq!(text, channel.schema(), "{topic}: the schema in the file");
        let v = validators.entry(topic.clone()).or_insert_with(|| {
            let s: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
            let v = jsonschema::validator_for(&s).expect("a valid JSON Schema");
            assert!(
                !v.is_valid(&serde_json::json!({})),
                "{topic}: {{}} validates"
            );
            v
        });
        let msg: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let errors: Vec<String> = v.iter_errors(&msg).map(|e| e.to_string()).collect();
        assert!(errors.is_empty(), "{topic}: {msg}: {errors:?}");
        // the 64-bit ids as decimal strings (JavaScript's numbers would round them)
        if topic != recording::TIMING_TOPIC {
            assert!(msg["incarnation"].is_string(), "{topic}: {msg}");
        }
        *counted.entry(topic).or_default() += 1;
    }
    assert_eq!(counted[recording::STATE_TOPIC], r.states.len());
    assert_eq!(counted[recording::TORQUE_TOPIC], r.torques.len());
    assert_eq!(counted[recording::TIMING_TOPIC], r.timings.len());
    // the ids read back exact
    let inc: u64 = serde_json::from_slice::<serde_json::Value>(
        &mcap::MessageStream::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .data,
    )
    .unwrap()["incarnation"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(inc, r.states[0].incarnation);
    assert_eq!(
        r.message_version().unwrap(),
        recording::MESSAGE_VERSION,
        "the version in the metadata"
    );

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

/// The chunk records of a run.mcap (opcode 0x06): (opcode, offset, end).
fn chunks_of(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    mcap_records(bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect()
}

/// Replay of a run directory whose chunk 2 (at byte `at` of `file`) is damaged: refused with
/// one line naming the chunk, exit 2; with `--no-verify` it replays and says it did not check.
fn replay_refuses_chunk_2(out: &std::path::Path, file: &std::path::Path, at: usize, crc: bool) {
    let dir = out.to_str().unwrap();
    let o = controller(&["replay", "--run", dir]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(&format!(
            "{}: chunk 2 at byte {at} is damaged",
            file.display()
        )) && err.contains("--no-verify"),
        "{err}"
    );
    if crc {
        assert!(
            err.contains(": saved CRC 0x") && err.contains(", computed 0x"),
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
}

#[test]
fn a_flipped_digit_in_a_chunk_is_refused_by_replay_with_one_line_and_exit_2() {
    // several uncompressed chunks (one closed every 200 ms), so that a digit can be flipped
    let out = recorded_cgpc_run("rec-crc", 60, &["--flush-ms", "200", "--no-compress"]);
    let file = out.join("run.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let chunks = chunks_of(&bytes);
    assert!(chunks.len() >= 2, "{} chunks", chunks.len());
    // one nonzero digit of a state's `"y":` value in the second chunk
    let (_, at, end) = chunks[1];
    let key = b"\"y\":";
    let d = (at..end - key.len())
        .filter(|&j| &bytes[j..j + key.len()] == key)
        .find_map(|j| {
            (j + key.len()..end)
                .take_while(|&v| !matches!(bytes[v], b',' | b'}'))
                .find(|&v| bytes[v].is_ascii_digit() && bytes[v] != b'0')
        })
        .expect("a nonzero y value in chunk 2");
    bytes[d] = if bytes[d] == b'9' { b'8' } else { bytes[d] + 1 };
    std::fs::write(&file, &bytes).unwrap();
    replay_refuses_chunk_2(&out, &file, at, true);
}

#[test]
fn a_flipped_byte_in_a_compressed_chunk_is_refused_by_replay() {
    // the recorder's default: zstd chunks, several of them
    let out = recorded_cgpc_run("rec-zcrc", 60, &["--flush-ms", "200"]);
    let file = out.join("run.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let chunks = chunks_of(&bytes);
    assert!(chunks.len() >= 2, "{} chunks", chunks.len());
    let (_, at, end) = chunks[1];
    // the chunk says its compression (a length-prefixed string after the header fields)
    assert!(
        bytes[at..end].windows(4).any(|w| w == b"zstd"),
        "chunk 2 is not zstd-compressed"
    );
    // a bit in the compressed records, two thirds in
    let i = at + (end - at) * 2 / 3;
    bytes[i] ^= 0x10;
    std::fs::write(&file, &bytes).unwrap();
    replay_refuses_chunk_2(&out, &file, at, false);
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
