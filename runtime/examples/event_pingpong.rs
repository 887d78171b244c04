//! A bare iceoryx2 event ping-pong between two pinned SCHED_FIFO processes at a fixed period:
//! the baseline of `--wake event`. The parent notifies every period (absolute sleep), the child
//! wakes on `blocking_wait` and notifies back, the parent wakes on `blocking_wait`. Round trip =
//! parent's wake on the answer − parent's time just before its notify (CLOCK_MONOTONIC, ns).
//!
//! `cargo run --release -p runtime --example event_pingpong -- <period_ms> <cycles>`
//! Prints one JSON object: {"period_ms", "cycles", "round_trip_ns": {p50, p90, p99, max}}.

use std::time::Duration;

use iceoryx2::prelude::*;
use runtime::clock::{now_ns, sleep_until_ns};
use runtime::rt::{RtRequest, apply};

fn ports(
    domain: &str,
) -> (
    Node<ipc::Service>,
    event::PortFactory<ipc::Service>,
    event::PortFactory<ipc::Service>,
) {
    let cfg = runtime::transport::domain_config(domain).expect("config");
    let node = runtime::transport::create_node(domain, &cfg, "example").expect("node");
    let ping = node
        .service_builder(&"bare/ping".try_into().unwrap())
        .event()
        .open_or_create()
        .expect("ping");
    let pong = node
        .service_builder(&"bare/pong".try_into().unwrap())
        .event()
        .open_or_create()
        .expect("pong");
    (node, ping, pong)
}

use iceoryx2::service::port_factory::event;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("child") {
        let domain = &args[2];
        let n: usize = args[3].parse().unwrap();
        let (_node, ping, pong) = ports(domain);
        let listener = ping.listener_builder().create().unwrap();
        let notifier = pong.notifier_builder().create().unwrap();
        apply(&RtRequest {
            cpu: Some(1),
            priority: Some(80),
            mlock: true,
            cpu_dma_latency_us: None,
        });
        println!("ready");
        for _ in 0..n {
            listener.blocking_wait(|_| {}).unwrap();
            notifier.notify().unwrap();
        }
        return;
    }
    let period_ms: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let domain = format!("bare{}", std::process::id());
    let (_node, ping, pong) = ports(&domain);
    let notifier = ping.notifier_builder().create().unwrap();
    let listener = pong.listener_builder().create().unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["child", &domain, &n.to_string()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::BufRead;
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(100));
    apply(&RtRequest {
        cpu: Some(0),
        priority: Some(80),
        mlock: true,
        cpu_dma_latency_us: None,
    });
    let period = (period_ms * 1e6) as u64;
    let t0 = now_ns() + 50_000_000;
    let mut rtt = Vec::with_capacity(n);
    for k in 0..n {
        sleep_until_ns(t0 + k as u64 * period);
        let a = now_ns();
        notifier.notify().unwrap();
        listener.blocking_wait(|_| {}).unwrap();
        rtt.push(now_ns() - a);
    }
    child.wait().unwrap();
    // release the ports and the node, then remove what is left of the domain (iceoryx2 keeps
    // its node-counter segment in /dev/shm otherwise)
    drop((notifier, listener, ping, pong, _node));
    if let Err(e) = runtime::transport::clean_domain(&domain) {
        eprintln!("event_pingpong: cleaning domain {domain}: {e:#}");
    }
    rtt.sort_unstable();
    let q = |p: f64| rtt[((rtt.len() as f64 * p) as usize).min(rtt.len() - 1)];
    println!(
        "{{\"period_ms\": {period_ms}, \"cycles\": {n}, \"round_trip_ns\": {{\"p50\": {}, \"p90\": {}, \"p99\": {}, \"max\": {}}}}}",
        q(0.5),
        q(0.9),
        q(0.99),
        rtt[rtt.len() - 1]
    );
}
