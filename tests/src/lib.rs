//! Helpers of the two-process integration tests: build the release binaries, run the plant and
//! the controller pinned to their CPUs in a private iceoryx2 domain, and read the results.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;

/// Paths of the two binaries, built once per test process with `cargo build --release`.
pub fn binaries() -> &'static (PathBuf, PathBuf) {
    static BINS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    BINS.get_or_init(|| {
        let root = workspace_root();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(&root)
            .args([
                "build",
                "--release",
                "-q",
                "-p",
                "plant-proc",
                "-p",
                "controller-proc",
                // the set scripts/run.sh builds (one feature unification for all), with the
                // launcher that `controller-proc replay` and `completions` run
                "-p",
                "observer",
                "-p",
                "analysis",
                "-p",
                "launcher",
            ])
            .status()
            .expect("running cargo build");
        assert!(
            status.success(),
            "cargo build --release of the binaries failed"
        );
        let dir = target_dir().join("release");
        (dir.join("plant-proc"), dir.join("controller-proc"))
    })
}

/// Path of `pendulum-observe` (the recorder and the live monitor), built once per test
/// process with `cargo build --release -p observer`.
pub fn observer_binary() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(workspace_root())
            .args(["build", "--release", "-q", "-p", "observer"])
            .status()
            .expect("running cargo build");
        assert!(status.success(), "cargo build --release -p observer failed");
        target_dir().join("release").join("pendulum-observe")
    })
}

/// The workspace root (this crate lives in `<root>/tests`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The cargo target directory.
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
}

