//! Safe among other users and after crashes: the clean-up command, squatted file names, a
//! small memory-lock limit, root and non-root runs one after the other, and another user
//! attacking every file of a live domain through a controller takeover. The tests that
//! need a second local user create one when running as root; they are `#[ignore]`d, and under
//! `--include-ignored` (the README's and CI's test command) fail with the reason without root. They run one at a time (they share the two CPUs).

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use integration_tests::*;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// A second local user for the tests (created once, as root): its name and uid. Without root
/// or `useradd` the test fails with the reason (the tests that need it are `#[ignore]`d).
fn other_user() -> (String, u32) {
    assert!(
        is_root(),
        "cannot run here: this test needs root to create a second local user"
    );
    let name = "pendrt-other";
    let id = |n: &str| -> Option<u32> {
        let o = Command::new("id").args(["-u", n]).output().ok()?;
        String::from_utf8_lossy(&o.stdout).trim().parse().ok()
    };
    if id(name).is_none() {
        let ok = Command::new("useradd")
            .args(["--system", "--no-create-home", "--shell", "/bin/sh", name])
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            ok,
            "cannot run here: useradd {name} failed (Debian: passwd)"
        );
    }
    let uid = id(name).expect("the second user's uid");
    (name.to_string(), uid)
}

/// Runs `cmd` (a shell line) as `user`.
fn as_user(user: &str, cmd: &str) -> Output {
    Command::new("runuser")
        .args(["-u", user, "--", "sh", "-c", cmd])
        .output()
        .expect("runuser")
}

fn chown_dir(dir: &Path, uid: u32) {
    std::fs::create_dir_all(dir).unwrap();
    let c = std::ffi::CString::new(dir.to_str().unwrap()).unwrap();
    // SAFETY: a valid C string path; gid unchanged (-1).
    unsafe { libc::chown(c.as_ptr(), uid, u32::MAX) };
}

#[test]
fn clean_removes_every_file_of_a_killed_pair_and_refuses_a_live_domain() {
    let _s = serial();
    let (domain, out) = scratch("clean");
    let (mut p, mut c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "0", "--period-ms", "50"],
        &[],
        &["--rejoin-timeout-s", "30"],
    );
    std::thread::sleep(Duration::from_secs(2));
    let during = runtime::transport::leftover_files(&domain);
    assert!(!during.is_empty(), "a running pair has files");
    // a live domain is refused, with the processes named
    let o = controller(&["clean", "--domain", &domain]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("in use by") && e.contains("pid"), "{e}");
    assert_eq!(
        runtime::transport::leftover_files(&domain).len(),
        during.len()
    );
    p.kill().unwrap();
    c.kill().unwrap();
    let _ = (p.wait(), c.wait());
    assert!(
        !runtime::transport::leftover_files(&domain).is_empty(),
        "SIGKILL leaves files"
    );
    let o = controller(&["clean", "--domain", &domain]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("removed "),
        "it prints what it removed: {text}"
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}

#[test]
#[ignore = "needs root to create a second local user"]
fn squatted_file_names_of_another_user_are_refused_in_time_with_the_path() {
    let _s = serial();
    let (user, _) = other_user();
    // the names a run of this domain creates in /dev/shm (the private root is out of reach)
    let (domain, out) = scratch("squat");
    let (mut p, mut c) = spawn_pair(&domain, &out, &["--cycles", "0"], &[], &[]);
    std::thread::sleep(Duration::from_secs(2));
    let names: Vec<String> = runtime::transport::leftover_files(&domain)
        .into_iter()
        .filter(|f| f.starts_with("/dev/shm"))
        .map(|f| f.display().to_string())
        .collect();
    p.kill().unwrap();
    c.kill().unwrap();
    let _ = (p.wait(), c.wait());
    let _ = controller(&["clean", "--domain", &domain]);
    assert!(!names.is_empty());
    for size in [0usize, 16] {
        let cmd: Vec<String> = names
            .iter()
            .map(|n| format!("head -c {size} /dev/zero > {n}"))
            .collect();
        let o = as_user(&user, &cmd.join(" && "));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let t = Instant::now();
        let (p, c) = spawn_pair(
            &domain,
            &out,
            &["--cycles", "5", "--peer-timeout-s", "3"],
            &[],
            &[],
        );
        let (po, co) = wait_pair(p, c);
        let took = t.elapsed();
        let l = logs(&po, &co);
        assert!(
            took < Duration::from_secs(5),
            "{size} B: took {took:?}\n{l}"
        );
        assert!(
            !po.status.success() && !co.status.success(),
            "{size} B:\n{l}"
        );
        assert!(
            l.contains("belongs to pendrt-other") && names.iter().any(|n| l.contains(n.as_str())),
            "{size} B: the line names the path and the owner\n{l}"
        );
        for n in &names {
            let _ = std::fs::remove_file(n);
        }
    }
}

