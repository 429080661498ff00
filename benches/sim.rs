//! Criterion benchmarks of the simulator: `rk4_step` (one free-flight RK4 step of the plant),
//! `impact_locate` (a step that crosses the wall: bisection on re-integrated sub-steps, reset),
//! `paper_scenario_nolog` and `paper_scenario_log` (the whole 45 s scenario as `dfmav run`
//! runs it: with its summary, and with every tick logged to an MCAP file by the logging
//! thread), and `paper_scenario_imu_nolog` / `paper_scenario_imu_log` the same with
//! `[sensors] kind = "imu"` (the estimator, and its `/dfmav/estimate` channel).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

mod common;

use common::PAPER_SCENARIO;
use dfmav_model::{Disturbance, Fidelity, Input, Params, ReboundModel, State};
use dfmav_scenario::RunOptions;
use dfmav_sim::integrator::rk4_free;
use dfmav_sim::plant::{Plant, ZenoSettings};

fn steps(c: &mut Criterion) {
    let params = Params::<f64>::paper();
    let input = Input {
        thrust: 15.0,
        flap: 0.01,
    };
    let state = State {
        x: 1.0,
        xdot: 0.5,
        z: 3.0,
        zdot: 0.01,
        theta: 0.05,
        thetadot: 0.1,
    };
    c.bench_function("rk4_step", |b| {
        b.iter(|| {
            rk4_free(
                black_box(&params),
                black_box(&state),
                black_box(input),
                Disturbance::default(),
                black_box(1e-3),
            )
        });
    });

    // P_V1 0.5 mm from the wall at 1 m/s: the step crosses the wall half-way.
    let mut before = State {
        xdot: 1.0,
        z: 3.0,
        ..State::default()
    };
    before.x = params.wall_position - 5e-4 - before.contact_point_x(&params);
    let hover = Input {
        thrust: params.hover_thrust(),
        flap: 0.0,
    };
    let plant = Plant::new(
        params,
        Fidelity::Paper,
        ReboundModel::Translational,
        ZenoSettings::default(),
        before,
    );
    let mut events = Vec::with_capacity(4);
    c.bench_function("impact_locate", |b| {
        b.iter(|| {
            let mut p = plant.clone();
            events.clear();
            let outcome = p.advance(0.0, 1e-3, hover, Disturbance::default(), &mut events);
            black_box((outcome, events.len()))
        });
    });
}

fn scenarios(c: &mut Criterion) {
    let scenario = dfmav_scenario::parse(PAPER_SCENARIO, "paper_dock_undock.toml".as_ref())
        .expect("the paper scenario parses");
    // Both as `dfmav run` does them: with the summary, and with the log written to a file.
    c.bench_function("paper_scenario_nolog", |b| {
        b.iter(|| black_box(dfmav_scenario::run(&scenario, None).expect("runs")));
    });
    let directory = tempfile::tempdir().expect("a temporary directory");
    let path = directory.path().join("paper.mcap");
    c.bench_function("paper_scenario_log", |b| {
        b.iter(|| {
            // A fresh file each time, as a user's run writes one (`--force` adds an fsync).
            let _ = std::fs::remove_file(&path);
            let options = RunOptions {
                log: Some(path.clone()),
                ..RunOptions::default()
            };
            black_box(dfmav_scenario::run_with(&scenario, options).expect("runs"))
        });
    });
    // The same with the IMU and its estimator (issue 20): `/dfmav/estimate` at every tick too.
    let imu = dfmav_scenario::parse_with(
        PAPER_SCENARIO,
        "paper_dock_undock.toml".as_ref(),
        &[dfmav_scenario::Override::parse("sensors.kind=\"imu\"").expect("an override")],
    )
    .expect("the paper scenario with an IMU parses");
    c.bench_function("paper_scenario_imu_nolog", |b| {
        b.iter(|| black_box(dfmav_scenario::run(&imu, None).expect("runs")));
    });
    c.bench_function("paper_scenario_imu_log", |b| {
        b.iter(|| {
            let _ = std::fs::remove_file(&path);
            let options = RunOptions {
                log: Some(path.clone()),
                ..RunOptions::default()
            };
            black_box(dfmav_scenario::run_with(&imu, options).expect("runs"))
        });
    });
}

criterion_group!(benches, steps);
criterion_group! {
    name = whole_runs;
    config = Criterion::default().sample_size(20);
    targets = scenarios
}
criterion_main!(benches, whole_runs);
