//! A global allocator for real-time threads: a preallocated, lock-free, O(1) pool of 64-byte
//! blocks for threads that opt in, [`System`] for everything else.
//!
//! # Why
//!
//! The real-time cycle of both processes must not call the system allocator (`malloc` may
//! take a lock, call `mmap`/`brk`/`madvise`, or fault in fresh pages). Our own code allocates
//! nothing in the cycle, but iceoryx2 0.10's `Publisher::loan_uninit` does exactly one heap
//! allocation per publish: `SampleMutUninit::new` → `ChunkMutSharedState::new` puts the
//! sample's shared state in an `Rc` (48 bytes with its counters), freed again by `send` on the
//! same thread. Every iceoryx2 0.10 send path (`loan`, `loan_uninit`, `send_copy`) goes through
//! it and there is no public API that avoids it. The usual real-time answer, used here: serve
//! such small blocks from a preallocated, locked pool on the real-time threads.
//!
//! # How
//!
//! [`RtAlloc`] is installed as the `#[global_allocator]` of a binary. By default every request
//! goes to [`System`]. A thread calls [`enable_pool_for_this_thread`] (e.g. right before its
//! loop); from then on its requests with `size <= BLOCK` and `align <= BLOCK` are served from
//! a static pool of [`POOL_BLOCKS`] blocks of [`BLOCK`] bytes (in `.bss`, page-aligned). Blocks
//! are tracked in a bitmap of `AtomicU64` (one word per 64 blocks = one 4 KiB page); a block is
//! taken by setting its bit with `fetch_or` and released by clearing it with `fetch_and`. The
//! search starts at a per-thread hint (the word of the last success), so it usually succeeds
//! on the first word. [`GlobalAlloc::dealloc`] on *any* thread recognises a pool pointer by its
//! address and clears its bit; anything else goes to [`System`].
//!
//! # Guarantees (pool mode, request that fits)
//!
//! - No lock and no syscall: atomics and thread-local `Cell`s only. Lock-free (a failed bit
//!   claim means another thread claimed that bit), not wait-free.
//! - O(1) amortised: with the hint, normally one word is inspected. Bounded: at most
//!   `POOL_BLOCKS / 64` words (64 with the default) before falling back.
//! - Bounded memory: [`POOL_BLOCKS`] × [`BLOCK`] bytes (256 KiB), reserved at link time; call
//!   [`prefault_pool`] at start-up so that no first-touch page fault happens in the loop.
//! - Thread-safe frees: a block may be freed on any thread, in pool mode or not.
//! - Freeing a pool block whose bit is clear aborts the process. That catches a second free of
//!   a block only while nobody has taken the block again: after `p = alloc`, `free(p)`,
//!   `q = alloc` with `q == p` (the pool hands the same block out again), a second `free(p)`
//!   finds the bit set (by `q`), clears it and does not abort; the block is then free while `q`
//!   still uses it, and the next allocation gives it a second owner. The bitmap cannot tell
//!   the two frees apart; only the caller's `GlobalAlloc` contract (one free per allocation)
//!   rules this out.
//!
//! # Limits
//!
//! - Only blocks of up to 64 bytes with alignment up to 64. Larger requests, and requests made
//!   while the pool is exhausted, fall back to [`System`] and are counted (`pool_fallback`, and
//!   `system`), so a test can assert that they did not happen ([`thread_counts`]).
//! - A pool block wastes the difference to 64 bytes; the pool is meant for the few small
//!   allocations of a real-time loop, not as a general-purpose allocator.
//! - The thread-local state is accessed through `thread_local!` with `const` initialisers and
//!   types without `Drop`: on Linux that is a plain `%fs`-relative access (static TLS of the
//!   executable, no lazy initialisation, no destructor registration), so it neither allocates
//!   nor recurses. (TLS of a `dlopen`ed library could allocate in `__tls_get_addr`; this
//!   module is meant to be linked into executables.)
//!
//! # Counters
//!
//! Every `alloc`, `alloc_zeroed` and `realloc` is one allocation event, counted per thread
//! ([`thread_counts`]) and process-wide ([`global_counts`]) as served by the pool or by
//! [`System`]; a pool-mode request that went to [`System`] also counts as `pool_fallback`.
//! Frees are not counted; [`pool_in_use`] gives the blocks currently taken.
//!
//! The process-wide counts are atomic `fetch_add`s and lose nothing. The per-thread counts
//! are a plain `Cell` read-modify-write: if a signal handler that allocates interrupts this
//! thread between the read and the write of a count, the handler's increment is overwritten
//! and lost from [`thread_counts`] (the pool itself stays consistent: blocks are claimed with
//! atomics). No handler these processes install allocates: signal-hook's flag handlers store
//! to an atomic, the second-SIGINT exit calls `_exit`, and iceoryx2 installs none
//! (`SignalHandlingMode::Disabled`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::ptr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// Size and maximum alignment, in bytes, of one pool block.
pub const BLOCK: usize = 64;
/// Number of blocks in the pool (a multiple of 64: one bitmap word per 64 blocks).
pub const POOL_BLOCKS: usize = 4096;
/// Bytes of the pool.
pub const POOL_BYTES: usize = BLOCK * POOL_BLOCKS;
/// Page size assumed by [`prefault_pool`] (and the pool's alignment).
const PAGE: usize = 4096;
/// Bitmap words.
const WORDS: usize = POOL_BLOCKS / 64;