/// Runs a short pair as `user` with `ulimit -l <memlock_kib>`, no priority flags.
fn pair_as(user: &str, uid: u32, domain: &str, tag: &str, memlock_kib: u64) -> (Output, String) {
    let (pb, cb) = binaries();
    let out = std::env::temp_dir().join(format!("pendulum-rt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    chown_dir(&out, uid);
    let o = out.display();
    let (pb, cb) = (pb.display(), cb.display());
    let cmd = format!(
        "ulimit -l {memlock_kib}; {cb} run --domain {domain} --out {o} --cycles 20 --period-ms 20 --priority 80 --cpu 1 2>{o}/c.err & {pb} --domain {domain} --out {o} --cycles 20 --period-ms 20 --priority 80 --cpu 0 2>{o}/p.err; p=$?; wait $!; c=$?; echo $p $c"
    );
    let r = as_user(user, &cmd);
    let err = format!(
        "{}\n{}",
        std::fs::read_to_string(out.join("p.err")).unwrap_or_default(),
        std::fs::read_to_string(out.join("c.err")).unwrap_or_default()
    );
    (r, err)
}

#[test]
#[ignore = "needs root to create a second local user"]
fn a_non_root_run_with_a_small_memlock_limit_completes_under_sched_other() {
    let _s = serial();
    let (user, uid) = other_user();
    let domain = format!("t{}-nonroot", std::process::id());
    let (r, err) = pair_as(&user, uid, &domain, "nonroot", 8192);
    let status = String::from_utf8_lossy(&r.stdout);
    assert_eq!(status.trim(), "0 0", "exit statuses\n{err}");
    assert!(
        err.contains("mlockall skipped"),
        "one warning per privilege\n{err}"
    );
    assert!(err.contains("SCHED_FIFO 80 refused"), "{err}");
}

#[test]
#[ignore = "needs root to create a second local user"]
fn root_then_non_root_and_non_root_then_root_on_one_domain_both_complete() {
    let _s = serial();
    let (user, uid) = other_user();
    let domain = format!("t{}-mixed", std::process::id());
    let root_run = |tag: &str| {
        let out = std::env::temp_dir().join(format!("pendulum-rt-{tag}-{}", std::process::id()));
        let (p, c) = spawn_pair(
            &domain,
            &out,
            &["--cycles", "20", "--period-ms", "20"],
            &[],
            &[],
        );
        let (po, co) = wait_pair(p, c);
        assert!(
            po.status.success() && co.status.success(),
            "{}",
            logs(&po, &co)
        );
    };
    root_run("mixed-root-1");
    let (r, err) = pair_as(&user, uid, &domain, "mixed-user-1", 1 << 20);
    assert_eq!(String::from_utf8_lossy(&r.stdout).trim(), "0 0", "{err}");
    root_run("mixed-root-2");
    let _ = Stdio::null();
}

/// The attacker's shell script (run as the other user): until `$STOP` exists, each round takes
/// every file of the domain (`/dev/shm/iox2.$DOMAIN.*`, and the paths in `$LIST`, which the
/// test refreshes: the private root's files the other user cannot list) and tries to open it
/// for writing, truncate it, overwrite it, unlink it, and replace it (rename a file of its own
/// over it, only over a file that exists and is not its own: a rename onto a name the pair
/// just removed creates a file of the attacker's, which is no breach); for a directory, to
/// create a file in it and to remove it. Files the attacker owns are skipped. No operation may
/// create the name it attacks (`dd conv=nocreat`, `rm` without `-f`): the pair
/// removes a dead node's files at a takeover, and a write that re-created such a name made a
/// file of the attacker's and was once counted as a breach (`ow`, `truncate`, `wr`, `rm -f`
/// on a vanished `.connection`). The rename is checked just before it runs; its window (the
/// pair removing the name between the check and the `rename(2)`) is microseconds. Prints
/// every success (`GOT <op> <path>`) and at the end `attempts N successes M`.
const ATTACK: &str = r#"
a=0; s=0
try() { a=$((a+1)); if "$@" 2>/dev/null; then s=$((s+1)); echo "GOT $*"; fi; }
# wr truncates (dd without notrunc), failing on a missing name; `truncate -c` is not used: it
# exits 0 on a name that does not exist (a name the pair removed after the loop saw it)
wr() { dd if=/dev/null of="$1" conv=nocreat status=none; }
rw() { dd if=/dev/null of="$1" conv=notrunc,nocreat status=none; }
ow() { dd if=/dev/urandom of="$1" bs=16 count=1 conv=notrunc,nocreat status=none; }
rp() { t="/dev/shm/.attack.$$"; echo x > "$t" || return 1; [ -e "$1" ] && [ ! -O "$1" ] && mv -f -T "$t" "$1"; r=$?; rm -f "$t"; return $r; }
mk() { true > "$1/attack.$$"; }
while [ ! -e "$STOP" ]; do
  for f in /dev/shm/iox2."$DOMAIN".* $(cat "$LIST" 2>/dev/null); do
    [ -e "$f" ] || [ -L "$f" ] || continue
    # a name the pair's process removed (a dead node's files) that this user's own rename
    # then created is this user's file, not the pair's: never counted as getting through
    [ -O "$f" ] && continue
    if [ -d "$f" ]; then
      try mk "$f"; try rmdir "$f"
    else
      try rw "$f"; try ow "$f"; try wr "$f"; try rm "$f"; try rp "$f"
    fi
  done
  sleep 0.05
done
echo "attempts $a successes $s"
"#;

#[test]
#[ignore = "needs root to create a second local user"]
fn another_user_cannot_touch_a_live_domain_and_a_replacement_controller_takes_over() {
    let _s = serial();
    assert!(
        is_root(),
        "this test needs root (it creates a second local user); run it as root"
    );
    let (user, _) = other_user();
    let (domain, out) = scratch("attack");
    let (c1o, c2o) = (out.join("c1"), out.join("c2"));
    for d in [&c1o, &c2o] {
        std::fs::create_dir_all(d).unwrap();
    }
    let (list, stop) = (out.join("targets"), out.join("stop"));
    std::fs::write(&list, "").unwrap();
    let (pb, cb) = binaries();
    let spawn = |bin: &Path, sub: &[&str], o: &Path, cpu: &str, args: &[&str]| {
        Command::new(bin)
            .args(sub)
            .args(["--domain", &domain, "--out", o.to_str().unwrap()])
            .args(["--cpu", cpu, "--priority", "80", "--period-ms", "20"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn")
    };
    let ctrl = |o: &Path| spawn(cb, &["run"], o, "1", &["--cycles", "0"]);
    let c1 = ctrl(&c1o);
    let p = spawn(
        pb,
        &[],
        &out,
        "0",
        &[
            "--cycles",
            "600",
            "--on-loss",
            "hold",
            "--controller-loss-ms",
            "300",
        ],
    );
    std::thread::sleep(Duration::from_secs(2));
    // every file and directory of the live domain, /dev/shm and the private root, refreshed
    // while the attack runs (the replacement controller makes new ones)
    let refresh = || {
        let mut paths: Vec<String> = runtime::transport::leftover_files(&domain)
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        if let Ok(root) = runtime::files::private_root() {
            paths.push(root.display().to_string().trim_end_matches('/').to_string());
        }
        let _ = std::fs::write(&list, paths.join("\n"));
    };
    refresh();
    let attacker = Command::new("runuser")
        .args(["-u", &user, "--", "sh", "-c", ATTACK])
        .env("DOMAIN", &domain)
        .env("LIST", &list)
        .env("STOP", &stop)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("runuser");
    std::thread::sleep(Duration::from_secs(2));
    refresh();
    // SAFETY: kill(2) on a child we own.
    unsafe { libc::kill(c1.id() as libc::pid_t, libc::SIGKILL) };
    let _ = c1.wait_with_output();
    std::thread::sleep(Duration::from_millis(500));
    let c2 = ctrl(&c2o);
    for _ in 0..10 {
        std::thread::sleep(Duration::from_millis(300));
        refresh();
    }
    // stopped before the pair ends: a write to a name the pair has just removed would create
    // a file of the attacker's (a squat for the next run, not the point here)
    std::fs::write(&stop, "").unwrap();
    let ao = attacker.wait_with_output().expect("attacker");
    let (po, co) = wait_pair(p, c2);
    let report = String::from_utf8_lossy(&ao.stdout).into_owned();
    let l = logs(&po, &co);
    let counts = report
        .lines()
        .find_map(|x| {
            let f: Vec<&str> = x.split_whitespace().collect();
            (f.len() == 4 && f[0] == "attempts")
                .then(|| (f[1].parse::<u64>().unwrap(), f[3].parse::<u64>().unwrap()))
        })
        .unwrap_or_else(|| panic!("no count from the attacker: {report}"));
    eprintln!(
        "attacker ({user}): {} attempts, {} got through",
        counts.0, counts.1
    );
    for g in report.lines().filter(|x| x.starts_with("GOT")).take(20) {
        eprintln!("  {g}");
    }
    assert!(counts.0 > 100, "the attack ran: {report}");
    let pj = read_json(&out.join("plant.json"));
    let s = &pj["info"]["supervisor"];
    eprintln!(
        "plant: exit {:?}, takeovers {}, controller losses {}",
        po.status.code(),
        s["takeovers"],
        s["controller_losses"]
    );
    assert_eq!(counts.1, 0, "the other user got through:\n{report}\n{l}");
    assert_eq!(
        po.status.code(),
        Some(0),
        "the plant ended under control\n{l}"
    );
    assert!(s["takeovers"].as_u64() >= Some(1), "{s}\n{l}");
    let text = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    let (h, rows) = parse_csv(&text);
    let col = |n: &str| h.iter().position(|c| c == n).expect(n);
    let last = rows.last().expect("a trace row");
    assert!(
        (last[col("theta")] - last[col("r")]).abs() < 0.02,
        "the pendulum is balanced at the end: theta {} r {}\n{l}",
        last[col("theta")],
        last[col("r")]
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}

#[test]
#[ignore = "needs root for a mount namespace with a small /dev/shm"]
fn a_dev_shm_too_small_is_refused_before_any_segment_with_need_and_free() {
    let _s = serial();
    assert!(
        is_root(),
        "this test needs root (unshare -m, mount); run it as root"
    );
    let (pb, cb) = binaries();
    let (domain, out) = scratch("shm64");
    let o = out.display();
    let (pb, cb) = (pb.display(), cb.display());
    // each process alone, then the listing of that /dev/shm (hidden from the rest of the
    // machine: a private mount namespace)
    let script = format!(
        "mount -t tmpfs -o size=64k tmpfs /dev/shm || exit 9; \
         timeout 20 {pb} --domain {domain} --out {o}/p --cycles 50 --period-ms 20 --priority 80 --cpu 0 --peer-timeout-s 3 2>{o}/p.err; echo plant $?; \
         timeout 20 {cb} run --domain {domain} --out {o}/c --cycles 0 --period-ms 20 --priority 80 --cpu 1 --peer-timeout-s 3 2>{o}/c.err; echo controller $?; \
         echo files $(ls -A /dev/shm | wc -l)"
    );
    let r = Command::new("timeout")
        .args(["60", "unshare", "-m", "sh", "-c", &script])
        .output()
        .expect("unshare");
    let text = String::from_utf8_lossy(&r.stdout).into_owned();
    let err = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    let (pe, ce) = (err("p.err"), err("c.err"));
    let all = format!("{text}\n--- plant ---\n{pe}\n--- controller ---\n{ce}");
    eprintln!("{all}");
    assert!(text.contains("plant 2"), "the plant exits 2\n{all}");
    assert!(
        text.contains("controller 2"),
        "the controller exits 2\n{all}"
    );
    assert!(text.contains("files 0"), "nothing left in /dev/shm\n{all}");
    for (who, e) in [("plant-proc", &pe), ("controller-proc", &ce)] {
        assert_eq!(e.lines().count(), 1, "{who}: one line\n{all}");
        assert!(
            e.starts_with(&format!("{who}: error: /dev/shm is too small"))
                && e.contains("needs 196 KiB")
                && e.contains("64 KiB are free"),
            "{who}: names the need and the free space\n{all}"
        );
    }
}

#[test]
fn the_shm_need_covers_a_running_pair() {
    let _s = serial();
    let (domain, out) = scratch("shmneed");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "100", "--period-ms", "20"],
        &[],
        &[],
    );
    std::thread::sleep(Duration::from_secs(1));
    let used = runtime::shm::domain_allocated_bytes(&domain);
    let files = runtime::transport::leftover_files(&domain)
        .iter()
        .filter(|f| f.starts_with("/dev/shm"))
        .count();
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );
    let need = runtime::shm::need_bytes();
    eprintln!(
        "a running pair: {files} files in /dev/shm, {} KiB allocated; one process's computed need {} KiB",
        used / 1024,
        need / 1024
    );
    assert_eq!(files, 11, "the files the formula counts (runtime::shm)");
    assert!(need >= used, "need {need} < the pair's {used} bytes");
    assert!(
        need <= used + 16 * 1024,
        "need {need} is more than 16 KiB above the pair's {used} bytes"
    );
}
