//! The real-time loop allocates nothing between its first and its last tick: a counting global
//! allocator, counting on the loop's thread only, is read by the tick itself. No time is asserted.
//!
//! The other allocation tests use `allocation_counter::measure`, which counts a closure on the
//! calling thread; the loop runs on a thread of its own and only its ticks can read a counter,
//! so this test keeps its own.

use rig_config::rig::LoopConfig;
use rig_controller::rt::{RtOptions, TickInfo, run_realtime};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ops::ControlFlow;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

#[test]
fn the_real_time_loop_does_not_allocate_between_ticks() {
    let cfg = LoopConfig {
        rate_hz: 2000.0,
        priority: 80,
        cpu: Some(0),
        overrun_alarm_after: 3,
        require_realtime: false,
    };
    const TICKS: u64 = 300;
    let mut first = None;
    let mut last = None;
    let mut tick = |info: &TickInfo| {
        if info.k == 1 {
            first = Some(allocs());
        }
        if info.k == TICKS - 1 {
            last = Some(allocs());
        }
        ControlFlow::Continue(())
    };
    let opts = RtOptions {
        max_ticks: Some(TICKS),
        ..RtOptions::default()
    };
    let report =
        run_realtime(&mut tick, &cfg, opts).expect("the loop runs without require_realtime");
    assert_eq!(report.ticks, TICKS);
    let (first, last) = (first.expect("tick 1 ran"), last.expect("last tick ran"));
    assert_eq!(
        last - first,
        0,
        "the loop allocated {} times in {} periods",
        last - first,
        TICKS - 2
    );
}
