//! Every law of `common::LawKind::ALL` is handled by the analysis without naming it: it has a
//! family, a colour of its own, and a row in each of compare's tables when a run of it is
//! given (synthetic runs written here, one per law).

use std::path::{Path, PathBuf};

use analysis::compare::Comparison;
use analysis::plot::palette::law_color;
use analysis::run::Run;
use common::{LawFamily, LawKind};
use serde_json::json;

/// A scratch directory for this test.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("analysis-every-law-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a run directory of `law` under `root` whose compute times are about `base_ns`.
fn synthetic_run(root: &Path, law: LawKind, base_ns: u64) -> PathBuf {
    let dir = root.join(law.name());
    std::fs::create_dir_all(&dir).unwrap();
    let mut h = runfiles::hist::Hist::new("compute_ns", 64).unwrap();
    for i in 0..20 {
        h.record(base_ns + 10 * i);
    }
    h.close_interval(runfiles::monotonic_ns());
    h.write_hlog(&dir.join("compute_ns.hlog")).unwrap();
    // a committed run's report (read through the upgrade), made this law's
    let template =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results/runs/ppid/report.json");
    let mut r = runfiles::report::Report::load(&template).unwrap();
    r.schema_version = runfiles::report::SCHEMA_VERSION;
    r.law = law.name().into();
    r.processes.controller.info.law = law.name().into();
    r.cycles = 20;
    r.histograms.compute_ns = h.summary();
    r.compute_net_ns = h.summary();
    r.metrics.iae = 0.5;
    r.metrics.max_abs_u = 1.0;
    r.metrics.settling_time_2pct = Some(2.0);
    r.qp.max_iter = 100;
    r.qp.tol = 1e-9;
    let report = json!(r);
    std::fs::write(dir.join("report.json"), report.to_string()).unwrap();
    dir
}

/// The comparison of synthetic runs of `laws`.
fn compare(tag: &str, laws: &[LawKind]) -> (Comparison, PathBuf) {
    let root = scratch(tag);
    let runs = laws
        .iter()
        .enumerate()
        .map(|(i, &l)| Run::load(&synthetic_run(&root, l, 1000 + 100 * i as u64)).unwrap())
        .collect();
    (Comparison::new(runs, None).unwrap(), root)
}

#[test]
fn every_law_has_a_family_a_colour_of_its_own_and_rows_in_the_tables() {
    let colours: Vec<(u8, u8, u8)> = LawKind::ALL
        .iter()
        .map(|&l| {
            let c = law_color(l);
            (c.0, c.1, c.2)
        })
        .collect();
    for (i, a) in colours.iter().enumerate() {
        assert!(
            LawFamily::ALL.contains(&LawKind::ALL[i].family()),
            "{}",
            LawKind::ALL[i]
        );
        for (j, b) in colours.iter().enumerate().skip(i + 1) {
            assert_ne!(
                a,
                b,
                "{} and {} share a colour",
                LawKind::ALL[i],
                LawKind::ALL[j]
            );
        }
    }
    let (cmp, root) = compare("all", &LawKind::ALL);
    let md = cmp.markdown();
    let doc = cmp.json();
    for law in LawKind::ALL {
        let row = format!("| `{law}` |");
        assert_eq!(
            md.matches(&row).count(),
            2,
            "{law}: a row in both tables\n{md}"
        );
        assert!(doc["laws"][law.name()].is_object(), "{law} in compare.json");
        if law.constrained() {
            assert!(md.contains(&format!("## {law}'s QP")), "{law}'s QP\n{md}");
            assert!(doc["laws"][law.name()]["qp"].is_object());
        }
    }
    let order: Vec<&str> = LawKind::ALL.iter().map(|l| l.name()).collect();
    assert_eq!(doc["law_order"], json!(order));
    assert!(!cmp.verdict().contains("no GPC law was run"));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn the_gpc_claim_is_judged_only_when_a_law_of_the_gpc_family_ran() {
    let pid: Vec<LawKind> = LawKind::ALL
        .into_iter()
        .filter(|l| l.family() == LawFamily::Pid)
        .collect();
    assert!(pid.contains(&LawKind::Ppid));
    let (cmp, root) = compare("pid", &pid);
    assert!(
        cmp.verdict().contains("no GPC law was run"),
        "{}",
        cmp.verdict()
    );
    let _ = std::fs::remove_dir_all(&root);
    for gpc in LawKind::ALL
        .into_iter()
        .filter(|l| l.family() == LawFamily::Gpc)
    {
        let (cmp, root) = compare(gpc.name(), &[LawKind::Ppid, gpc]);
        let v = cmp.verdict();
        assert!(!v.contains("no GPC law was run"), "{gpc}: {v}");
        assert!(
            v.contains("GPC \"needs a long execution time\""),
            "{gpc}: {v}"
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}
