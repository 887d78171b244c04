//! Two-process tests of `runtime::transport`: the test binary re-runs itself (test
//! `child_entry`) as the peer process, selected by an environment variable.

mod support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use common::wire::{StateSample, TorqueSample, WIRE_VERSION};
use runtime::clock::now_ns;
use runtime::transport::{ControllerPorts, PlantPorts, leftover_files};
use support::{child, lines, rest, role, unique_domain, wait_exit};

const N: u64 = 1000;
const SPIN_LIMIT: Duration = Duration::from_secs(10);

fn state(seq: u64) -> StateSample {
    StateSample {
        seq,
        publish_ns: now_ns(),
        period_ns: 1_000_000,
        incarnation: 1,
        u_applied: 0.0,
        theta: 0.1,
        theta_dot: 0.0,
        y: 0.1,
        omega0: 2.5,
        model: 0,
        layout_version: WIRE_VERSION,
        flags: 0,
        skipped_periods: 0,
    }
}

fn torque(seq: u64, state_recv_ns: u64) -> TorqueSample {
    TorqueSample {
        seq,
        session: 1,
        incarnation: 1,
        state_recv_ns,
        publish_ns: now_ns(),
        compute_ns: 0,
        u: -(seq as f64),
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

/// The peer process. Does nothing in a normal test run.
#[test]
fn child_entry() {
    let Some((role, domain)) = role() else {
        return;
    };
    match role.as_str() {
        "echo" => echo_controller(&domain),
        "sigkill" => {
            let ports = ControllerPorts::new(&domain).unwrap();
            println!("READY");
            std::mem::forget(ports);
            // SAFETY: plain system calls.
            unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
            unreachable!();
        }
        other => panic!("unknown role {other}"),
    }
}

fn echo_controller(domain: &str) {
    let ports = ControllerPorts::new(domain).unwrap();
    assert!(
        ports
            .wait_for_peer(Duration::from_secs(20), &|| false)
            .unwrap(),
        "plant never appeared"
    );
    let mut expected = 0;
    while expected < N {
        let start = Instant::now();
        let s = loop {
            if let Some(s) = ports.try_recv_state().unwrap() {
                break s;
            }
            assert!(start.elapsed() < SPIN_LIMIT, "state {expected} never came");
            std::hint::spin_loop();
        };
        assert_eq!(s.seq, expected, "state out of order or lost");
        assert_eq!(s.validate(), Ok(()));
        ports.publish_torque(&torque(s.seq, now_ns())).unwrap();
        expected += 1;
    }
    println!("ECHOED {expected}");
}

#[test]
fn round_trip_1000_in_order_and_nothing_left() {
    let domain = unique_domain("rt");
    let mut ch = child("child_entry", "echo", &domain).spawn().unwrap();
    let out = lines(ch.stdout.take().unwrap());

    let plant = PlantPorts::new(&domain).unwrap();
    assert!(
        plant
            .wait_for_peer(Duration::from_secs(20), &|| false)
            .unwrap(),
        "controller never appeared"
    );
    let mut rtt = Vec::with_capacity(N as usize);
    for k in 0..N {
        let s = state(k);
        plant.publish_state(&s).unwrap();
        let start = Instant::now();
        let t = loop {
            if let Some(t) = plant.try_recv_torque().unwrap() {
                break t;
            }
            assert!(start.elapsed() < SPIN_LIMIT, "torque {k} never came");
            std::hint::spin_loop();
        };
        rtt.push(now_ns() - s.publish_ns);
        assert_eq!(t.seq, k, "torque out of order or lost");
        assert_eq!(t.u, -(k as f64));
        assert_eq!(t.validate(), Ok(()));
    }
    assert!(plant.try_recv_torque().unwrap().is_none(), "extra torque");
    let status = wait_exit(&mut ch, Duration::from_secs(20));
    assert!(status.success(), "controller failed: {status:?}");
    let out = rest(&out);
    assert!(out.iter().any(|l| l.contains("ECHOED 1000")), "{out:?}");
    drop(plant);

    rtt.sort_unstable();
    eprintln!(
        "round trip (spin, {} build): p50 {} ns, p99 {} ns, max {} ns",
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
        rtt[rtt.len() / 2],
        rtt[rtt.len() * 99 / 100],
        rtt[rtt.len() - 1]
    );
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new());
}

#[test]
fn stale_resources_of_a_killed_peer_are_cleaned() {
    let domain = unique_domain("kill");
    let mut ch = child("child_entry", "sigkill", &domain).spawn().unwrap();
    let status = wait_exit(&mut ch, Duration::from_secs(20));
    assert!(!status.success());
    let stale = leftover_files(&domain);
    assert!(!stale.is_empty(), "a SIGKILLed node should leave files");

    let plant = PlantPorts::new(&domain).unwrap();
    assert_eq!(
        plant.startup_cleanup().cleaned,
        1,
        "{:?}",
        plant.startup_cleanup()
    );
    assert_eq!(plant.startup_cleanup().failed, 0);
    assert!(
        !plant.peer_connected(),
        "the dead controller's ports are gone"
    );
    drop(plant);
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new());
}

