//! A 1 ms period works: 5000 cycles (5 s) with zero lost and zero rejected samples, and the
//! pendulum balanced on the reference at the end (the default horizon follows the period:
//! Np = 1000 here). Its own test binary, so that no other two-process test competes for the
//! two CPUs meanwhile. Deadline misses are printed (`cargo test -- --nocapture` shows them),
//! not asserted.

use integration_tests::*;

#[test]
fn a_1ms_period_runs_5000_cycles_with_zero_lost_samples_and_balances() {
    let (domain, out) = scratch("1ms");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "5000", "--period-ms", "1"],
        &[],
        &["--law", "ppid"],
    );
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{logs}");
    let plant = read_json(&out.join("plant.json"));
    let ctrl = read_json(&out.join("controller.json"));
    assert_eq!(plant["counters"]["cycles"], 5000, "{logs}");
    assert_eq!(plant["counters"]["lost_samples"], 0, "{logs}");
    assert_eq!(ctrl["counters"]["lost_samples"], 0, "{logs}");
    assert_eq!(plant["counters"]["rejected_samples"], 0, "{logs}");
    assert_eq!(ctrl["counters"]["rejected_samples"], 0, "{logs}");
    // at 1000 cycles per second too, neither loop thread printed or did file I/O
    for (name, r) in [("plant", &plant), ("controller", &ctrl)] {
        assert_loop_thread_did_no_io(name, &r["loop_thread"]);
    }
    // the pendulum is up and on the reference: a run that fell is not a result
    let (h, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let last = rows.last().unwrap();
    let (r, theta) = (last[col("r")], last[col("theta")]);
    assert!((theta - r).abs() < 0.02, "theta {theta}, r {r}\n{logs}");
    assert!(
        rows.iter().all(|row| row[col("theta")].abs() < 1.5),
        "the pendulum left ±1.5 rad\n{logs}"
    );
    // deadline misses are reported, not asserted: this VM's hypervisor pauses a vCPU for up
    // to ~25 ms a few times a minute, longer than a 0.5 ms torque deadline
    eprintln!(
        "1 ms: {} deadline misses, {} controller losses, {} saturated cycles in 5000 cycles",
        plant["counters"]["deadline_misses"],
        plant["counters"]["controller_losses"],
        plant["counters"]["saturated_cycles"]
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}
