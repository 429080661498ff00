//! Tail latency of the controller tick: 1 000 000 consecutive ticks of the paper plan (the
//! frames of the simulated paper scenario, replayed 22 times into fresh flight computers), each
//! timed with `Instant` into an HDR histogram; the timer's own overhead is measured the same
//! way. `cargo run --release --example tick_latency [f32]`.

use std::hint::black_box;
use std::time::Instant;

#[path = "../benches/common/mod.rs"]
mod common;

use common::{FrameSet, paper_recording};
use dfmav_control::PaperPlan;
use dfmav_model::Real;
use hdrhistogram::Histogram;

const TICKS: usize = 1_000_000;

fn report(name: &str, h: &Histogram<u64>) {
    println!(
        "{name:<16} p50 {:>6} ns  p99 {:>6} ns  p99.9 {:>6} ns  p99.99 {:>6} ns  max {:>7} ns  (n = {})",
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.99),
        h.value_at_quantile(0.999),
        h.value_at_quantile(0.9999),
        h.max(),
        h.len()
    );
}

fn measure<T: Real + PaperPlan>(label: &str) {
    let FrameSet {
        computer: start,
        frames,
    } = paper_recording().supervisor::<T>();
    let mut ticks = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
    let mut by_mode = [ticks.clone(), ticks.clone()];
    let mut timer = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
    // Warm up caches and branch predictors with one replay.
    let mut computer = start;
    for frame in &frames {
        black_box(computer.tick(black_box(frame)));
    }
    let mut computer = start;
    let mut next = frames.iter();
    for _ in 0..TICKS {
        let frame = match next.next() {
            Some(frame) => frame,
            None => {
                computer = start;
                next = frames.iter();
                next.next().expect("frames")
            }
        };
        let begin = Instant::now();
        let command = computer.tick(black_box(frame));
        let elapsed = begin.elapsed();
        black_box(command);
        let nanos = elapsed.as_nanos().max(1) as u64;
        let _ = ticks.record(nanos);
        let _ = by_mode[usize::from(frame.contact)].record(nanos);
    }
    for _ in 0..TICKS {
        let begin = Instant::now();
        let elapsed = black_box(begin).elapsed();
        let _ = timer.record(elapsed.as_nanos().max(1) as u64);
    }
    println!(
        "{label}: {TICKS} ticks of the paper plan ({} frames per replay)",
        frames.len()
    );
    report("tick + timer", &ticks);
    report("  free flight", &by_mode[0]);
    report("  wall contact", &by_mode[1]);
    report("timer alone", &timer);
}

fn main() {
    if std::env::args().any(|a| a == "f32") {
        measure::<f32>("f32");
    } else {
        measure::<f64>("f64");
    }
}
