//! A full disk loses nothing of a run: the results' space is reserved before the loop (the
//! recorder's share too), a results directory too small for them is refused with one line
//! before any shared memory is touched, and a disk filled during the run by someone else
//! still gets every file whole. The run directory is a small tmpfs mounted for the test, so
//! these tests need root (`#[ignore]`d otherwise; CI runs them with `--include-ignored` as
//! root, and without root they fail saying so).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use integration_tests::*;

static SERIAL: Mutex<()> = Mutex::new(());

/// A tmpfs of `size` (mount's syntax: `64k`, `3m`) on a fresh directory, unmounted on drop.
struct SmallDisk {
    dir: PathBuf,
}

impl SmallDisk {
    fn new(tag: &str, size: &str) -> Self {
        // SAFETY: geteuid has no preconditions.
        assert!(
            unsafe { libc::geteuid() } == 0,
            "this test needs root (it mounts a {size} tmpfs as the run directory)"
        );
        let dir =
            std::env::temp_dir().join(format!("pendulum-rt-disk-{tag}-{}", std::process::id()));
        let _ = Command::new("umount").arg(&dir).status();
        std::fs::create_dir_all(&dir).unwrap();
        let ok = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={size},mode=0755"),
                "tmpfs",
            ])
            .arg(&dir)
            .status()
            .expect("mount");
        assert!(ok.success(), "mount -t tmpfs -o size={size} failed");
        Self { dir }
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.dir).status();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Fills the file system of `dir` to the last byte (a file of zeros); returns its size.
fn fill(dir: &Path) -> u64 {
    let mut f = std::fs::File::create(dir.join("filler")).unwrap();
    let block = vec![0u8; 4096];
    let mut n = 0u64;
    loop {
        match f.write(&block) {
            Ok(0) => break,
            Ok(k) => n += k as u64,
            Err(e) => {
                assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
                break;
            }
        }
    }
    let _ = f.flush();
    n
}

#[test]
#[ignore = "needs root: mounts a 64 KiB tmpfs as the run directory"]
fn a_run_directory_too_small_for_the_results_is_refused_in_one_line_before_shared_memory() {
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let disk = SmallDisk::new("small", "64k");
    let (domain, _) = scratch("full-small");
    let (pb, cb) = binaries();
    let out = disk.dir.to_str().unwrap();
    for (bin, sub) in [(pb, &[][..]), (cb, &["run"][..])] {
        for check in [true, false] {
            let mut c = Command::new(bin);
            c.args(sub)
                .args(["--domain", &domain, "--out", out, "--cycles", "3000"]);
            if check {
                c.arg("--check");
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{bin:?} {sub:?} check={check}: {err}"
            );
            assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
            assert!(
                err.contains("results need up to") && err.contains("KiB free"),
                "{err}"
            );
        }
    }
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "shared memory was touched: {left:?}");
    let files: Vec<_> = std::fs::read_dir(&disk.dir).unwrap().flatten().collect();
    assert!(files.is_empty(), "a refused reservation left {files:?}");
}

/// The disk fills up mid-run (another writer takes every free byte): the plant's, the
/// controller's and the recorder's files were reserved before the loop, so each is written
/// whole; the recorder, which writes as it goes, stays inside its reservation.
#[test]
#[ignore = "needs root: mounts a 4 MiB tmpfs as the run directory"]
fn a_disk_filled_during_the_run_still_gets_every_results_file_whole() {
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let disk = SmallDisk::new("fill", "4m");
    let (domain, _) = scratch("full-fill");
    let out = disk.dir.clone();
    let rec = start_recorder(&domain, &out, &["--expect-cycles", "100"]);
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "100", "--period-ms", "20"],
        &[],
        &[],
    );
    std::thread::sleep(std::time::Duration::from_millis(700));
    let filled = fill(&disk.dir);
    eprintln!("filled the disk with {filled} bytes during the run");
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    let ro = terminate(rec);
    let rerr = String::from_utf8_lossy(&ro.stderr);
    assert!(po.status.success() && co.status.success(), "{logs}");
    assert!(ro.status.success(), "recorder: {rerr}");
    // `fill` wrote until ENOSPC: the disk was full while the loop ran (the reservations not
    // used are returned when the files are written, so it is not full any more)
    assert!(
        filled > 0,
        "nothing could be written: the disk was full before the run"
    );
    let pj = read_json(&out.join("plant.json"));
    let cj = read_json(&out.join("controller.json"));
    assert_eq!(pj["counters"]["cycles"], 100);
    assert_eq!(cj["counters"]["cycles"], 100);
    let (_, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert_eq!(rows.len(), 100, "trace.csv whole");
    for h in ["round_trip_ns", "compute_ns", "wake_lateness_ns"] {
        let hgrm = std::fs::read_to_string(out.join(format!("{h}.hgrm"))).unwrap();
        assert!(hgrm.contains("#[Max"), "{h}.hgrm whole");
    }
    let replay = Command::new(&binaries().1)
        .args(["replay", "--run", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "run.mcap unreadable: {}",
        String::from_utf8_lossy(&replay.stderr)
    );
}

/// A recorder told nothing of the run's length reserves only its fixed part; when the disk is
/// full it stops recording with one line naming the file and the errno, finishes what it can
/// and exits 1, without a panic, while the loop's own results (reserved) are all written.
#[test]
#[ignore = "needs root: mounts a 5 MiB tmpfs as the run directory"]
fn a_recorder_on_a_full_disk_names_the_file_and_errno_and_the_loop_keeps_its_results() {
    let _s = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let disk = SmallDisk::new("rec", "5m");
    let (domain, _) = scratch("full-rec");
    let out = disk.dir.clone();
    // uncompressed: 4000 cycles at ~0.9 KB each outgrow the fixed 1 MiB reservation (zstd
    // chunks, ~0.2 KB per cycle, would fit in it and never meet the full disk)
    let rec = start_recorder(
        &domain,
        &out,
        &["--chunk-kib", "16", "--flush-ms", "100", "--no-compress"],
    );
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "4000", "--period-ms", "1"],
        &[],
        &[],
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    fill(&disk.dir);
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    let ro = terminate(rec);
    let rerr = String::from_utf8_lossy(&ro.stderr);
    assert!(po.status.success() && co.status.success(), "{logs}");
    assert_eq!(ro.status.code(), Some(1), "recorder: {rerr}");
    let last = rerr.trim_end().lines().last().unwrap_or("");
    assert!(
        last.contains("run.mcap") && last.contains("os error 28"),
        "the recorder's error names the file and errno: {rerr}"
    );
    assert_eq!(
        read_json(&out.join("plant.json"))["counters"]["cycles"],
        4000
    );
    // every state answered, or skipped as stale after a stall of this VM, or never published
    // (the periods a stalled plant skipped)
    let cc = &read_json(&out.join("controller.json"))["counters"];
    let seen = [
        "cycles",
        "stale_skipped",
        "lost_samples",
        "plant_skipped_periods",
    ]
    .map(|k| cc[k].as_u64().unwrap())
    .iter()
    .sum::<u64>();
    assert!(seen >= 3990, "{cc}");
    let (_, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert_eq!(rows.len(), 4000);
}
