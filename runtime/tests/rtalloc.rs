//! Tests of `runtime::rtalloc`, installed as this test binary's global allocator.
//!
//! The pool is process-wide, so every test takes `SERIAL` (a futex mutex, no allocation) and
//! runs its pool-mode work on a thread of its own; per-thread counters then see only that
//! work, and `pool_in_use` only changes through it.

use std::alloc::{GlobalAlloc, Layout};
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use runtime::rtalloc::{
    self, AllocCounts, BLOCK, POOL_BLOCKS, RtAlloc, disable_pool_for_this_thread,
    enable_pool_for_this_thread, is_pool_ptr, pool_in_use, thread_counts,
};

#[global_allocator]
static ALLOC: RtAlloc = RtAlloc;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `f` on a new thread in pool mode and returns its result.
fn in_pool_thread<R: Send + 'static>(f: impl FnOnce() -> R + Send + 'static) -> R {
    std::thread::spawn(move || {
        enable_pool_for_this_thread();
        let r = f();
        disable_pool_for_this_thread();
        r
    })
    .join()
    .unwrap()
}

fn delta(a: AllocCounts, b: AllocCounts) -> AllocCounts {
    AllocCounts {
        system: b.system - a.system,
        pool: b.pool - a.pool,
        pool_fallback: b.pool_fallback - a.pool_fallback,
    }
}

/// xorshift64*: deterministic, allocation-free randomness.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
}

#[test]
fn boxes_come_from_the_pool() {
    let _g = serial();
    let start = pool_in_use();
    let d = in_pool_thread(|| {
        let c0 = thread_counts();
        for i in 0..10_000u32 {
            let b = std::hint::black_box(Box::new([i as u8; 48]));
            assert!(is_pool_ptr(b.as_ptr()));
            assert_eq!(b[47], i as u8);
        }
        delta(c0, thread_counts())
    });
    assert_eq!(
        d,
        AllocCounts {
            system: 0,
            pool: 10_000,
            pool_fallback: 0
        }
    );
    assert_eq!(pool_in_use(), start);
}

#[test]
fn large_requests_fall_back_and_are_counted() {
    let _g = serial();
    let d = in_pool_thread(|| {
        let c0 = thread_counts();
        let v = std::hint::black_box(vec![7u8; 1024]);
        assert!(!is_pool_ptr(v.as_ptr()));
        assert_eq!(v[1023], 7);
        drop(v);
        // Over-aligned small requests fall back too.
        let layout = Layout::from_size_align(8, 128).unwrap();
        // SAFETY: non-zero size; freed with the same layout.
        unsafe {
            let p = ALLOC.alloc(layout);
            assert!(!p.is_null() && !is_pool_ptr(p) && p as usize % 128 == 0);
            ALLOC.dealloc(p, layout);
        }
        delta(c0, thread_counts())
    });
    assert_eq!(
        d,
        AllocCounts {
            system: 2,
            pool: 0,
            pool_fallback: 2
        }
    );
}

#[test]
fn non_pool_threads_use_system() {
    let _g = serial();
    let d = std::thread::spawn(|| {
        let c0 = thread_counts();
        let b = std::hint::black_box(Box::new([1u8; 48]));
        assert!(!is_pool_ptr(b.as_ptr()));
        drop(b);
        delta(c0, thread_counts())
    })
    .join()
    .unwrap();
    assert_eq!(
        d,
        AllocCounts {
            system: 1,
            pool: 0,
            pool_fallback: 0
        }
    );
}

#[test]
fn blocks_freed_on_another_thread_return_to_the_pool() {
    let _g = serial();
    let start = pool_in_use();
    let boxes: Vec<Box<[u8; 48]>> = in_pool_thread(|| {
        let mut v = Vec::with_capacity(1000); // 8 KB: System
        for i in 0..1000u32 {
            v.push(Box::new([i as u8; 48]));
        }
        assert!(v.iter().all(|b| is_pool_ptr(b.as_ptr())));
        v
    });
    assert_eq!(pool_in_use(), start + 1000);
    std::thread::spawn(move || {
        assert!(!rtalloc::pool_enabled_for_this_thread());
        for (i, b) in boxes.iter().enumerate() {
            assert!(b.iter().all(|&x| x == i as u8));
        }
        drop(boxes);
    })
    .join()
    .unwrap();
    assert_eq!(pool_in_use(), start);
}

