//! `pendulum-observe serve` for real: a live pair, its recorder and the Foxglove WebSocket
//! server, and a real client of the protocol, `@foxglove/ws-protocol` (Foxglove's own npm
//! package) under node, running `tests/js/foxglove_client.cjs`. The client sees the three
//! channels advertised with run.mcap's schemas, and receives every cycle's state, torque and
//! timing, byte for byte the messages run.mcap holds; a second client, SIGSTOPped for the
//! whole run, and a third, SIGKILLed in the middle of it, cost the loop nothing and the first
//! client nothing.
//!
//! Needs node and npm and the npm registry: the packages are installed once into
//! `<target>/tools/node-foxglove` (by `.ci/run`, or by this test). On a machine without them
//! the test fails with the reason; it is `#[ignore]`d so that a plain `cargo test` does not
//! need them, and runs under `--include-ignored` (the README's and CI's test command).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use integration_tests::{
    logs, observer_binary, read_json, scratch, spawn_pair, start_recorder, target_dir, terminate,
    wait_pair, workspace_root,
};

/// The npm packages of the client, at the versions this test was written against.
const PACKAGES: [&str; 2] = ["@foxglove/ws-protocol@0.8.0", "ws@8.23.4"];

/// `<target>/tools/node-foxglove/node_modules`, with the packages installed (by npm, once).
fn node_modules() -> Result<PathBuf, String> {
    let root = target_dir().join("tools/node-foxglove");
    let modules = root.join("node_modules");
    if modules.join("@foxglove/ws-protocol/package.json").exists()
        && modules.join("ws/package.json").exists()
    {
        return Ok(modules);
    }
    std::fs::create_dir_all(&root).map_err(|e| format!("{}: {e}", root.display()))?;
    let o = Command::new("npm")
        .args(["install", "--no-audit", "--no-fund", "--prefix"])
        .arg(&root)
        .args(PACKAGES)
        .output()
        .map_err(|e| format!("npm: {e} (install node and npm: apt-get install nodejs npm)"))?;
    if !o.status.success() {
        return Err(format!(
            "npm install {} failed: {}",
            PACKAGES.join(" "),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    Ok(modules)
}

/// A node client: its lines (stdout) arrive on a channel as they are printed.
struct Client {
    child: Child,
    lines: mpsc::Receiver<String>,
    got: Vec<String>,
}

impl Client {
    fn start(modules: &Path, url: &str) -> Self {
        let mut child = Command::new("node")
            .arg(workspace_root().join("tests/js/foxglove_client.cjs"))
            .arg(url)
            .env("NODE_PATH", modules)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("node (install nodejs)");
        let out = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            lines,
            got: Vec::new(),
        }
    }

    /// Waits (at most `timeout`) for a line starting with `prefix`; every line is kept.
    fn wait_for(&mut self, prefix: &str, timeout: Duration) -> Option<String> {
        let end = Instant::now() + timeout;
        loop {
            let left = end.checked_duration_since(Instant::now())?;
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let hit = l.starts_with(prefix);
                    self.got.push(l.clone());
                    if hit {
                        return Some(l);
                    }
                }
                Err(_) => return None,
            }
        }
    }

    fn stderr(mut self) -> String {
        let _ = self.child.kill();
        let o = self.child.wait_with_output().expect("client output");
        String::from_utf8_lossy(&o.stderr).into_owned()
    }
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) with the pid of a child we spawned and have not reaped.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, sig) }, 0);
}

