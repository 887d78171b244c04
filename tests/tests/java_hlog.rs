//! Every committed `.hlog` decoded by the outside anchor, the Java HdrHistogram's own
//! `HistogramLogProcessor` (Debian's libhdrhistogram-java), with the README's recipe
//! (`HistogramLogProcessor -i X.hlog -o OUT -outputValueUnitRatio 1`, no `-tag`: the files hold
//! one metric each, untagged), gives the committed `.hgrm` beside it row for row. An empty or
//! missing output fails the test (the Java tool exits 0 after a NullPointerException on a log
//! it cannot read, writing an empty .hgrm).
//!
//! Needs `java`, `javac` and `/usr/share/java/hdrhistogram.jar`: the test installs the Debian
//! package libhdrhistogram-java itself (as root or through `sudo -n`); it is `#[ignore]`d for
//! a plain `cargo test` and fails with the reason under `--include-ignored` where it cannot.

use std::path::{Path, PathBuf};
use std::process::Command;

use integration_tests::{as_root, workspace_root};

const JAR: &str = "/usr/share/java/hdrhistogram.jar";

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

/// The processor's .hgrm without its two header lines (the interval and the log's start
/// time, which the committed files leave out).
fn body(text: &str) -> String {
    text.lines()
        .filter(|l| {
            !l.starts_with("#[Overall percentile distribution") && !l.starts_with("#[StartTime")
        })
        .map(|l| format!("{l}\n"))
        .collect()
}

#[test]
#[ignore = "needs java, javac and Debian's libhdrhistogram-java (the test installs the package as root or through sudo -n)"]
fn the_java_histogram_log_processor_reads_every_committed_hlog_as_its_hgrm() {
    if !Path::new(JAR).exists() {
        let tmp = std::env::temp_dir();
        as_root(&["apt-get", "update", "-qq"], &tmp)
            .and_then(|()| {
                as_root(
                    &["apt-get", "install", "-y", "-qq", "--no-install-recommends", "libhdrhistogram-java"],
                    &tmp,
                )
            })
            .unwrap_or_else(|e| panic!("cannot run here: {JAR} is missing and installing libhdrhistogram-java failed ({e})"));
    }
    let work = std::env::temp_dir().join(format!("pendulum-rt-java-hlog-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let javac = Command::new("javac")
        .args(["-cp", JAR, "-d"])
        .arg(&work)
        .arg(workspace_root().join("tests/java/HlogAll.java"))
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run here: javac: {e} (install a JDK: apt-get install default-jdk-headless)"
            )
        });
    assert!(
        javac.status.success(),
        "javac: {}",
        String::from_utf8_lossy(&javac.stderr)
    );

    let mut hlogs = Vec::new();
    files(&workspace_root().join("docs"), "hlog", &mut hlogs);
    hlogs.sort();
    assert!(
        hlogs.len() > 1000,
        "{} .hlog files under docs/",
        hlogs.len()
    );
    let mut list = String::new();
    let mut outs = Vec::new();
    for (i, h) in hlogs.iter().enumerate() {
        let out = work.join(format!("o{i}"));
        list.push_str(&format!("{}\t{}\n", h.display(), out.display()));
        outs.push(out);
    }
    std::fs::write(work.join("list"), list).unwrap();
    let o = Command::new("java")
        .arg("-cp")
        .arg(format!("{JAR}:{}", work.display()))
        .arg("HlogAll")
        .arg(work.join("list"))
        .output()
        .expect("java");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "java: {err}");
    let mut bad = Vec::new();
    let mut compared = 0;
    for (h, out) in hlogs.iter().zip(&outs) {
        let got = std::fs::read_to_string(out.with_extension("hgrm")).unwrap_or_default();
        let want_file = h.with_extension("hgrm");
        let Ok(want) = std::fs::read_to_string(&want_file) else {
            bad.push(format!("{}: no .hgrm beside it", h.display()));
            continue;
        };
        let got = body(&got);
        if got.lines().filter(|l| !l.starts_with('#')).count() < 2 {
            bad.push(format!(
                "{}: the Java tool wrote no distribution",
                h.display()
            ));
        } else if got != want {
            bad.push(format!(
                "{}: differs from {}",
                h.display(),
                want_file.display()
            ));
        } else {
            compared += 1;
        }
    }
    assert!(
        bad.is_empty(),
        "{} of {} logs: {:?}\njava: {err}",
        bad.len(),
        hlogs.len(),
        &bad[..bad.len().min(20)]
    );
    assert_eq!(compared, hlogs.len());
    eprintln!(
        "{compared} committed .hlog files: the Java HistogramLogProcessor's .hgrm equals the committed one"
    );
    let _ = std::fs::remove_dir_all(&work);
}