#[test]
fn realloc_keeps_contents() {
    let _g = serial();
    let start = pool_in_use();
    in_pool_thread(|| {
        let c0 = thread_counts();
        let layout = Layout::from_size_align(16, 8).unwrap();
        // SAFETY: every pointer is used within its current size and freed once with its
        // current layout.
        unsafe {
            let p = ALLOC.alloc(layout);
            assert!(is_pool_ptr(p));
            for i in 0..16 {
                p.add(i).write(i as u8 + 1);
            }
            let q = ALLOC.realloc(p, layout, 32);
            assert_eq!(q, p, "growing within the block stays in place");
            for i in 0..16 {
                assert_eq!(q.add(i).read(), i as u8 + 1);
            }
            for i in 16..32 {
                q.add(i).write(i as u8 + 1);
            }
            let layout32 = Layout::from_size_align(32, 8).unwrap();
            let r = ALLOC.realloc(q, layout32, 200);
            assert!(!r.is_null() && !is_pool_ptr(r));
            for i in 0..32 {
                assert_eq!(r.add(i).read(), i as u8 + 1);
            }
            // And back into the pool (System → pool).
            let layout200 = Layout::from_size_align(200, 8).unwrap();
            let s = ALLOC.realloc(r, layout200, 40);
            assert!(is_pool_ptr(s));
            for i in 0..32 {
                assert_eq!(s.add(i).read(), i as u8 + 1);
            }
            ALLOC.dealloc(s, Layout::from_size_align(40, 8).unwrap());

            // alloc_zeroed zeroes a (dirty) pool block.
            let z = Layout::from_size_align(64, 64).unwrap();
            let a = ALLOC.alloc(z);
            a.write_bytes(0xAB, 64);
            ALLOC.dealloc(a, z);
            let b = ALLOC.alloc_zeroed(z);
            assert!(is_pool_ptr(b) && b as usize % 64 == 0);
            assert!((0..64).all(|i| b.add(i).read() == 0));
            ALLOC.dealloc(b, z);
        }
        let d = delta(c0, thread_counts());
        // alloc, realloc in place, realloc to 200 (fallback), realloc to 40, alloc, alloc_zeroed.
        assert_eq!(
            d,
            AllocCounts {
                system: 1,
                pool: 5,
                pool_fallback: 1
            }
        );
    });
    assert_eq!(pool_in_use(), start);
}

#[test]
fn concurrent_stress_keeps_blocks_private() {
    let _g = serial();
    let start = pool_in_use();
    const THREADS: u64 = 4;
    const OPS: u64 = 100_000;
    const LIVE: usize = 32;
    let handles: Vec<_> = (0..THREADS)
        .map(|t| {
            std::thread::spawn(move || {
                enable_pool_for_this_thread();
                let c0 = thread_counts();
                let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (t + 1));
                // (ptr, layout, pattern) of up to LIVE live blocks, on the stack.
                let mut live: [(usize, Layout, u8); LIVE] = [(0, Layout::new::<u8>(), 0); LIVE];
                let check_and_free = |(p, l, pat): (usize, Layout, u8)| {
                    let p = p as *mut u8;
                    // SAFETY: `p` is a live allocation of `l.size()` bytes owned here.
                    unsafe {
                        for i in 0..l.size() {
                            assert_eq!(*p.add(i), pat.wrapping_add(i as u8), "corrupted block");
                        }
                        ALLOC.dealloc(p, l);
                    }
                };
                for k in 0..OPS {
                    let slot = (rng.next() % LIVE as u64) as usize;
                    if live[slot].0 != 0 {
                        check_and_free(live[slot]);
                    }
                    let size = (rng.next() % 64 + 1) as usize;
                    let align = 1usize << (rng.next() % 7);
                    let l = Layout::from_size_align(size, align).unwrap();
                    let pat = (t as u8).wrapping_mul(67).wrapping_add(k as u8);
                    // SAFETY: non-zero size; written within `size`.
                    let p = unsafe { ALLOC.alloc(l) };
                    assert!(is_pool_ptr(p) && p as usize % align == 0);
                    for i in 0..size {
                        // SAFETY: inside the new allocation.
                        unsafe { p.add(i).write(pat.wrapping_add(i as u8)) };
                    }
                    live[slot] = (p as usize, l, pat);
                }
                for e in live {
                    if e.0 != 0 {
                        check_and_free(e);
                    }
                }
                let d = delta(c0, thread_counts());
                disable_pool_for_this_thread();
                d
            })
        })
        .collect();
    for h in handles {
        let d = h.join().unwrap();
        assert_eq!(
            d,
            AllocCounts {
                system: 0,
                pool: OPS,
                pool_fallback: 0
            }
        );
    }
    assert_eq!(pool_in_use(), start);
}