const _: () = assert!(POOL_BLOCKS % 64 == 0 && WORDS.is_power_of_two());
const _: () = assert!(64 * BLOCK == PAGE, "one bitmap word covers one page");

/// One pool block: 64 bytes, 64-aligned (a cache line).
#[repr(C, align(64))]
struct Block([u8; BLOCK]);

/// The pool's memory. Page-aligned so that bitmap word `w` covers exactly page `w`.
#[repr(C, align(4096))]
struct Pool(UnsafeCell<[Block; POOL_BLOCKS]>);

// SAFETY: the allocator and `prefault_pool` access a block's memory only while holding its bit
// in `BITMAP` (taken with Acquire, released with Release), and a caller only between the
// allocation and its one free (the `GlobalAlloc` contract), so accesses through the cell do
// not race as long as callers keep that contract (see the module docs on double frees).
unsafe impl Sync for Pool {}

/// Zero-initialised, so it lives in `.bss` and costs no file size.
static POOL: Pool = Pool(UnsafeCell::new([const { Block([0; BLOCK]) }; POOL_BLOCKS]));

/// Bit `b` of word `w` set = block `64 * w + b` is taken.
static BITMAP: [AtomicU64; WORDS] = [const { AtomicU64::new(0) }; WORDS];

/// Spreads the first search word of new threads over the bitmap.
static NEXT_START: AtomicUsize = AtomicUsize::new(0);

/// A process-wide counter on its own cache line (no false sharing with its neighbours).
#[repr(align(64))]
struct PaddedCounter(AtomicU64);

static G_SYSTEM: PaddedCounter = PaddedCounter(AtomicU64::new(0));
static G_POOL: PaddedCounter = PaddedCounter(AtomicU64::new(0));
static G_FALLBACK: PaddedCounter = PaddedCounter(AtomicU64::new(0));

/// No hint yet (first pool allocation of the thread).
const NO_HINT: usize = usize::MAX;

thread_local! {
    // All `const`-initialised and without `Drop`: plain TLS slots, safe inside an allocator.
    static POOL_MODE: Cell<bool> = const { Cell::new(false) };
    static HINT: Cell<usize> = const { Cell::new(NO_HINT) };
    static T_SYSTEM: Cell<u64> = const { Cell::new(0) };
    static T_POOL: Cell<u64> = const { Cell::new(0) };
    static T_FALLBACK: Cell<u64> = const { Cell::new(0) };
}

/// Allocation events, by who served them (see the [module docs](self#counters)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AllocCounts {
    /// `alloc`/`alloc_zeroed`/`realloc` calls served by [`System`] (fallbacks included).
    pub system: u64,
    /// Calls served by the pool (including a `realloc` that stayed in its block).
    pub pool: u64,
    /// Calls made in pool mode that went to [`System`]: too big, over-aligned, or the pool
    /// was exhausted. Also counted in `system`.
    pub pool_fallback: u64,
}

/// The global allocator: [`System`] by default, the 64-byte block pool for requests of
/// threads in pool mode (see the [module docs](self)). Install it with
/// `#[global_allocator] static ALLOC: runtime::rtalloc::RtAlloc = runtime::rtalloc::RtAlloc;`.
#[derive(Debug, Clone, Copy, Default)]
pub struct RtAlloc;

/// Switches the calling thread into pool mode: from now on its allocations of up to
/// [`BLOCK`] bytes (alignment up to [`BLOCK`]) come from the pool. Does not allocate.
pub fn enable_pool_for_this_thread() {
    POOL_MODE.with(|m| m.set(true));
}

/// Switches the calling thread back to [`System`] for new allocations. Blocks it still holds
/// stay valid and are returned to the pool when freed. Does not allocate.
pub fn disable_pool_for_this_thread() {
    POOL_MODE.with(|m| m.set(false));
}

