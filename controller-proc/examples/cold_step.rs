//! Where the in-loop compute time goes: one law's `step` timed as the controller times it (two
//! `now()` calls around it), after the thread slept `gap` (the loop's idle time), with and
//! without a rehearsal of the step 500 µs before, beside an empty pair of `now()` calls (the
//! measurement alone) after the same sleep. Pinned, SCHED_FIFO 80, holding the CPU latency
//! target at 0 (as the loop does by default).
//!
//! ```sh
//! cargo run --release -p controller-proc --example cold_step -- [LAW] [SAMPLES]
//! ```
//! Prints, per gap (0, 0.1, 1, 10, 100 ms): p50 and p90 of (a) the empty `now()` pair,
//! (b) the step cold, (c) the step 500 µs after a rehearsal, all in ns (CLOCK_MONOTONIC).
//! With gap 0 the step runs back to back: the hot cost plus one timer read.

use common::laws::{self, LawConfig};
use common::*;
use runtime::clock::{now_ns, sleep_until_ns};

fn pct(v: &mut [u64], q: f64) -> u64 {
    v.sort_unstable();
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let kind = args
        .next()
        .map(|n| LawKind::from_name(&n).expect("a law name (controller-proc design --help)"))
        .unwrap_or(LawKind::Ppid);
    let n: usize = args.next().map_or(200, |s| s.parse().expect("SAMPLES"));
    let g = runtime::rt::apply(&runtime::rt::RtRequest {
        cpu: Some(1),
        priority: Some(80),
        mlock: true,
        cpu_dma_latency_us: Some(0),
    });
    for w in &g.warnings {
        eprintln!("cold_step: warning: {w}");
    }
    let plant = PlantParams::new(ModelKind::Inverted, 2.5, 0.1).unwrap();
    let d = Design::new(DesignParams::paper_defaults(plant)).unwrap();
    let mut law = laws::build(kind, &d, &LawConfig::default()).unwrap();
    let m = Measurement {
        r: 0.5,
        y: 0.1,
        x: [0.1, 0.0],
    };
    println!(
        "law {kind}, {n} samples per gap, CPU latency target {:?} µs; ns, p50/p90",
        g.cpu_dma_latency_us
    );
    println!("| gap | empty now() pair | step, cold | step, 500 µs after a rehearsal |");
    println!("|---|---|---|---|");
    for gap_ns in [0u64, 100_000, 1_000_000, 10_000_000, 100_000_000] {
        let (mut empty, mut cold, mut warm) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..3 * n {
            let kind = i % 3;
            let t = now_ns() + gap_ns;
            if kind == 2 && gap_ns > 500_000 {
                sleep_until_ns(t - 500_000);
                law.rehearse(&m);
            }
            if gap_ns > 0 {
                sleep_until_ns(t);
            }
            let a = now_ns();
            if kind > 0 {
                std::hint::black_box(law.step(std::hint::black_box(&m)));
            }
            let b = now_ns();
            match kind {
                0 => empty.push(b - a),
                1 => cold.push(b - a),
                _ => warm.push(b - a),
            }
            if i % 50 == 0 {
                law.reset();
            }
        }
        let f = |v: &mut Vec<u64>| format!("{} / {}", pct(v, 0.5), pct(v, 0.9));
        let warm_cell = if gap_ns > 500_000 {
            f(&mut warm)
        } else {
            "–".into()
        };
        println!(
            "| {} ms | {} | {} | {} |",
            gap_ns as f64 / 1e6,
            f(&mut empty),
            f(&mut cold),
            warm_cell
        );
    }
}
