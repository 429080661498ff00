//! Construction plus 100 000 ticks of the paper plan allocate nothing: a counting global
//! allocator watches this thread while the flight computer is built and flown.

#![allow(
    unsafe_code,
    reason = "a counting allocator has to implement `GlobalAlloc`"
)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{STEP_NANOS, step_free};
use dfmav_control::{Config, FlightComputer, SensorFrame};
use dfmav_model::{Input, Params, Real, State};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if WATCHING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn fly<T: Real + dfmav_control::PaperPlan>() -> (usize, State<f64>) {
    let plant = Params::<f64>::paper();
    WATCHING.with(|w| w.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut computer = FlightComputer::new(&Config::standard(T::PAPER_PLAN, STEP_NANOS)).unwrap();
    let mut state = State {
        x: 0.1,
        z: 2.8,
        ..State::default()
    };
    for k in 0..100_000 {
        let frame = SensorFrame {
            time_nanos: k * STEP_NANOS,
            state: state.cast::<T>(),
            contact: false,
            impact_count: 0,
            imu: None,
            fix: None,
        };
        let command = computer.tick(&frame);
        let input = Input {
            thrust: command.thrust.to_f64(),
            flap: command.flap.to_f64(),
        };
        state = step_free(&plant, &state, input);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    WATCHING.with(|w| w.set(false));
    (after - before, state)
}

#[test]
fn construction_and_ticks_allocate_nothing() {
    // The counter works: a Vec allocates.
    WATCHING.with(|w| w.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let probe: Vec<u8> = Vec::with_capacity(16);
    std::hint::black_box(&probe);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before);
    WATCHING.with(|w| w.set(false));

    let (allocations, state) = fly::<f64>();
    assert_eq!(allocations, 0);
    assert!(state.is_finite());
    let (allocations, _) = fly::<f32>();
    assert_eq!(allocations, 0);
}
