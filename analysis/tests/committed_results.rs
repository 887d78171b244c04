//! The committed comparison (`docs/results/compare.md`) is a pure function of the committed
//! run directories: regenerating it from `docs/results/runs/*` gives the same text.

use std::path::Path;

use analysis::compare::Comparison;
use analysis::cyclictest;
use analysis::run::Run;
use common::LawKind;

#[test]
fn compare_md_regenerates_from_the_committed_runs() {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results");
    let runs: Vec<Run> = LawKind::ALL
        .iter()
        .map(|l| results.join("runs").join(l.name()))
        .filter(|d| d.exists())
        .map(|d| Run::load(&d).unwrap())
        .collect();
    if runs.len() < LawKind::ALL.len() {
        // a law added since the committed runs were made: nothing to compare against
        eprintln!("skipped: docs/results/runs lacks a run of some law");
        return;
    }
    let ct = cyclictest::parse(&std::fs::read_to_string(results.join("cyclictest.txt")).unwrap());
    let md = Comparison::new(runs, Some(ct)).unwrap().markdown();
    let committed = std::fs::read_to_string(results.join("compare.md")).unwrap();
    // compare.md = the tables and verdict, then one line on the plots (font path, file names)
    let tables = committed
        .rsplit_once("\nPlots (")
        .or_else(|| committed.rsplit_once("\nNo plots:"))
        .map_or(committed.as_str(), |(a, _)| a);
    assert_eq!(md, tables);
}
