//! Counts heap allocations, so a benchmark can report allocations per tick.
//!
//! The count is per thread: a benchmark asks about its own thread's work,
//! and one counter shared by every thread would be a cache line the
//! experiments' parallel runs fight over on every allocation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;

thread_local! {
    // A const initialiser: no lazy set-up, so no allocation inside the allocator.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // A thread being torn down has no counter left: not counted.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// Every call forwards to the system allocator unchanged; the counter is
// the only addition, so the allocator contract is the system's.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations so far on this thread.
pub fn allocations() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}
