//! The real-time path allocates nothing: a plant thread and a controller thread run the real
//! loops ([`plant_proc::PlantLoop`], [`controller_proc::ControllerLoop`]) over iceoryx2 at a
//! 2 ms period, and the counting allocator shows zero system-allocator calls on either thread
//! during 300 cycles after a 10-cycle warm-up, for a law without a QP and for `cgpc`.
//!
//! A [`runtime::transport::Tap`] (what the recorder and the monitor attach with) is subscribed
//! to both streams before the loop starts, as `scripts/run.sh` starts the recorder: the extra
//! subscriber changes none of the counts.
//!
//! iceoryx2 0.10 makes one 48-byte `Rc` per loan; on the RT threads it is served by the
//! preallocated lock-free pool of `runtime::rtalloc` (counted separately: exactly one per
//! publish), never by the system allocator.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use common::laws::{self, LawConfig};
use common::{Design, DesignParams, LawKind, ModelKind, PlantKind, PlantParams, Scenario};
use controller_proc::{ControllerConfig, ControllerLoop, WakeMode};
use plant_proc::{PlantConfig, PlantLoop, Progress, SafeTorque};
use runtime::rtalloc::{self, AllocCounts};

#[global_allocator]
static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc;

const WARMUP: u64 = 10;
const CYCLES: u64 = 310;
const PERIOD_NS: u64 = 2_000_000;

fn delta(a: AllocCounts, b: AllocCounts) -> (u64, u64) {
    (b.system - a.system, b.pool - a.pool)
}

/// Pins the calling thread to `cpu` and makes it SCHED_FIFO 80, as the processes run their
/// loops; false if either was refused (not root, no CAP_SYS_NICE).
fn make_this_thread_rt(cpu: usize) -> bool {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it (cpu < 2 on
    // the machines this runs on, checked against CPU_SETSIZE by libc); sched_setaffinity and
    // sched_setscheduler with pid 0 act on the calling thread and read only the given structs.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        let pinned = libc::sched_setaffinity(0, std::mem::size_of_val(&set), &set) == 0;
        let param = libc::sched_param { sched_priority: 80 };
        pinned && libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0
    }
}

