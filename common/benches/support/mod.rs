//! What both benches share: stepping a law through a recorded closed-loop run.

use std::hint::black_box;

use common::{ControlLaw, Measurement};
use criterion::Bencher;

/// Times one `step` of `law` per iteration, cycling through `ms` (the measurements of the law's
/// own closed-loop run); the law is reset when the run wraps (once per `ms.len()` steps).
pub fn step_through(b: &mut Bencher<'_>, law: &mut dyn ControlLaw, ms: &[Measurement]) {
    let mut i = 0;
    b.iter(|| {
        if i == ms.len() {
            law.reset();
            i = 0;
        }
        let a = law.step(black_box(&ms[i]));
        i += 1;
        black_box(a)
    })
}
