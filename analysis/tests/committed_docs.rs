//! The figures of the committed docs are their generators' output over the committed runs:
//! every `<!-- figures: … -->` block of README.md and docs/ is what `pendulum-analyze docs`
//! writes now (the pattern of `the_committed_schema_is_the_one_the_report_types_generate`).

use std::path::Path;

use analysis::docfigs::{blocks, regenerate, runs_table};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("analysis/ has a parent")
}

#[test]
fn every_figures_block_of_the_committed_docs_is_its_generators_output() {
    let root = root();
    let mut n = 0;
    let mut stale = Vec::new();
    for f in analysis::cli::markdown_files(root).unwrap() {
        let text = std::fs::read_to_string(&f).unwrap();
        let b = blocks(&text).unwrap_or_else(|e| panic!("{}: {e:#}", f.display()));
        if b.is_empty() {
            continue;
        }
        n += b.len();
        let new = regenerate(&text, root).unwrap_or_else(|e| panic!("{}: {e:#}", f.display()));
        if new != text {
            stale.push(f.strip_prefix(root).unwrap().display().to_string());
        }
    }
    // README (the claim, the stalls), USAGE (launcher A/B), RECORDING (recorder, serve, server
    // lines), RESULTS (floor, compute, round trip, wake modes, the comparisons, the recorder),
    // MEASURED (wake modes, the single runs, the comparisons), SCALING (K pairs), TWO_HOSTS,
    // the two A/B pages' own
    assert!(n >= 27, "only {n} figures blocks in the docs");
    // the measured tables that were typed by hand are generated
    for (file, marker) in [
        (
            "docs/RESULTS.md",
            "<!-- figures: floor docs/results/warm/100ms ",
        ),
        (
            "docs/RESULTS.md",
            "<!-- figures: compute docs/results/warm/100ms ",
        ),
        (
            "docs/RESULTS.md",
            "<!-- figures: floor docs/results docs/results/cold -->",
        ),
        (
            "docs/RESULTS.md",
            "<!-- figures: compare-table docs/results/cold -->",
        ),
        (
            "docs/RESULTS.md",
            "<!-- figures: include docs/results/warm/cold_step.txt -->",
        ),
        (
            "docs/MEASURED.md",
            "<!-- figures: wake-modes docs/results/warm/bench-wake-100ms ",
        ),
        (
            "docs/MEASURED.md",
            "<!-- figures: wake-modes docs/results/extra/bench-wake -->",
        ),
        (
            "docs/MEASURED.md",
            "<!-- figures: runs docs/results/extra -->",
        ),
        (
            "docs/TWO_HOSTS.md",
            "<!-- figures: tunnels docs/results/two-hosts -->",
        ),
        (
            "docs/SCALING.md",
            "<!-- figures: pairs docs/results/warm/pairs -->",
        ),
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        assert!(text.contains(marker), "{file} has no block {marker}");
    }
    // the front page's claim table is one of them
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(
        readme.contains("<!-- figures: claim "),
        "README's claim table is not generated"
    );
    assert!(
        stale.is_empty(),
        "these docs differ from their generators (run `pendulum-analyze docs` and commit): {stale:?}"
    );
}

#[test]
fn a_run_whose_pendulum_fell_is_flagged_in_its_row() {
    // docs/results/runs/cgpc fell (max |e| 63.1 rad); the others of that set held
    let t = runs_table(root(), "docs/results/runs").unwrap();
    let row = t
        .lines()
        .find(|l| l.starts_with("| cgpc |"))
        .expect("a cgpc row");
    assert!(
        row.contains("**fell** (max abs e 63.1 rad): no result"),
        "{row}"
    );
    let ppid = t.lines().find(|l| l.starts_with("| ppid |")).unwrap();
    assert!(ppid.ends_with("| held |"), "{ppid}");
}

#[test]
fn a_comparison_leaves_a_fallen_run_out_of_its_verdict_and_marks_its_row() {
    // docs/results: the earlier round's comparison, whose cgpc fell
    let t = analysis::docfigs::compare_table(root(), "docs/results").unwrap();
    assert!(
        t.lines()
            .any(|l| l.starts_with("| `cgpc` (**the pendulum fell**: no result) |")),
        "{t}"
    );
    let mut runs = Vec::new();
    for e in std::fs::read_dir(root().join("docs/results/runs")).unwrap() {
        runs.push(analysis::run::Run::load(&e.unwrap().path()).unwrap());
    }
    let v = analysis::compare::Comparison::new(runs, None)
        .unwrap()
        .verdict();
    assert!(
        v.starts_with("The pendulum fell with `cgpc` (max |e| 63.1 rad)"),
        "{v}"
    );
    assert!(
        !v.contains("33.3×"),
        "the fallen run's ratio in the verdict: {v}"
    );
    // the committed compare.md says the same
    let md = std::fs::read_to_string(root().join("docs/results/compare.md")).unwrap();
    assert!(
        md.contains(&v),
        "docs/results/compare.md has another verdict"
    );
}

#[test]
fn every_generated_table_names_its_runs_machine_and_flags() {
    // the closing sentence of every table generator (not of `logs` and `pauses`, which are
    // lists and a sentence, nor `include`, which names its file, nor `sim`: offline, no run)
    let root = root();
    for f in analysis::cli::markdown_files(root).unwrap() {
        let text = std::fs::read_to_string(&f).unwrap();
        for b in blocks(&text).unwrap() {
            if ["logs", "pauses", "include", "quote", "sim"].contains(&b.args[0].as_str()) {
                continue;
            }
            let body = &text[b.body.clone()];
            assert!(
                body.contains("Generated by `pendulum-analyze docs` from ")
                    && body.contains(" Machine: ")
                    && body.contains(" Flags: "),
                "{}:{}: {body}",
                f.display(),
                b.line
            );
        }
    }
}
