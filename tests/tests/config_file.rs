//! `--config FILE.toml`: both processes read their flags from a file (top-level keys for
//! both, [plant] and [controller] tables), the command line overrides it, every run directory
//! gets the resolved config.toml, and a run started from that file is the same run again.

use std::process::{Command, Stdio};

use integration_tests::{binaries, controller, logs, scratch, spawn_pair, wait_pair};

/// Starts `bin sub --config cfg --domain domain --out out extra…`, its output captured.
fn start(
    bin: &std::path::Path,
    sub: &[&str],
    cfg: &std::path::Path,
    domain: &str,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Child {
    Command::new(bin)
        .args(sub)
        .args(["--config", cfg.to_str().unwrap()])
        .args(["--domain", domain, "--out", out.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

#[test]
fn a_run_started_from_its_config_toml_is_the_same_run_again() {
    let (domain, out) = scratch("cfg-a");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "40", "--period-ms", "20"],
        &["--theta0", "0.1", "--torque-deadline-ms", "15"],
        &["--law", "gpc", "--scenario", "ramp"],
    );
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    assert!(
        controller(&["report", "--out", out.to_str().unwrap()])
            .status
            .success()
    );
    let cfg = out.join("config.toml");
    let text = std::fs::read_to_string(&cfg).expect("config.toml");
    assert!(
        text.contains("[plant]") && text.contains("[controller]"),
        "{text}"
    );
    assert!(
        text.contains("law = \"gpc\"")
            && text.contains("theta0 = 0.1\n")
            && text.contains("period-ms = 20.0\n"),
        "{text}"
    );

    // again, from the file alone (a new domain and output directory on the command line)
    let (domain2, out2) = scratch("cfg-b");
    let (pb, cb) = binaries();
    let c2 = start(cb, &["run"], &cfg, &domain2, &out2, &[]);
    let p2 = start(pb, &[], &cfg, &domain2, &out2, &[]);
    let (po2, co2) = wait_pair(p2, c2);
    assert!(
        po2.status.success() && co2.status.success(),
        "{}",
        logs(&po2, &co2)
    );
    let trace = |d: &std::path::Path| std::fs::read_to_string(d.join("trace.csv")).unwrap();
    let (t1, t2) = (trace(&out), trace(&out2));
    assert_eq!(t1.lines().count(), 41);
    // the same closed loop, row for row, up to the first cycle whose timing differed (a missed
    // deadline or a lost controller in either run: the columns miss and lost)
    let timed = |l: &str| {
        let f: Vec<&str> = l.split(',').collect();
        f[f.len() - 3] == "1" || f[f.len() - 2] == "1"
    };
    let mut same = 0;
    for (a, b) in t1.lines().zip(t2.lines()) {
        if timed(a) || timed(b) {
            break;
        }
        assert_eq!(a, b, "the rerun from config.toml differs at row {same}");
        same += 1;
    }
    assert!(same > 20, "only {same} rows before a miss: rerun the test");
}

#[test]
fn a_bad_key_or_value_in_the_config_file_is_one_line_and_status_2() {
    let (_, dir) = scratch("cfg-bad");
    for (text, needle) in [
        ("nope = 1\n", "nope"),
        ("[plant]\nperiod-ms = \"fast\"\n", "period-ms"),
        ("[plant]\ncycles = [1, [2]]\n", "cycles"),
    ] {
        let f = dir.join("bad.toml");
        std::fs::write(&f, text).unwrap();
        let o = Command::new(&binaries().0)
            .args([
                "--config",
                f.to_str().unwrap(),
                "--check",
                "--out",
                dir.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
    }
}

#[test]
fn the_command_line_overrides_the_config_file() {
    let (domain, out) = scratch("cfg-over");
    let f = out.join("c.toml");
    std::fs::write(
        &f,
        "period-ms = 20\ncycles = 10\n[controller]\nlaw = \"gpc\"\n",
    )
    .unwrap();
    let (pb, cb) = binaries();
    let c = start(
        cb,
        &["run"],
        &f,
        &domain,
        &out,
        &["--cycles", "12", "--law", "ppid"],
    );
    let p = start(pb, &[], &f, &domain, &out, &["--cycles", "12"]);
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    let cj = runtime::report::ControllerReport::load(&out.join("controller.json")).unwrap();
    assert_eq!(cj.info.law, "ppid", "the command line's --law wins");
    assert_eq!(cj.counters.cycles, 12, "the command line's --cycles wins");
    assert_eq!(
        cj.info.period_ns, 20_000_000,
        "the file's period-ms is used"
    );
}
