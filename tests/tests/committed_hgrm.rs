//! Every committed `.hgrm` file is what `runtime::hist::hgrm_of` makes from the `.hlog` beside
//! it: the same rows as the Java `HistogramLogProcessor` (runtime/tests/hgrm_reference.rs),
//! so no file in docs/ carries the old off-by-one-rank rows.
//!
//! Regenerate after a change of the writer: `UPDATE_HGRM=1 cargo test --release -p
//! integration-tests --test committed_hgrm`.

use std::path::{Path, PathBuf};

fn hgrm_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            hgrm_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "hgrm") {
            out.push(p);
        }
    }
}

#[test]
fn every_committed_hgrm_is_the_reference_distribution_of_its_hlog() {
    let docs = integration_tests::workspace_root().join("docs");
    let mut files = Vec::new();
    hgrm_files(&docs, &mut files);
    files.sort();
    assert!(files.len() > 100, "{} .hgrm files under docs/", files.len());
    let update = std::env::var_os("UPDATE_HGRM").is_some();
    let (mut checked, mut stale) = (0, Vec::new());
    for f in &files {
        let hlog = f.with_extension("hlog");
        assert!(hlog.exists(), "{} has no .hlog beside it", f.display());
        let metric = f.file_stem().unwrap().to_str().unwrap();
        let h = runtime::hist::read_hlog_total(&hlog, metric)
            .unwrap_or_else(|e| panic!("{}: {e:#}", hlog.display()));
        let want = runtime::hist::hgrm_of(&h);
        if std::fs::read_to_string(f).unwrap() != want {
            if update {
                std::fs::write(f, &want).unwrap();
            } else {
                stale.push(f.strip_prefix(&docs).unwrap().display().to_string());
            }
        }
        checked += 1;
    }
    assert!(
        stale.is_empty(),
        "{} of {checked} .hgrm files are not hgrm_of(their .hlog) (UPDATE_HGRM=1 rewrites them): {:?}",
        stale.len(),
        &stale[..stale.len().min(10)]
    );
}
