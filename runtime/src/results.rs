//! The results files of a run: their disk space reserved before the loop, each written whole or
//! not at all, every one attempted, each failure told in one line.
//!
//! # Why reserve
//!
//! A run's results are written after its loop, when nothing can be done about a full disk any
//! more: a recorder (or anything else) that fills the file system during the run would lose
//! every counter of a run that went well. So each process estimates, before its loop, an upper
//! bound of every file it will write ([`Need`]) and reserves that space in the files themselves
//! with `fallocate(FALLOC_FL_KEEP_SIZE)`: the blocks belong to the file while its size stays 0,
//! so writing it later cannot fail for lack of space, and a process that dies before writing
//! leaves empty files rather than zeros. A file system without `fallocate` (`EOPNOTSUPP`) gets
//! the weaker check: `statvfs` free space against the whole need. A need the file system
//! cannot hold is refused with one line naming the need and the free space (a usage error,
//! exit status 2), before any shared memory is touched.
//!
//! # Writing
//!
//! [`Results::write`] writes one file from offset 0 into its reservation, then returns the
//! reserved space it did not use (`FALLOC_FL_PUNCH_HOLE`). A write that fails removes the file
//! (a results file is whole or absent, never cut), is recorded as one line naming the file and
//! the system's error (errno), and the caller goes on with the next file: the small JSON
//! reports are written first, so a failed trace.csv keeps every counter. [`Results::finish`]
//! turns the failures into one error.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

use crate::cli::UsageError;

/// Upper bound of one `.hgrm` file, bytes (the percentile rows of one histogram: ~2.5 KiB
/// measured, at most ~100 rows of 60 bytes).
pub const HGRM_BYTES: u64 = 8 * 1024;
/// Upper bound of the fixed part of one `.hlog` file (comments and headers), bytes.
pub const HLOG_HEAD_BYTES: u64 = 4 * 1024;
/// Upper bound of one `.hlog` interval line (one second of values, V2 deflate, base64): ~120
/// bytes measured for 10 values, a few hundred for thousands.
pub const HLOG_INTERVAL_BYTES: u64 = 1024;
/// Upper bound of a process's JSON report without its event list, bytes (4–8 KiB measured).
pub const JSON_BYTES: u64 = 64 * 1024;
/// Upper bound of one `config.<process>.toml`, bytes.
pub const CONFIG_BYTES: u64 = 8 * 1024;
/// Upper bound of one trace.csv field, bytes: a shortest round-trip f64 has at most 24
/// characters (`-1.2345678901234567e-300`), plus its comma.
pub const CSV_FIELD_BYTES: u64 = 25;

/// What one process will write: file names (relative to the run directory) and byte bounds.
#[derive(Debug, Clone, Default)]
pub struct Need {
    files: Vec<(String, u64)>,
}

impl Need {
    /// An empty need.
    pub fn new() -> Self {
        Self::default()
    }

    /// A file of at most `bytes`.
    pub fn file(mut self, name: impl Into<String>, bytes: u64) -> Self {
        self.files.push((name.into(), bytes));
        self
    }

    /// The `.hgrm` and `.hlog` of each histogram in `names`, over a run of `run_s` seconds (one
    /// interval per second, as [`crate::hist::Hist`] marks them).
    pub fn histograms(mut self, names: &[&str], run_s: f64) -> Self {
        let intervals = run_s.max(0.0).ceil() as u64 + 2;
        for n in names {
            self.files.push((format!("{n}.hgrm"), HGRM_BYTES));
            self.files.push((
                format!("{n}.hlog"),
                HLOG_HEAD_BYTES + intervals * HLOG_INTERVAL_BYTES,
            ));
        }
        self
    }

    /// A CSV of `rows` rows of `columns` fields each, below a header line.
    pub fn csv(self, name: impl Into<String>, rows: u64, columns: u64) -> Self {
        let bytes = 4096 + rows.saturating_mul(columns.saturating_mul(CSV_FIELD_BYTES) + 1);
        self.file(name, bytes)
    }

    /// The whole need, bytes.
    pub fn total(&self) -> u64 {
        self.files.iter().map(|(_, b)| *b).sum()
    }
}

/// Free bytes of the file system holding `dir` for an unprivileged writer (`statvfs`:
/// `f_bavail × f_frsize`), or `None` if it cannot be asked.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let c = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: statvfs is plain data, filled by the call.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a valid C string and a valid out pointer.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

/// The check of `--check`: refuses, with the same line as [`Results::reserve`] but without
/// creating any file, a need the file system of `dir` cannot hold now.
pub fn check_free(dir: &Path, process: &str, need: &Need) -> Result<(), UsageError> {
    match free_bytes(dir) {
        Some(free) if free < need.total() => Err(UsageError(format!(
            "--out {}: the {process}'s results need up to {} KiB and the file system has {} KiB free: free some space or choose another --out",
            dir.display(),
            kib(need.total()),
            free / 1024
        ))),
        _ => Ok(()),
    }
}