/// A unique iceoryx2 domain and output directory for one test.
pub fn scratch(tag: &str) -> (String, PathBuf) {
    let domain = format!("t{}-{tag}", std::process::id());
    let dir = std::env::temp_dir().join(format!("pendulum-rt-{domain}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    (domain, dir)
}

/// Starts the plant and the controller (plant on CPU 0, controller on CPU 1, SCHED_FIFO 80
/// when permitted) with the given extra flags.
pub fn spawn_pair(
    domain: &str,
    out: &Path,
    common: &[&str],
    plant: &[&str],
    ctrl: &[&str],
) -> (Child, Child) {
    spawn_pair_wrapped(&[], &[], domain, out, common, plant, ctrl)
}

/// [`spawn_pair`], each process started through a wrapper command (e.g. `strace -o FILE`):
/// `plant_wrap` and `ctrl_wrap` are the wrapper's program and arguments (empty: none).
pub fn spawn_pair_wrapped(
    plant_wrap: &[&str],
    ctrl_wrap: &[&str],
    domain: &str,
    out: &Path,
    common: &[&str],
    plant: &[&str],
    ctrl: &[&str],
) -> (Child, Child) {
    let (pb, cb) = binaries();
    let command = |wrap: &[&str], bin: &Path| match wrap.split_first() {
        Some((prog, args)) => {
            let mut c = Command::new(prog);
            c.args(args).arg(bin);
            c
        }
        None => Command::new(bin),
    };
    let base = [
        "--domain",
        domain,
        "--out",
        out.to_str().expect("utf-8 path"),
        "--priority",
        "80",
    ];
    let spawn = |wrap: &[&str], bin: &Path, sub: &[&str], cpu: &str, own: &[&str]| {
        command(wrap, bin)
            .args(sub)
            .args(base)
            .args(["--cpu", cpu])
            .args(common)
            .args(own)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {}: {e}", bin.display()))
    };
    // the controller first: it waits for the plant
    let c = spawn(ctrl_wrap, cb, &["run"], "1", ctrl);
    let p = spawn(plant_wrap, pb, &[], "0", plant);
    (p, c)
}

/// Starts `pendulum-observe record --domain DOMAIN --out OUT/run.mcap --run-dir OUT` with
/// `extra` flags, as scripts/run.sh does, and returns once it is subscribed (its file exists).
pub fn start_recorder(domain: &str, out: &Path, extra: &[&str]) -> Child {
    // the pair's binaries first: a build after the recorder started would eat its --wait-s
    let _ = binaries();
    let file = out.join("run.mcap");
    let _ = std::fs::remove_file(&file);
    let mut child = Command::new(observer_binary())
        .args(["record", "--domain", domain, "--out"])
        .arg(&file)
        .arg("--run-dir")
        .arg(out)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn pendulum-observe record");
    let t0 = std::time::Instant::now();
    while !file.exists() {
        if let Ok(Some(st)) = child.try_wait() {
            let o = child.wait_with_output().expect("recorder output");
            panic!(
                "the recorder exited {st} before it was ready: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(20),
            "the recorder did not create {} within 20 s",
            file.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child
}

/// Sends SIGTERM to `child` (as scripts/run.sh stops the recorder) and waits for its output.
pub fn terminate(child: Child) -> Output {
    // SAFETY: kill(2) with a pid we spawned and have not reaped (it may have exited: then the
    // call fails harmlessly with ESRCH or hits the zombie).
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    child.wait_with_output().expect("child output")
}

/// Waits for both and returns their outputs (plant, controller).
pub fn wait_pair(p: Child, c: Child) -> (Output, Output) {
    let po = p.wait_with_output().expect("plant output");
    let co = c.wait_with_output().expect("controller output");
    (po, co)
}

/// Both processes' stderr, for failure messages.
pub fn logs(p: &Output, c: &Output) -> String {
    format!(
        "--- plant (status {:?}) ---\n{}\n--- controller (status {:?}) ---\n{}",
        p.status.code(),
        String::from_utf8_lossy(&p.stderr),
        c.status.code(),
        String::from_utf8_lossy(&c.stderr)
    )
}

/// Runs `controller-proc` with `args` and returns its output.
pub fn controller(args: &[&str]) -> Output {
    Command::new(&binaries().1)
        .args(args)
        .output()
        .expect("run controller-proc")
}

/// Parses a CSV with a header into (header, rows of f64), with the project's one reader of
/// trace.csv ([`runtime::trace::Table`]); a malformed file fails the test with its line.
pub fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = runtime::trace::Table::parse(text, "trace.csv").unwrap_or_else(|e| panic!("{e:#}"));
    (t.header, t.rows)
}

/// Reads and parses a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// Asserts that the kernel counted no read or write system call, and no byte read or written,
/// on a loop thread over its loop: `a` is a process's `loop_thread` object (`plant.json`,
/// `controller.json`) or `rt_thread.<process>` of `report.json` (`runtime::activity`).
pub fn assert_loop_thread_did_no_io(what: &str, a: &serde_json::Value) {
    assert!(a.is_object(), "{what}: no loop-thread counters");
    for k in [
        "write_syscalls",
        "bytes_written",
        "read_syscalls",
        "bytes_read",
    ] {
        assert_eq!(a[k].as_u64(), Some(0), "{what}: loop thread {k}: {a}");
    }
}

/// Runs `args` as root (directly, or through `sudo -n`); the error carries stderr.
pub fn as_root(args: &[&str], cwd: &Path) -> Result<(), String> {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { geteuid() } == 0;
    let mut c = if root {
        Command::new(args[0])
    } else {
        let mut c = Command::new("sudo");
        c.arg("-n").arg(args[0]);
        c
    };
    let o = c
        .args(&args[1..])
        .current_dir(cwd)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output()
        .map_err(|e| format!("{}: {e}", args[0]))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

unsafe extern "C" {
    fn geteuid() -> u32;
}

/// Makes sure `cmd` is on the PATH: else installs the Debian package `pkg` with apt-get (as
/// root or through `sudo -n`), as the tests' documented set-up does, so that the README's test
/// command needs nothing installed by hand. The error says what to install.
pub fn ensure_installed(cmd: &str, pkg: &str) -> Result<(), String> {
    let on_path = || {
        Command::new("sh")
            .args(["-c", &format!("command -v {cmd}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if on_path() {
        return Ok(());
    }
    let tmp = std::env::temp_dir();
    as_root(&["apt-get", "update", "-qq"], &tmp)
        .and_then(|()| {
            as_root(
                &["apt-get", "install", "-y", "-qq", "--no-install-recommends", pkg],
                &tmp,
            )
        })
        .map_err(|e| format!("{cmd} is not installed and installing {pkg} failed ({e}); install it by hand: apt-get install {pkg}"))?;
    if on_path() {
        Ok(())
    } else {
        Err(format!(
            "{pkg} installed, but {cmd} is still not on the PATH"
        ))
    }
}
