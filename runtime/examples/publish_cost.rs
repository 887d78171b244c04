//! Measures where the time of one periodic publish goes (loan, send, notify) and the one-way
//! latency to a spinning subscriber on the other CPU, at a given period.
//! `cargo run --release -p runtime --example publish_cost -- <period_us> <n>`

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use common::wire::{StateSample, WIRE_VERSION};
use iceoryx2::port::update_connections::UpdateConnections;
use runtime::clock::{now_ns, sleep_until_ns};
use runtime::rt::{RtRequest, apply};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let period: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10_000) * 1000;
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(300);
    let early: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0) * 1000;
    let cfg = runtime::transport::domain_config("pubcost").unwrap();
    let node = runtime::transport::create_node("pubcost", &cfg, "example").unwrap();
    let svc = node
        .service_builder(&"bench/state".try_into().unwrap())
        .publish_subscribe::<StateSample>()
        .open_or_create()
        .unwrap();
    let ev = node
        .service_builder(&"bench/state".try_into().unwrap())
        .event()
        .open_or_create()
        .unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    let notifier = ev.notifier_builder().create().unwrap();
    let recv_at = Arc::new(AtomicU64::new(0));
    let r2 = Arc::clone(&recv_at);
    let done = Arc::new(AtomicU64::new(0));
    let d2 = Arc::clone(&done);
    let cfg2 = cfg.clone();
    let ready = Arc::new(AtomicU64::new(0));
    let rd = Arc::clone(&ready);
    let h = std::thread::spawn(move || {
        let node = runtime::transport::create_node("pubcost", &cfg2, "example").unwrap();
        let svc = node
            .service_builder(&"bench/state".try_into().unwrap())
            .publish_subscribe::<StateSample>()
            .open_or_create()
            .unwrap();
        let sub = svc.subscriber_builder().create().unwrap();
        apply(&RtRequest {
            cpu: Some(1),
            priority: Some(80),
            mlock: false,
            cpu_dma_latency_us: None,
        });
        rd.store(1, Ordering::Release);
        let mut got = 0;
        while got < n {
            if let Some(s) = sub.receive().unwrap() {
                let t = now_ns();
                let _ = s.seq;
                r2.store(t, Ordering::Release);
                got += 1;
            }
            if d2.load(Ordering::Relaxed) == 1 {
                break;
            }
        }
    });
    while ready.load(Ordering::Acquire) == 0 {}
    publisher.update_connections().unwrap();
    apply(&RtRequest {
        cpu: Some(0),
        priority: Some(80),
        mlock: true,
        cpu_dma_latency_us: None,
    });
    let mut lat = vec![];
    let (mut loan, mut send, mut notify) = (vec![], vec![], vec![]);
    let t0 = now_ns() + 10_000_000;
    for k in 0..n {
        let due = t0 + k as u64 * period;
        sleep_until_ns(due - early);
        while now_ns() < due {
            std::hint::spin_loop();
        }
        let a = now_ns();
        let s = publisher.loan_uninit().unwrap();
        let b = now_ns();
        let s = s.write_payload(StateSample {
            seq: k as u64,
            publish_ns: a,
            period_ns: period,
            incarnation: 1,
            u_applied: 0.0,
            theta: 0.0,
            theta_dot: 0.0,
            y: 0.0,
            omega0: 2.5,
            model: 3,
            layout_version: WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        });
        s.send().unwrap();
        let c = now_ns();
        notifier.notify().unwrap();
        let d = now_ns();
        // wait for the receiver
        let mut r;
        loop {
            r = recv_at.load(Ordering::Acquire);
            if r >= a {
                break;
            }
        }
        lat.push(r - a);
        loan.push(b - a);
        send.push(c - b);
        notify.push(d - c);
    }
    done.store(1, Ordering::Relaxed);
    h.join().unwrap();
    for (name, v) in [
        ("one-way latency", &mut lat),
        ("loan", &mut loan),
        ("send", &mut send),
        ("notify", &mut notify),
    ] {
        v.sort_unstable();
        println!(
            "{name:>16}: p50 {:>7} ns  p90 {:>7} ns  p99 {:>7} ns",
            v[v.len() / 2],
            v[v.len() * 9 / 10],
            v[v.len() * 99 / 100]
        );
    }
}