/// Bytes as KiB, rounded up, for messages.
fn kib(b: u64) -> u64 {
    b.div_ceil(1024)
}

/// `fallocate(fd, mode, offset, len)`; `Err` with the system's error.
fn fallocate(f: &File, mode: libc::c_int, offset: u64, len: u64) -> std::io::Result<()> {
    if len == 0 {
        return Ok(());
    }
    loop {
        // SAFETY: a plain system call on an open descriptor with integer arguments.
        let rc = unsafe {
            libc::fallocate(
                f.as_raw_fd(),
                mode,
                offset as libc::off_t,
                len as libc::off_t,
            )
        };
        if rc == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EINTR) {
            return Err(e);
        }
    }
}

/// Reserves `len` bytes of disk for `f` without changing its size (`FALLOC_FL_KEEP_SIZE`).
/// `Ok(false)`: the file system cannot reserve (`EOPNOTSUPP`).
pub fn reserve_file(f: &File, len: u64) -> std::io::Result<bool> {
    match fallocate(f, libc::FALLOC_FL_KEEP_SIZE, 0, len) {
        Ok(()) => Ok(true),
        Err(e) if e.raw_os_error() == Some(libc::EOPNOTSUPP) => Ok(false),
        Err(e) => Err(e),
    }
}

/// Returns what `f` reserved beyond `used` bytes (best effort: a file system that cannot punch
/// holes keeps it until the file is removed).
pub fn release_unused(f: &File, used: u64, reserved: u64) {
    if reserved > used {
        let _ = fallocate(
            f,
            libc::FALLOC_FL_PUNCH_HOLE | libc::FALLOC_FL_KEEP_SIZE,
            used,
            reserved - used,
        );
    }
}

/// Fault injection for the tests: the write of the results file this variable names fails
/// (`PENDULUM_RT_FAIL_WRITE=trace.csv`), as a full or failing disk would fail it, so that a
/// test can find the other files written all the same.
pub const FAIL_WRITE_ENV: &str = "PENDULUM_RT_FAIL_WRITE";

/// A run directory whose results files are reserved (see the [module docs](self)).
#[derive(Debug)]
pub struct Results {
    dir: PathBuf,
    process: &'static str,
    reserved: Vec<(String, u64)>,
    /// Reserved names written (or attempted) so far.
    written: Vec<String>,
    failures: Vec<String>,
}

impl Results {
    /// Reserves `need` in `dir` for `process` (`"plant"`, `"controller"`): creates (or empties)
    /// each file and reserves its bound. Refuses, with one line naming the need and the free
    /// space, when the file system cannot hold it; the files created are removed again.
    pub fn reserve(dir: &Path, process: &'static str, need: &Need) -> Result<Self, UsageError> {
        let mut created: Vec<PathBuf> = Vec::new();
        let refuse = |created: &[PathBuf], why: String| {
            for p in created {
                let _ = std::fs::remove_file(p);
            }
            let free = free_bytes(dir).map_or("unknown".to_string(), |b| format!("{} KiB", kib(b)));
            UsageError(format!(
                "--out {}: the {process}'s results need up to {} KiB ({} files) and the file system has {free} free ({why}): free some space or choose another --out",
                dir.display(),
                kib(need.total()),
                need.files.len(),
            ))
        };
        let mut fallocated = true;
        for (name, bytes) in &need.files {
            let path = dir.join(name);
            let f = OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .open(&path)
                .map_err(|e| refuse(&created, format!("creating {name}: {e}")))?;
            created.push(path);
            match reserve_file(&f, *bytes) {
                Ok(true) => {}
                Ok(false) => fallocated = false,
                Err(e) => return Err(refuse(&created, format!("reserving {name}: {e}"))),
            }
        }
        if !fallocated && free_bytes(dir).is_some_and(|free| free < need.total()) {
            return Err(refuse(
                &created,
                "the file system cannot reserve space (no fallocate)".into(),
            ));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            process,
            reserved: need.files.clone(),
            written: Vec::new(),
            failures: Vec::new(),
        })
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes `name` (relative to the run directory) whole, into its reservation if it has
    /// one. On failure the file is removed, the failure recorded (one line naming the file and
    /// the system's error) and `false` returned; the caller goes on with the next file.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> bool {
        let path = self.dir.join(name);
        self.written.push(name.to_string());
        let reserved = self
            .reserved
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| *b);
        let attempt = || -> std::io::Result<()> {
            if std::env::var_os(FAIL_WRITE_ENV).is_some_and(|v| v == name) {
                return Err(std::io::Error::other(format!(
                    "failure injected by {FAIL_WRITE_ENV}"
                )));
            }
            let mut f = match reserved {
                // the reserved file: written from offset 0 into its blocks (its size is 0)
                Some(_) => OpenOptions::new().write(true).open(&path)?,
                None => File::create(&path)?,
            };
            f.write_all(bytes)?;
            f.set_len(bytes.len() as u64)?;
            if let Some(r) = reserved {
                release_unused(&f, bytes.len() as u64, r);
            }
            Ok(())
        };
        match attempt() {
            Ok(()) => true,
            Err(e) => {
                let _ = std::fs::remove_file(&path);
                self.failures
                    .push(format!("writing {}: {e}", path.display()));
                false
            }
        }
    }

    /// [`Results::write`] of a value as pretty JSON (with a final newline).
    pub fn write_json<T: serde::Serialize>(&mut self, name: &str, value: &T) -> bool {
        match serde_json::to_string_pretty(value) {
            Ok(text) => self.write(name, (text + "\n").as_bytes()),
            Err(e) => {
                self.failures.push(format!("serializing {name}: {e}"));
                false
            }
        }
    }

    /// Records a failure of the caller's own (a file written another way).
    pub fn failed(&mut self, line: String) {
        self.failures.push(line);
    }

    /// The failures so far, one line each.
    pub fn failures(&self) -> &[String] {
        &self.failures
    }

    /// Returns the failures as one error: every failed file in one line. (Dropping a
    /// [`Results`], here or on an early return, removes the reserved files never written.)
    pub fn finish(self) -> anyhow::Result<()> {
        if self.failures.is_empty() {
            return Ok(());
        }
        anyhow::bail!(
            "{} of the {}'s results files could not be written: {}",
            self.failures.len(),
            self.process,
            self.failures.join("; ")
        )
    }
}

