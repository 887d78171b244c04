//! A 1 ms period works: 2000 cycles with zero lost and zero rejected samples. Its own test
//! binary, so that no other two-process test competes for the two CPUs meanwhile.

use integration_tests::*;

#[test]
fn a_1ms_period_runs_2000_cycles_with_zero_lost_samples() {
    let (domain, out) = scratch("1ms");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "2000", "--period-ms", "1"],
        &[],
        &["--law", "ppid"],
    );
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{logs}");
    let plant = read_json(&out.join("plant.json"));
    let ctrl = read_json(&out.join("controller.json"));
    assert_eq!(plant["counters"]["cycles"], 2000, "{logs}");
    assert_eq!(plant["counters"]["lost_samples"], 0, "{logs}");
    assert_eq!(ctrl["counters"]["lost_samples"], 0, "{logs}");
    assert_eq!(plant["counters"]["rejected_samples"], 0, "{logs}");
    assert_eq!(ctrl["counters"]["rejected_samples"], 0, "{logs}");
    // at 1000 cycles per second too, neither loop thread printed or did file I/O
    for (name, r) in [("plant", &plant), ("controller", &ctrl)] {
        assert_loop_thread_did_no_io(name, &r["loop_thread"]);
    }
    // deadline misses are reported, not asserted: the hypervisor pauses the vCPU for up to
    // ~23 ms a few times a minute (spec/realtime.md), longer than a 0.5 ms torque deadline
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}