/// A TCP port free on the loopback address now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
#[ignore = "needs node and npm with the npm registry (the test installs @foxglove/ws-protocol)"]
fn a_foxglove_client_receives_every_cycle_as_run_mcap_holds_it() {
    const TEST: &str = "foxglove serve";
    let modules = node_modules().unwrap_or_else(|e| panic!("{TEST}: {e}"));
    let (domain, out) = scratch("serve");
    let port = free_port().to_string();
    // the server first: it serves the channels before the pair is there
    let server = Command::new(observer_binary())
        .args(["serve", "--domain", &domain, "--port", &port])
        .args(["--linger-s", "1", "--backlog", "16"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn pendulum-observe serve");
    let url = format!("ws://127.0.0.1:{port}");
    // the clients connect and subscribe (a refused connection: the server is not up yet)
    let connect = |what: &str| {
        let t0 = Instant::now();
        loop {
            let mut c = Client::start(&modules, &url);
            if c.wait_for("subscribed\t", Duration::from_secs(5)).is_some() {
                return c;
            }
            let err = c.stderr();
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "{TEST}: the {what} client did not subscribe within 30 s: {err}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    let mut client = connect("reading");
    let stalled = connect("stalled");
    signal(stalled.child.id(), libc::SIGSTOP);
    let killed = connect("killed");

    // the subprotocol the SDK's server speaks (foxglove.websocket.v1 under its new name)
    assert!(
        client.got.iter().any(|l| l == "open\tfoxglove.sdk.v1"),
        "{TEST}: {:?}",
        client.got
    );
    // the channels as advertised: run.mcap's topics, schemas and encoding
    let adv = client
        .got
        .iter()
        .find_map(|l| l.strip_prefix("advertise\t"))
        .expect("advertise");
    let adv: serde_json::Value = serde_json::from_str(adv).unwrap();
    let adv = adv.as_array().unwrap();
    assert_eq!(adv.len(), 3, "{TEST}: {adv:?}");
    for c in recording::CHANNELS {
        let a = adv
            .iter()
            .find(|a| a["topic"] == c.topic)
            .unwrap_or_else(|| panic!("{TEST}: {} not advertised: {adv:?}", c.topic));
        assert_eq!(a["encoding"], "json", "{a}");
        assert_eq!(a["schemaName"], c.schema_name, "{a}");
        assert_eq!(a["schemaEncoding"], "jsonschema", "{a}");
        assert_eq!(a["schema"].as_str(), Some(c.schema().as_str()), "{a}");
    }

    // a recorded run of 100 cycles at 20 ms
    let rec = start_recorder(&domain, &out, &[]);
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "100", "--period-ms", "20"],
        &["--theta0", "0.1"],
        &["--law", "cgpc"],
    );
    // a client killed mid-run (its connection dropped without a close)
    std::thread::sleep(Duration::from_millis(800));
    signal(killed.child.id(), libc::SIGKILL);
    let _ = killed.stderr();
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{TEST}: {}",
        logs(&po, &co)
    );
    let ro = terminate(rec);
    assert!(
        ro.status.success(),
        "{}",
        String::from_utf8_lossy(&ro.stderr)
    );
    // the server ends --linger-s after the pair left, which closes the connection
    let closed = client.wait_for("close\t", Duration::from_secs(20));
    let so = server.wait_with_output().unwrap();
    let serr = String::from_utf8_lossy(&so.stderr).into_owned();
    assert!(so.status.success(), "{TEST}: the server: {serr}");
    assert!(closed.is_some(), "{TEST}: no close; server: {serr}");
    signal(stalled.child.id(), libc::SIGKILL);
    let _ = stalled.stderr();

    // the loop was undisturbed by the server and the stalled client
    let pj = read_json(&out.join("plant.json"));
    let pc = &pj["counters"];
    assert_eq!(pc["cycles"], 100, "{TEST}: {pc}");
    for k in ["lost_samples", "rejected_samples", "controller_losses"] {
        assert_eq!(pc[k], 0, "{TEST}: {k} in {pc}");
    }

    // every message of run.mcap, byte for byte, in order per topic, and nothing else
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut want: std::collections::BTreeMap<String, Vec<(u64, String)>> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        want.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, String::from_utf8(m.data.into_owned()).unwrap()));
    }
    let mut got: std::collections::BTreeMap<String, Vec<(u64, String)>> = Default::default();
    for l in client
        .got
        .iter()
        .filter_map(|l| l.strip_prefix("message\t"))
    {
        let mut f = l.splitn(3, '\t');
        let (topic, t, data) = (f.next().unwrap(), f.next().unwrap(), f.next().unwrap());
        got.entry(topic.to_string())
            .or_default()
            .push((t.parse().unwrap(), data.to_string()));
    }
    assert_eq!(want.len(), 3, "{TEST}: run.mcap topics {:?}", want.keys());
    assert_eq!(want["/pendulum/state"].len(), 100, "{TEST}");
    for (topic, w) in &want {
        let g = got.get(topic).map(Vec::as_slice).unwrap_or(&[]);
        assert_eq!(
            g.len(),
            w.len(),
            "{TEST}: {topic}: {} received, run.mcap has {}; server: {serr}",
            g.len(),
            w.len()
        );
        for (i, ((gt, gd), (wt, wd))) in g.iter().zip(w).enumerate() {
            assert_eq!(gd, wd, "{TEST}: {topic} message {i}");
            // both log times are publish_ns on Unix time, each offset read at its start
            let d = gt.abs_diff(*wt);
            assert!(
                d < 50_000_000,
                "{TEST}: {topic} message {i}: log times {gt} {wt}"
            );
        }
    }
    assert!(
        serr.contains("100 states") && serr.contains("lost 0 states and 0 torques"),
        "{TEST}: {serr}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_serve_flags_get_one_line_and_exit_2_before_any_port_or_shared_memory() {
    let bin = observer_binary();
    for (args, needle) in [
        (vec!["--domain", "bad domain!"], "bad domain!"),
        (
            vec!["--domain", "d", "--host", "localhost:1"],
            "--host localhost:1",
        ),
        (vec!["--domain", "d", "--poll-ms", "0"], "--poll-ms 0"),
        (vec!["--domain", "d", "--backlog", "0"], "--backlog 0"),
    ] {
        let o = Command::new(bin).arg("serve").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // a port in use: refused with one line naming it
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port().to_string();
    let o = Command::new(bin)
        .args(["serve", "--domain", "tbusy", "--port", &port])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("--port {port}: cannot listen")),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}