impl Drop for Results {
    /// A process that ends without writing some of its results (an error before its loop)
    /// leaves none of their empty reservations behind. (A process killed outright cannot: its
    /// reserved files stay empty, size 0.)
    fn drop(&mut self) {
        for (name, _) in &self.reserved {
            if !self.written.contains(name) {
                let _ = std::fs::remove_file(self.dir.join(name));
            }
        }
    }
}

/// Writes the `.hgrm` and `.hlog` of each histogram into `results` (each file attempted; the
/// failures are recorded there).
pub fn write_histograms_into(results: &mut Results, hists: &[&crate::hist::Hist]) {
    for h in hists {
        results.write(&format!("{}.hgrm", h.name()), h.hgrm_string().as_bytes());
        match crate::hist::hlog_set_bytes(&[h]) {
            Ok(b) => {
                results.write(&format!("{}.hlog", h.name()), &b);
            }
            Err(e) => results.failed(format!("building {}.hlog: {e:#}", h.name())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("results-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_reserved_file_is_empty_until_written_then_whole() {
        let d = scratch("whole");
        let need = Need::new().file("a.json", 1 << 20).csv("t.csv", 10, 3);
        assert_eq!(need.total(), (1 << 20) + 4096 + 10 * 76);
        let mut r = Results::reserve(&d, "plant", &need).unwrap();
        assert_eq!(std::fs::metadata(d.join("a.json")).unwrap().len(), 0);
        assert!(r.write("a.json", b"{}\n"));
        assert!(r.write("other.txt", b"x"));
        assert_eq!(std::fs::read(d.join("a.json")).unwrap(), b"{}\n");
        assert_eq!(std::fs::read(d.join("other.txt")).unwrap(), b"x");
        r.finish().unwrap();
        // t.csv was reserved but never written: its empty reservation is gone
        assert!(!d.join("t.csv").exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_need_beyond_the_free_space_is_refused_with_both_figures() {
        let d = scratch("big");
        let need = Need::new().file("huge.csv", u64::MAX / 4);
        let e = Results::reserve(&d, "plant", &need).unwrap_err().0;
        assert!(e.contains("the plant's results need up to"), "{e}");
        assert!(e.contains("free"), "{e}");
        assert!(
            !d.join("huge.csv").exists(),
            "the refused reservation was left"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_write_removes_the_file_and_names_it() {
        let d = scratch("fail");
        let mut r = Results::reserve(&d, "controller", &Need::new()).unwrap();
        assert!(!r.write("no-such-dir/x.json", b"{}"));
        assert!(r.write("ok.json", b"{}"));
        let e = r.finish().unwrap_err().to_string();
        assert!(
            e.starts_with("1 of the controller's results files could not be written: writing "),
            "{e}"
        );
        assert!(
            e.contains("no-such-dir/x.json") && e.contains("os error 2"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