fn run(law: LawKind, wake: WakeMode) {
    let domain = format!("na{}-{}", std::process::id(), law.name());
    let plant = PlantParams::new(ModelKind::Inverted, 2.5, PERIOD_NS as f64 / 1e9).unwrap();
    let design = Design::new(DesignParams::paper_defaults(plant)).unwrap();
    let cfg = LawConfig::default();
    let ctrl_ready = Arc::new(AtomicBool::new(false));
    // the tap, subscribed before either loop exists, polled by its own (non-RT) thread
    let tap_stop = Arc::new(AtomicBool::new(false));
    let (tap_ready, subscribed) = std::sync::mpsc::channel();
    let tap_thread = {
        let stop = Arc::clone(&tap_stop);
        let d = domain.clone();
        std::thread::spawn(move || {
            let tap = runtime::transport::Tap::new(&d, "recorder").unwrap();
            tap_ready.send(()).unwrap();
            let (mut states, mut torques) = (0u64, 0u64);
            loop {
                let done = stop.load(Ordering::Acquire);
                while let Some(s) = tap.try_recv_state().unwrap() {
                    states += u64::from(!s.is_rehearsal());
                }
                while let Some(t) = tap.try_recv_torque().unwrap() {
                    torques += u64::from(!t.is_rehearsal());
                }
                if done {
                    return (states, torques);
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        })
    };
    subscribed.recv().expect("the tap subscribed");

    let d2 = domain.clone();
    let ready = Arc::clone(&ctrl_ready);
    let controller = std::thread::spawn(move || {
        let rt = make_this_thread_rt(1);
        let ports = runtime::transport::ControllerPorts::new(&d2).unwrap();
        let law = laws::build(law, &design, &cfg).unwrap();
        let lc = ControllerConfig {
            model: ModelKind::Inverted,
            omega0: 2.5,
            period_ns: PERIOD_NS,
            scenario: Scenario::Square {
                amplitude: 0.3,
                period_s: 0.2,
            },
            cycles: CYCLES,
            wake,
            hybrid_margin_ns: 200_000,
            spin_limit_ns: 1_000_000,
            capacity: CYCLES as usize,
            incarnation: runtime::liveness::new_incarnation(),
            rejoin_timeout_ns: 1_000_000_000,
            law_rehearsal: true,
            fault_nonfinite_at: None,
        };
        let mut lp = ControllerLoop::new(lc, ports, law).unwrap();
        ready.store(true, Ordering::Release);
        assert!(
            lp.ports()
                .wait_for_peer(std::time::Duration::from_secs(20), &|| false)
                .unwrap()
        );
        lp.peer_seen();
        rtalloc::enable_pool_for_this_thread();
        for _ in 0..WARMUP {
            lp.cycle().unwrap();
        }
        let (reh_before, ans_before) = (lp.counters.rehearsals, lp.counters.cycles);
        let before = rtalloc::thread_counts();
        // every state is answered, or skipped because a newer one was queued (a stall of
        // this noisy VM), or never published because the plant skipped its period (a stall
        // of the plant): run until all of them are accounted for
        let handled = |c: &controller_proc::ControllerCounters| {
            c.cycles + c.stale_skipped + c.lost_samples + c.plant_skipped_periods
        };
        while handled(&lp.counters) < CYCLES {
            lp.cycle().unwrap();
        }
        let after = rtalloc::thread_counts();
        rtalloc::disable_pool_for_this_thread();
        let echoed = lp.counters.rehearsals - reh_before;
        let answered = lp.counters.cycles - ans_before;
        (delta(before, after), lp.counters, echoed, answered, rt)
    });

    let pc = PlantConfig {
        fail_at_cycle: 0,
        plant,
        kind: PlantKind::Nonlinear,
        x0: [0.2, 0.0],
        cycles: CYCLES,
        period_ns: PERIOD_NS,
        torque_deadline_ns: PERIOD_NS / 2,
        safe_torque: SafeTorque::Hold,
        torque_spin_ns: 500_000,
        // the most plant-proc allows at 2 ms (a tenth of the period): the unpinned SCHED_OTHER
        // threads of this test then catch most rehearsals even on the noisy VM
        rehearsal_ns: 200_000,
        torque_limit: runtime::cli::DEFAULT_TORQUE_LIMIT,
        controller_loss_ns: 50_000_000,
        on_loss: plant_proc::OnLoss::Hold,
        ramp_ns: 500_000_000,
        incarnation: runtime::liveness::new_incarnation(),
        capacity: CYCLES as usize,
    };
    let ports = runtime::transport::PlantPorts::new(&domain).unwrap();
    let mut lp = PlantLoop::new(
        pc,
        ports,
        Arc::new(Progress::default()),
        Arc::new(runtime::events::EventRing::default()),
    )
    .unwrap();
    while !ctrl_ready.load(Ordering::Acquire) {
        std::thread::yield_now();
    }
    assert!(
        lp.ports()
            .wait_for_peer(std::time::Duration::from_secs(20), &|| false)
            .unwrap()
    );
    let plant_rt = make_this_thread_rt(0);
    lp.start_at(runtime::clock::now_ns() + 20_000_000).unwrap();
    rtalloc::enable_pool_for_this_thread();
    // the cycle to run next (a stall of this VM makes the plant skip periods: see PlantLoop)
    let mut k = 0;
    let step = |lp: &mut PlantLoop, k: &mut u64| match lp.cycle(*k).unwrap() {
        plant_proc::CycleEnd::Done { next } => *k = next,
        plant_proc::CycleEnd::Stop => panic!("the plant stopped"),
    };
    while k < WARMUP {
        step(&mut lp, &mut k);
    }
    let before = rtalloc::thread_counts();
    let skipped_before = lp.counters.skipped_periods;
    while k < CYCLES {
        step(&mut lp, &mut k);
    }
    let after = rtalloc::thread_counts();
    rtalloc::disable_pool_for_this_thread();
    let (plant_sys, plant_pool) = delta(before, after);
    let ((ctrl_sys, ctrl_pool), cc, echoed, answered, ctrl_rt) =
        controller.join().expect("controller thread");
    tap_stop.store(true, Ordering::Release);
    let (tap_states, tap_torques) = tap_thread.join().expect("tap thread");
    // the tap was attached through the loop: it saw every state and every answer
    let skipped = lp.counters.skipped_periods;
    assert_eq!(
        tap_states,
        CYCLES - skipped,
        "{law}: states the tap received"
    );
    assert_eq!(tap_torques, cc.cycles, "{law}: torques the tap received");
    let n = CYCLES - WARMUP;
    assert_eq!(lp.counters.cycles, CYCLES);
    assert_eq!(cc.plant_skipped_periods, skipped, "{law}: {cc:?}");
    assert_eq!(
        cc.cycles + cc.stale_skipped + cc.lost_samples + cc.plant_skipped_periods,
        CYCLES,
        "{law}: the controller answered (or skipped as stale) every sample"
    );
    // most states are answered (a stall of this noisy VM makes the controller skip a few)
    assert!(cc.cycles >= CYCLES / 2, "{law}: {cc:?}");
    // every echoed rehearsal either rehearsed the law or was counted as skipped; how many
    // rehearsed depends on timing (a rehearsal handled less than four compute times before
    // the next sample is skipped: once in CI all 26 echoed were), so no count is asserted
    // here; that `ControlLaw::rehearse` allocates nothing for every law is proven without
    // timing by common/tests/no_alloc_step.rs
    assert_eq!(
        cc.law_rehearsals + cc.law_rehearsals_skipped,
        cc.rehearsals,
        "{law}: law rehearsals {cc:?}"
    );
    assert_eq!(
        plant_sys, 0,
        "{law}: plant cycle called the system allocator {plant_sys} times"
    );
    assert_eq!(
        ctrl_sys, 0,
        "{law}: controller cycle called the system allocator {ctrl_sys} times"
    );
    // the only allocations are iceoryx2's Rc per loan, one per publish, served by the pool:
    // the plant publishes two per cycle (the rehearsal and the state); the controller one per
    // answer plus one per rehearsal it echoed (a rehearsal found behind a newer state is not
    // echoed: the newest state wins)
    let n_run = n - (skipped - skipped_before);
    assert_eq!(plant_pool, 2 * n_run, "{law}: plant pool allocations");
    assert_eq!(
        ctrl_pool,
        answered + echoed,
        "{law}: controller pool allocations"
    );
    // the rehearsal path ran inside the measured cycles (its allocations are counted exactly
    // above). How many were echoed depends on how fast the controller thread wakes: pinned
    // and SCHED_FIFO, as the processes run, it catches rehearsals; unpinned SCHED_OTHER on
    // this busy 2-core VM it once caught 26 of 300, once none
    if plant_rt && ctrl_rt {
        assert!(echoed > 0, "{law}: no rehearsal echoed (of {n})");
    } else {
        eprintln!("{law}: the echo count is not asserted: SCHED_FIFO was refused (not root)");
    }
    drop(lp);
}

#[test]
fn plant_and_controller_cycles_never_call_the_system_allocator() {
    run(LawKind::Ppid, WakeMode::Hybrid);
    run(LawKind::Cgpc, WakeMode::Event);
    run(LawKind::GpcOnline, WakeMode::Spin);
}