#[test]
fn domains_are_isolated_and_events_work_in_process() {
    let a = unique_domain("isoA");
    let b = unique_domain("isoB");
    let plant = PlantPorts::new(&a).unwrap();
    let other = ControllerPorts::new(&b).unwrap();
    assert!(
        !plant
            .wait_for_peer(Duration::from_millis(200), &|| false)
            .unwrap()
    );
    other.publish_torque(&torque(7, 0)).unwrap();
    assert!(plant.try_recv_torque().unwrap().is_none());
    assert!(!plant.wait_torque_event(Duration::from_millis(20)).unwrap());

    // Same domain: the event wakes, and a zero timeout never blocks.
    let ctrl = ControllerPorts::new(&a).unwrap();
    assert!(
        plant
            .wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap()
    );
    assert!(
        ctrl.wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap()
    );
    let t0 = Instant::now();
    assert!(!plant.wait_torque_event(Duration::ZERO).unwrap());
    assert!(!plant.wait_torque_event(Duration::from_nanos(500)).unwrap());
    assert!(t0.elapsed() < Duration::from_millis(100));
    ctrl.publish_torque(&torque(1, 0)).unwrap();
    ctrl.publish_torque(&torque(2, 0)).unwrap();
    assert!(plant.wait_torque_event(Duration::from_secs(1)).unwrap());
    assert_eq!(
        plant.drain_events().unwrap(),
        0,
        "timed_wait drained everything"
    );
    assert_eq!(plant.try_recv_torque().unwrap().map(|t| t.seq), Some(1));
    assert_eq!(plant.try_recv_torque().unwrap().map(|t| t.seq), Some(2));
    assert!(plant.try_recv_torque().unwrap().is_none());

    // A slow reader loses nothing for BUFFER samples.
    for k in 0..runtime::transport::BUFFER as u64 {
        plant.publish_state(&state(k)).unwrap();
    }
    for k in 0..runtime::transport::BUFFER as u64 {
        assert_eq!(ctrl.try_recv_state().unwrap().map(|s| s.seq), Some(k));
    }
    assert!(ctrl.try_recv_state().unwrap().is_none());

    // A second controller is refused by name (the services would admit a second writer).
    let e = ControllerPorts::new(&a).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "another controller already runs in domain {a} (pid {}): stop it first, or give this one another --domain",
            std::process::id()
        )
    );

    drop((plant, ctrl, other));
    assert_eq!(leftover_files(&a), Vec::<PathBuf>::new());
    assert_eq!(leftover_files(&b), Vec::<PathBuf>::new());
}

#[test]
fn cleanup_domain_removes_a_killed_peer_without_opening_services() {
    let domain = unique_domain("cdom");
    let mut ch = child("child_entry", "sigkill", &domain).spawn().unwrap();
    assert!(!wait_exit(&mut ch, Duration::from_secs(20)).success());
    assert!(!leftover_files(&domain).is_empty());
    let r = runtime::transport::cleanup_domain(&domain).unwrap();
    assert_eq!((r.cleaned, r.failed), (1, 0));
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new());
}

