//! A counting global allocator, for tests that prove a piece of code (the
//! tick, a recorder push, a kinematics evaluation) allocates nothing.
//!
//! The count is per thread: the test harness's own threads (and a writer
//! thread beside the tick) allocate while the measured code runs, and those
//! are not its allocations. A test binary installs it with
//!
//! ```text
//! #[global_allocator]
//! static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;
//! ```
//!
//! and measures with [`counted`] or [`allocations`]. Without that line the
//! counts stay 0, so a test that asserts "nothing allocated" must also check
//! that something it knows to allocate is counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting allocations and reallocations per thread.
pub struct Counting;

thread_local! {
    // Const-initialised, so reading it allocates nothing.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: the slot is gone while a thread is being torn down.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: every call forwards to `System` with the same arguments.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made on this thread so far.
pub fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Runs `f`; how many allocations it made on this thread.
pub fn counted(f: impl FnOnce()) -> u64 {
    let before = allocations();
    f();
    allocations() - before
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    #[test]
    fn a_vector_push_is_counted_and_arithmetic_is_not() {
        let grown = counted(|| {
            let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(4));
            drop(v);
        });
        assert_eq!(grown, 1, "one allocation for one Vec");
        let none = counted(|| {
            std::hint::black_box(2.0_f64.sqrt());
        });
        assert_eq!(none, 0, "no allocation for a square root");
    }
}