/// Whether the calling thread is in pool mode.
pub fn pool_enabled_for_this_thread() -> bool {
    POOL_MODE.with(Cell::get)
}

/// The allocation events of the calling thread since it started. Does not allocate.
pub fn thread_counts() -> AllocCounts {
    AllocCounts {
        system: T_SYSTEM.with(Cell::get),
        pool: T_POOL.with(Cell::get),
        pool_fallback: T_FALLBACK.with(Cell::get),
    }
}

/// The allocation events of all threads of the process since it started. Does not allocate.
pub fn global_counts() -> AllocCounts {
    AllocCounts {
        system: G_SYSTEM.0.load(Ordering::Relaxed),
        pool: G_POOL.0.load(Ordering::Relaxed),
        pool_fallback: G_FALLBACK.0.load(Ordering::Relaxed),
    }
}

/// Pool blocks currently taken (a sum over the bitmap words, not an atomic snapshot while
/// other threads allocate). O(`POOL_BLOCKS / 64`), does not allocate.
pub fn pool_in_use() -> usize {
    BITMAP
        .iter()
        .map(|w| w.load(Ordering::Relaxed).count_ones() as usize)
        .sum()
}

/// Whether `ptr` points into the pool (i.e. was handed out by the pool).
pub fn is_pool_ptr(ptr: *const u8) -> bool {
    block_index(ptr).is_some()
}

/// Touches every page of the pool so that none faults on first use in the real-time loop.
///
/// For each 4 KiB page it takes a free block of that page (as an allocation would), writes one
/// byte with a volatile store and releases the block again, so blocks in use by other threads
/// are never written. A page whose 64 blocks are all taken is skipped (its blocks are in use,
/// hence already touched by their owners). Call it once at start-up, before the loop, ideally
/// right after `mlockall(MCL_CURRENT | MCL_FUTURE)`: `MCL_CURRENT` already populates the pool,
/// but this makes it independent of the flags (`MCL_ONFAULT`) and of whether `mlockall` was
/// granted at all (without it, first-touch faults still move to start-up). Does not allocate;
/// does not count as allocation events.
pub fn prefault_pool() {
    for (w, word) in BITMAP.iter().enumerate() {
        let Some(bit) = claim_in_word(word) else {
            continue;
        };
        let p = block_ptr(w * 64 + bit);
        // SAFETY: we hold the block's bit, so no other owner exists while callers keep the
        // `GlobalAlloc` contract (module docs: a double free can break that); `p` is valid for
        // writes (inside the static pool).
        unsafe { ptr::write_volatile(p, 0) };
        release(w, bit);
    }
}

fn base() -> *mut u8 {
    POOL.0.get().cast::<u8>()
}

fn block_ptr(index: usize) -> *mut u8 {
    debug_assert!(index < POOL_BLOCKS);
    // `wrapping_add` keeps provenance; `index * BLOCK < POOL_BYTES` stays in bounds.
    base().wrapping_add(index * BLOCK)
}

/// The block index of a pool pointer, `None` for any other address.
fn block_index(ptr: *const u8) -> Option<usize> {
    let off = (ptr as usize).wrapping_sub(base() as usize);
    (off < POOL_BYTES).then_some(off / BLOCK)
}

/// Takes a free bit of `word`, if any (Acquire: the previous owner's writes, released when it
/// freed the block, happen before ours).
fn claim_in_word(word: &AtomicU64) -> Option<usize> {
    let mut cur = word.load(Ordering::Relaxed);
    while cur != u64::MAX {
        let bit = (!cur).trailing_zeros() as usize;
        let mask = 1u64 << bit;
        let prev = word.fetch_or(mask, Ordering::Acquire);
        if prev & mask == 0 {
            return Some(bit);
        }
        // Another thread took that bit first; `prev` already includes it.
        cur = prev;
    }
    None
}

/// Takes a free block, starting at this thread's hint; `None` if the pool is exhausted.
fn pool_take() -> Option<*mut u8> {
    let mut start = HINT.with(Cell::get);
    if start == NO_HINT {
        // Threads start on different words so they rarely contend for the same one.
        // (A stride of 9 words is coprime with the power-of-two word count.)
        start = NEXT_START.fetch_add(9, Ordering::Relaxed) & (WORDS - 1);
    }
    for i in 0..WORDS {
        let w = (start + i) & (WORDS - 1);
        if let Some(bit) = claim_in_word(&BITMAP[w]) {
            HINT.with(|h| h.set(w));
            return Some(block_ptr(w * 64 + bit));
        }
    }
    HINT.with(|h| h.set(start));
    None
}