#[test]
fn event_wait_timeout_is_precise() {
    let domain = unique_domain("tmo");
    let plant = PlantPorts::new(&domain).unwrap();
    for (timeout, what) in [
        (Duration::from_micros(500), "500 us"),
        (Duration::from_millis(2), "2 ms"),
    ] {
        let mut v: Vec<Duration> = (0..21)
            .map(|_| {
                let t = Instant::now();
                assert!(!plant.wait_torque_event(timeout).unwrap());
                t.elapsed()
            })
            .collect();
        v.sort();
        eprintln!(
            "wait_torque_event({what}): min {:?} p50 {:?} max {:?}",
            v[0], v[10], v[20]
        );
        assert!(v[0] >= timeout, "{what}: woke early {:?}", v[0]);
        // iceoryx2's own timed_wait would take >= 8 ms here (jiffy rounding).
        assert!(
            v[10] < timeout + Duration::from_millis(2),
            "{what}: p50 {:?}",
            v[10]
        );
    }
    drop(plant);
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new());
}

/// The local half of a link between hosts (`runtime::transport::bridge`, what `pendulum-link`
/// runs beside each process): on the plant's host it reads what the plant publishes, and what it
/// writes reaches the plant and wakes it; the plant sees its peer's ports (the link's) and no
/// controller node; a second link of the domain is refused by name; its thread-safe ports share
/// the processes' shared memory. The same on the controller's host, the other way round.
#[test]
fn a_links_local_half_carries_both_streams_and_is_not_taken_for_the_peer() {
    use runtime::transport::bridge;
    let a = unique_domain("linkA");
    let plant = PlantPorts::new(&a).unwrap();
    let (inlet, outlet, node) = bridge::plant_host(&a).unwrap();
    assert!(
        plant
            .wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap(),
        "the plant sees the link's ports as its peer's"
    );
    let names: Vec<String> = runtime::transport::live_nodes(&a)
        .unwrap()
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    assert!(names.contains(&"link".to_string()), "{names:?}");
    assert!(!names.contains(&"controller".to_string()), "{names:?}");
    // plant -> link: the listener wakes and the samples come in order
    assert!(!inlet.wait(Duration::from_millis(20)).unwrap());
    plant.publish_state(&state(1)).unwrap();
    plant.publish_state(&state(2)).unwrap();
    assert!(inlet.wait(Duration::from_secs(1)).unwrap());
    assert_eq!(inlet.try_recv().unwrap().map(|s| s.seq), Some(1));
    assert_eq!(inlet.try_recv().unwrap().map(|s| s.seq), Some(2));
    assert!(inlet.try_recv().unwrap().is_none());
    // link -> plant, written from another thread (as zenoh's receive thread does)
    let outlet = std::sync::Arc::new(std::sync::Mutex::new(outlet));
    let o = std::sync::Arc::clone(&outlet);
    std::thread::spawn(move || o.lock().unwrap().publish(&torque(1, 5)).unwrap())
        .join()
        .unwrap();
    assert!(plant.wait_torque_event(Duration::from_secs(1)).unwrap());
    let t = plant.try_recv_torque().unwrap().expect("the link's torque");
    assert_eq!((t.seq, t.state_recv_ns), (1, 5));
    // one link per domain and host
    let e = bridge::plant_host(&a).unwrap_err().to_string();
    assert!(e.starts_with("another link already runs in domain"), "{e}");
    drop((inlet, outlet));
    drop(node);
    drop(plant);
    assert_eq!(leftover_files(&a), Vec::<PathBuf>::new());

    // the controller's host: torques out, states in
    let b = unique_domain("linkB");
    let ctrl = ControllerPorts::new(&b).unwrap();
    let (inlet, outlet, node) = bridge::controller_host(&b).unwrap();
    assert!(
        ctrl.wait_for_peer(Duration::from_secs(5), &|| false)
            .unwrap()
    );
    outlet.publish(&state(9)).unwrap();
    assert!(ctrl.wait_state_event(Duration::from_secs(1)).unwrap());
    assert_eq!(ctrl.try_recv_state().unwrap().map(|s| s.seq), Some(9));
    ctrl.publish_torque(&torque(9, 0)).unwrap();
    assert!(inlet.wait(Duration::from_secs(1)).unwrap());
    assert_eq!(inlet.try_recv().unwrap().map(|t| t.seq), Some(9));
    drop((inlet, outlet, node, ctrl));
    assert_eq!(leftover_files(&b), Vec::<PathBuf>::new());
}
