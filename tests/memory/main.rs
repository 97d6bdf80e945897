//! `routh simulate`'s memory does not grow with the number of samples: the
//! trajectory streams to its writer as the run goes.
//!
//! A binary of its own, because it counts every allocation of the process
//! (the other integration tests run in parallel threads).

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use routh::simulate::command::{simulate, Request};

/// The system allocator, counting the bytes in use and their peak.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's layout.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = IN_USE.fetch_add(layout.size(), Relaxed) + layout.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) };
        IN_USE.fetch_sub(layout.size(), Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// A writer that keeps nothing, counting the bytes it is given.
struct Count(usize);

impl std::io::Write for Count {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0 += buf.len();
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The heap's peak above what was in use before, and the bytes written,
/// for a ten-second run of the driven beanie with `samples` samples.
fn peak_for(samples: usize) -> (usize, usize) {
    let model = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/beanie.model");
    let request = Request {
        inputs: vec!["phi'=cos(t)".into()],
        t_end: 10.0,
        samples,
        ..Request::default()
    };
    let mut out = Count(0);
    let before = IN_USE.load(Relaxed);
    PEAK.store(before, Relaxed);
    let outcome = simulate(&model, &request, |_| {}, &mut out).expect("the beanie simulates");
    let peak = PEAK.load(Relaxed) - before;
    drop(outcome);
    (peak, out.0)
}

#[test]
fn peak_memory_does_not_grow_with_the_samples() {
    let (small, written_small) = peak_for(1_000);
    let (large, written_large) = peak_for(200_000);
    // Two hundred times the rows were written...
    assert!(
        written_large > 150 * written_small,
        "{written_small} → {written_large} bytes"
    );
    // ...in the same memory: keeping them would take tens of megabytes
    // (200 000 rows of 16 numbers are 25 MB as f64).
    assert!(
        large < small + (256 << 10),
        "peak heap {small} bytes for 1 000 samples, {large} for 200 000"
    );
    eprintln!("peak heap: {small} bytes for 1 000 samples, {large} for 200 000; wrote {written_large} bytes");
}