/// Releases block `64 * w + bit` (Release: our writes happen before the next owner's).
/// Aborts if the block is not taken; a second free after the block was handed out again is
/// not detected (see the module docs).
fn release(w: usize, bit: usize) {
    let mask = 1u64 << bit;
    let prev = BITMAP[w].fetch_and(!mask, Ordering::Release);
    if prev & mask == 0 {
        // Freeing a block nobody holds: a double free (or a free of a pointer into the pool
        // that was never handed out). Panicking would allocate; abort instead.
        std::process::abort();
    }
}

fn fits(size: usize, align: usize) -> bool {
    size <= BLOCK && align <= BLOCK
}

fn bump(t: &'static std::thread::LocalKey<Cell<u64>>, g: &PaddedCounter) {
    t.with(|c| c.set(c.get() + 1));
    g.0.fetch_add(1, Ordering::Relaxed);
}

fn count_pool() {
    bump(&T_POOL, &G_POOL);
}

/// Counts an event served by [`System`]; `pool_mode` marks it as a fallback.
fn count_system(pool_mode: bool) {
    bump(&T_SYSTEM, &G_SYSTEM);
    if pool_mode {
        bump(&T_FALLBACK, &G_FALLBACK);
    }
}

impl RtAlloc {
    /// A pool block for `layout` if this thread is in pool mode and it fits and the pool is
    /// not exhausted (counted as pool); otherwise `None` with the event counted as System.
    fn try_pool(layout: Layout) -> Option<*mut u8> {
        let mode = pool_enabled_for_this_thread();
        if mode && fits(layout.size(), layout.align()) {
            if let Some(p) = pool_take() {
                count_pool();
                return Some(p);
            }
        }
        count_system(mode);
        None
    }
}

// SAFETY: pool blocks are 64 bytes and 64-aligned, so they satisfy every layout with
// `size <= 64` and `align <= 64`; a block is handed out only after its bit was claimed
// atomically, and its bit is cleared only by `dealloc`/`realloc` of a pointer into it, which
// the `GlobalAlloc` contract allows once per allocation: callers that keep the contract never
// see a block given to two owners (a double free breaks it and is caught only if the block was
// not handed out again in between, see the module docs). Everything else is forwarded to
// `System` with the caller's contract.
unsafe impl GlobalAlloc for RtAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        match Self::try_pool(layout) {
            Some(p) => p,
            // SAFETY: the caller's contract (non-zero size) is passed on unchanged.
            None => unsafe { System.alloc(layout) },
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        match Self::try_pool(layout) {
            Some(p) => {
                // SAFETY: `p` is a block we own, valid for 64 >= `layout.size()` bytes.
                unsafe { ptr::write_bytes(p, 0, layout.size()) };
                p
            }
            // SAFETY: the caller's contract is passed on unchanged.
            None => unsafe { System.alloc_zeroed(layout) },
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match block_index(ptr) {
            Some(i) => release(i / 64, i % 64),
            // SAFETY: `ptr` came from this allocator with `layout` (the caller's contract) and
            // is not a pool pointer, so `System` allocated it with `layout`.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let in_pool = block_index(ptr).is_some();
        if in_pool && new_size <= BLOCK {
            // The block already holds up to 64 bytes with alignment 64.
            count_pool();
            return ptr;
        }
        let mode = pool_enabled_for_this_thread();
        let into_pool = mode && fits(new_size, layout.align());
        if !in_pool && !into_pool {
            // System to System: let System do it (it may grow in place).
            count_system(mode);
            // SAFETY: `ptr` came from `System` with `layout`; the caller's contract holds.
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        // Pool → System, or System → pool: allocate, copy, free.
        // SAFETY: the caller guarantees that `new_size`, rounded up to `layout.align()`, does
        // not overflow `isize`, which is exactly what this constructor checks.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        let new = match Self::try_pool(new_layout) {
            Some(p) => p,
            // SAFETY: `new_size` is non-zero (caller's contract), so is `new_layout`.
            None => unsafe { System.alloc(new_layout) },
        };
        if !new.is_null() {
            // SAFETY: both regions are valid for `min(old, new)` bytes and distinct (the new
            // one was just allocated while the old one is still owned by the caller).
            unsafe { ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size)) };
            // SAFETY: `ptr` was allocated by this allocator with `layout` and is not used again.
            unsafe { self.dealloc(ptr, layout) };
        }
        new
    }
}
