//! Criterion benchmarks of one controller tick: `tick_ff`, `tick_vi`, `tick_supervisor`, in
//! f64 and (suffix `_f32`) single precision.
//!
//! The frames are those the flight computer saw in a simulation of the paper scenario
//! (`benches/common`): `tick_ff` replays hover and the first approach, `tick_vi` the wall
//! contact (docking, slide, hold, rotation) from a computer in the state it had at the docking,
//! `tick_supervisor` the whole 45 s with every phase change, `tick_estimated` the whole run with
//! `[sensors] kind = "imu"` on a computer with the estimator (IMU samples every tick, a fix every
//! 10). Each replay restarts from a copy of the computer taken before its first frame.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
mod common;

use common::{FrameSet, Recording, imu_recording, paper_recording};
use dfmav_control::PaperPlan;
use dfmav_model::Real;

fn replay<T: Real + PaperPlan>(c: &mut Criterion, id: &str, set: FrameSet<T>) {
    let FrameSet {
        computer: start,
        frames,
    } = set;
    assert!(!frames.is_empty(), "{id}: no frames");
    c.bench_function(id, |b| {
        let mut computer = start;
        let mut next = frames.iter();
        b.iter(|| {
            let frame = match next.next() {
                Some(frame) => frame,
                None => {
                    computer = start;
                    next = frames.iter();
                    next.next().unwrap_or(&frames[0])
                }
            };
            black_box(computer.tick(black_box(frame)))
        });
    });
}

fn run<T: Real + PaperPlan>(c: &mut Criterion, recording: &Recording, suffix: &str) {
    replay(c, &format!("tick_ff{suffix}"), recording.free_flight::<T>());
    replay(c, &format!("tick_vi{suffix}"), recording.contact::<T>());
    replay(
        c,
        &format!("tick_supervisor{suffix}"),
        recording.supervisor::<T>(),
    );
}

fn controller(c: &mut Criterion) {
    let recording = paper_recording();
    run::<f64>(c, &recording, "");
    run::<f32>(c, &recording, "_f32");
    let imu = imu_recording();
    replay(c, "tick_estimated", imu.estimated::<f64>());
    replay(c, "tick_estimated_f32", imu.estimated::<f32>());
}

criterion_group!(benches, controller);
criterion_main!(benches);
