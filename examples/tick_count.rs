//! Replays recorded ticks for an instruction count under callgrind (see
//! `scripts/tick_instructions.sh`): `tick_count <ff|vi|supervisor|estimated> <f64|f32>`
//! (`estimated`: the paper run with `[sensors] kind = "imu"` on a computer with the estimator). Only the
//! function `replay_ticks` is measured (`--toggle-collect`), so the simulation that records the
//! frames is not counted.

use std::hint::black_box;

#[path = "../benches/common/mod.rs"]
mod common;

use common::{FrameSet, imu_recording, paper_recording};
use dfmav_control::PaperPlan;
use dfmav_model::Real;

#[inline(never)]
fn replay_ticks<T: Real + PaperPlan>(set: &FrameSet<T>) -> f64 {
    let mut computer = set.computer;
    let mut sum = 0.0;
    for frame in &set.frames {
        sum += computer.tick(black_box(frame)).thrust.to_f64();
    }
    sum
}

fn run<T: Real + PaperPlan>(which: &str) {
    let set = match which {
        "ff" => paper_recording().free_flight::<T>(),
        "vi" => paper_recording().contact::<T>(),
        "estimated" => imu_recording().estimated::<T>(),
        _ => paper_recording().supervisor::<T>(),
    };
    let sum = replay_ticks(black_box(&set));
    println!("ticks {}", set.frames.len());
    black_box(sum);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("supervisor", String::as_str);
    match args.get(2).map(String::as_str) {
        Some("f32") => run::<f32>(which),
        _ => run::<f64>(which),
    }
}
