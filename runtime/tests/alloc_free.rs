//! Proof that the hot path does not touch the heap after warm-up: a counting global allocator
//! (per thread, so the test harness's own threads do not interfere) around the system one.
//!
//! The one exception is inside iceoryx2 0.10: `Publisher::loan_uninit` allocates one 48-byte
//! `Rc` per sample (freed by `send`), so `publish_state`/`publish_torque` make exactly one
//! allocation per call; the test pins that number so any change shows up.
//!
//! Measured per operation, 1000 iterations each: publish_state, try_recv_state,
//! publish_torque, try_recv_torque, wait_*_event (pending, zero timeout, and a real timeout),
//! drain_events, termination_requested, now_ns, sleep_until_ns, Hist::record / tick.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use common::wire::{StateSample, TorqueSample, WIRE_VERSION};
use runtime::clock::{now_ns, sleep_until_ns};
use runtime::hist::Hist;
use runtime::transport::{ControllerPorts, PlantPorts, leftover_files};

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call to System unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

fn state(seq: u64) -> StateSample {
    StateSample {
        seq,
        publish_ns: now_ns(),
        period_ns: 1_000_000,
        incarnation: 1,
        u_applied: 0.0,
        theta: 0.0,
        theta_dot: 0.0,
        y: 0.0,
        omega0: 1.0,
        model: 0,
        layout_version: WIRE_VERSION,
        flags: 0,
        skipped_periods: 0,
    }
}

fn torque(seq: u64) -> TorqueSample {
    TorqueSample {
        seq,
        session: 1,
        incarnation: 1,
        state_recv_ns: 0,
        publish_ns: now_ns(),
        compute_ns: 0,
        u: 0.0,
        r: 0.0,
        du: 0.0,
        qp_sweeps: 0,
        flags: 0,
        layout_version: WIRE_VERSION,
        refusal: 0,
        skipped: 0,
        _reserved: 0,
    }
}

const OPS: [&str; 14] = [
    "publish_state",
    "try_recv_state",
    "publish_torque",
    "try_recv_torque",
    "wait_state_event(pending, 1 ms)",
    "wait_torque_event(pending, 1 ms)",
    "wait_state_event(ZERO)",
    "wait_torque_event(20 us timeout)",
    "drain_events",
    "termination_requested",
    "now_ns",
    "sleep_until_ns(past)",
    "Hist::record",
    "Hist::tick",
];

/// One iteration; `counts[i]` gets the allocations made by operation `i`.
fn iteration(
    k: u64,
    plant: &PlantPorts,
    ctrl: &ControllerPorts,
    h: &mut Hist,
    counts: &mut [u64; OPS.len()],
) {
    let s = state(k);
    let t = torque(k);
    let mut op = 0;
    let mut measure = |f: &mut dyn FnMut()| {
        let a = allocs();
        f();
        counts[op] += allocs() - a;
        op += 1;
    };
    measure(&mut || plant.publish_state(&s).unwrap());
    measure(&mut || assert_eq!(ctrl.try_recv_state().unwrap().map(|x| x.seq), Some(k)));
    measure(&mut || ctrl.publish_torque(&t).unwrap());
    measure(&mut || assert_eq!(plant.try_recv_torque().unwrap().map(|x| x.seq), Some(k)));
    measure(&mut || assert!(ctrl.wait_state_event(Duration::from_millis(1)).unwrap()));
    measure(&mut || assert!(plant.wait_torque_event(Duration::from_millis(1)).unwrap()));
    measure(&mut || assert!(!ctrl.wait_state_event(Duration::ZERO).unwrap()));
    measure(&mut || assert!(!plant.wait_torque_event(Duration::from_micros(20)).unwrap()));
    measure(&mut || assert_eq!(plant.drain_events().unwrap(), 0));
    measure(&mut || assert!(!plant.termination_requested() && !ctrl.termination_requested()));
    measure(&mut || {
        std::hint::black_box(now_ns());
    });
    measure(&mut || {
        sleep_until_ns(now_ns().saturating_sub(1));
    });
    measure(&mut || h.record(k * 1_000 + 1));
    measure(&mut || h.tick(now_ns()));
}

#[test]
fn hot_path_allocates_nothing_after_warm_up() {
    let domain = format!("alloc_{}", std::process::id());
    let plant = PlantPorts::new(&domain).unwrap();
    let ctrl = ControllerPorts::new(&domain).unwrap();
    assert!(
        plant
            .wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap()
    );
    assert!(
        ctrl.wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap()
    );
    let mut h = Hist::with_interval("round_trip", 2_000, 1_000_000).unwrap();

    let mut warm = [0u64; OPS.len()];
    for k in 0..100 {
        iteration(k, &plant, &ctrl, &mut h, &mut warm);
    }
    let mut counts = [0u64; OPS.len()];
    for k in 100..1_100 {
        iteration(k, &plant, &ctrl, &mut h, &mut counts);
    }
    let report: Vec<String> = OPS
        .iter()
        .zip(warm.iter().zip(counts.iter()))
        .map(|(n, (w, c))| format!("{n}: warm-up {w}, measured {c}"))
        .collect();
    eprintln!("allocations per operation:\n  {}", report.join("\n  "));
    // iceoryx2 0.10: every Publisher::loan_uninit boxes the sample's shared state
    // (SampleMutUninit::new -> ChunkMutSharedState::new -> Rc::new, 48 bytes), freed again by
    // send. That is the only allocation of the hot path; publish_* are exactly 1 per call.
    for (i, n) in OPS.iter().enumerate() {
        let expected = if n.starts_with("publish_") { 1_000 } else { 0 };
        assert_eq!(counts[i], expected, "{n}: {report:#?}");
    }
    assert_eq!(h.count(), 1_100);

    drop((plant, ctrl));
    assert!(
        leftover_files(&domain).is_empty(),
        "{:?}",
        leftover_files(&domain)
    );
}