#[test]
fn exhaustion_falls_back_and_recovers() {
    let _g = serial();
    let start = pool_in_use();
    in_pool_thread(move || {
        let mut held: Vec<Box<[u8; 48]>> = Vec::with_capacity(POOL_BLOCKS); // System
        let c0 = thread_counts();
        for _ in start..POOL_BLOCKS {
            held.push(Box::new([3u8; 48]));
        }
        assert_eq!(pool_in_use(), POOL_BLOCKS);
        let d = delta(c0, thread_counts());
        assert_eq!((d.pool, d.system), ((POOL_BLOCKS - start) as u64, 0));

        let extra = Box::new([4u8; 48]);
        assert!(!is_pool_ptr(extra.as_ptr()));
        let d = delta(c0, thread_counts());
        assert_eq!((d.system, d.pool_fallback), (1, 1));
        drop(extra);

        held.pop();
        let again = Box::new([5u8; 48]);
        assert!(
            is_pool_ptr(again.as_ptr()),
            "a released block is found again"
        );
        drop(again);
        drop(held);
    });
    assert_eq!(pool_in_use(), start);
}

#[test]
fn prefault_touches_without_disturbing() {
    let _g = serial();
    let start = pool_in_use();
    in_pool_thread(|| {
        let b = Box::new([9u8; 48]);
        let c0 = thread_counts();
        rtalloc::prefault_pool();
        assert_eq!(thread_counts(), c0);
        assert!(b.iter().all(|&x| x == 9), "blocks in use are not written");
    });
    assert_eq!(pool_in_use(), start);
}

#[test]
fn iceoryx2_publish_allocates_only_from_the_pool() {
    let _g = serial();
    let domain = format!("rtalloc_test_{}", std::process::id());
    let d2 = domain.clone();
    let (d, received) = in_pool_thread(move || {
        let cfg = runtime::transport::domain_config(&d2).unwrap();
        // through the transport (its node-counter segment owner-only), as the processes do
        let node = runtime::transport::create_node(&d2, &cfg, "rtalloc test").unwrap();
        let service = node
            .service_builder(&"rtalloc/test".try_into().unwrap())
            .publish_subscribe::<u64>()
            .open_or_create()
            .unwrap();
        let publisher = service.publisher_builder().create().unwrap();
        let subscriber = service.subscriber_builder().create().unwrap();
        let mut received = 0u64;
        let mut publish = |v: u64| {
            publisher
                .loan_uninit()
                .unwrap()
                .write_payload(v)
                .send()
                .unwrap();
            while let Some(s) = subscriber.receive().unwrap() {
                assert_eq!(*s, v);
                received += 1;
            }
        };
        for v in 0..10 {
            publish(v);
        }
        let c0 = thread_counts();
        for v in 10..1010 {
            publish(v);
        }
        let d = delta(c0, thread_counts());
        drop((subscriber, publisher, service, node));
        (d, received)
    });
    eprintln!("iceoryx2: 1000 publishes: {d:?}, received {received}");
    assert_eq!(received, 1010);
    assert_eq!(d.system, 0, "{d:?}");
    assert!(d.pool >= 1000, "{d:?}");
    // The domain's node-counter segment is removed only by the last node to leave; the public
    // clean-up does that (temporary node, then the segment).
    runtime::transport::cleanup_domain(&domain).unwrap();
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "{left:?}");
}

/// Not asserted: prints the cost of an alloc+free pair (run with `--nocapture`).
#[test]
fn timing_pool_vs_system() {
    let _g = serial();
    const N: u32 = 1_000_000;
    fn pairs() -> f64 {
        let layout = Layout::from_size_align(48, 8).unwrap();
        for _ in 0..10_000 {
            // SAFETY: non-zero size, freed with the same layout.
            unsafe { ALLOC.dealloc(std::hint::black_box(ALLOC.alloc(layout)), layout) };
        }
        let t = Instant::now();
        for _ in 0..N {
            // SAFETY: as above.
            unsafe { ALLOC.dealloc(std::hint::black_box(ALLOC.alloc(layout)), layout) };
        }
        t.elapsed().as_nanos() as f64 / N as f64
    }
    let pool = in_pool_thread(pairs);
    let system = std::thread::spawn(pairs).join().unwrap();
    let pool4: Vec<f64> = (0..4)
        .map(|_| std::thread::spawn(|| in_pool_thread(pairs)))
        .collect::<Vec<_>>()
        .into_iter()
        .map(|h| h.join().unwrap())
        .collect();
    eprintln!(
        "alloc+free pair of 48 B: pool {pool:.1} ns, System {system:.1} ns, \
         pool with 4 concurrent threads {pool4:.1?} ns (BLOCK = {BLOCK})"
    );
}
