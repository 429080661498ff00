//! Latency compensation of a full-state sensor (issue 20, section 2): with `sensors.latency_ticks`
//! from 1 to 5, the flight computer predicts the delayed measurement to now, and the paper and
//! robust scenarios fly the path they fly without latency; without the compensation
//! (`controller.latency_ticks = 0`) the same latency sends the paper plan through rebounds.

mod common;

use dfmav_scenario::{Override, Scenario};
use dfmav_sim::summary::Summary;

fn with(file: &str, settings: &[String]) -> Scenario {
    let settings: Vec<&str> = settings.iter().map(String::as_str).collect();
    common::scenario_with(file, &settings)
}

fn fly(file: &str, settings: &[String]) -> Summary {
    common::run(&with(file, settings)).summary
}

/// `(kind, t)` of every impact.
fn impacts(summary: &Summary) -> Vec<(&'static str, f64)> {
    summary.impacts.iter().map(|i| (i.kind, i.t)).collect()
}

/// With the latency compensated, each run has the impacts of the run without latency (same
/// kinds, times within 10 ms) and releases within 0.2 deg of its pitch.
fn compensated_runs_keep_their_path(file: &str, precision: &str) {
    let base = [format!("run.controller_precision=\"{precision}\"")];
    let reference = fly(file, &base);
    assert_eq!(
        reference.termination.name(),
        "mission_complete",
        "{file} without latency"
    );
    for latency in 1..=5 {
        let mut settings = base.to_vec();
        settings.push(format!("sensors.latency_ticks={latency}"));
        let run = fly(file, &settings);
        let what = format!("{file} {precision}, latency {latency} ticks");
        assert_eq!(run.termination.name(), "mission_complete", "{what}");
        assert!(run.goal_time.is_some(), "{what}: goal not reached");
        assert!(run.faults.is_empty(), "{what}: faults {:?}", run.faults);
        let (got, want) = (impacts(&run), impacts(&reference));
        assert_eq!(
            got.iter().map(|i| i.0).collect::<Vec<_>>(),
            want.iter().map(|i| i.0).collect::<Vec<_>>(),
            "{what}: impacts {got:?} vs {want:?}"
        );
        for (a, b) in got.iter().zip(&want) {
            assert!(
                (a.1 - b.1).abs() < 0.010,
                "{what}: impact at {} vs {}",
                a.1,
                b.1
            );
        }
        let (release, expected) = (&run.releases[0], &reference.releases[0]);
        assert!(
            (release.theta - expected.theta).abs() < 0.2_f64.to_radians(),
            "{what}: release at {} rad vs {} rad",
            release.theta,
            expected.theta
        );
    }
}

#[test]
fn the_paper_scenario_flies_its_path_through_latency() {
    compensated_runs_keep_their_path("paper_dock_undock.toml", "f64");
}

#[test]
fn the_robust_scenario_flies_its_path_through_latency() {
    compensated_runs_keep_their_path("robust_dock.toml", "f64");
}

#[test]
fn the_f32_flight_computer_compensates_too() {
    compensated_runs_keep_their_path("paper_dock_undock.toml", "f32");
}

#[test]
fn without_compensation_one_tick_of_latency_costs_the_paper_plan_its_docking() {
    let reference = fly("paper_dock_undock.toml", &[]);
    let uncompensated = fly(
        "paper_dock_undock.toml",
        &[
            "sensors.latency_ticks=1".to_owned(),
            "controller.latency_ticks=0".to_owned(),
        ],
    );
    // The stale velocity after the first rebound sends the recovery the wrong way: the
    // vehicle bounces off the wall again before it docks (5 impacts instead of 2).
    assert_eq!(impacts(&reference).len(), 2);
    assert!(
        uncompensated.impacts.len() > 2,
        "{:?}",
        impacts(&uncompensated)
    );
}

#[test]
fn a_latency_longer_than_the_compensation_is_refused_by_name() {
    let error = dfmav_scenario::load_with(
        &common::repo("scenarios/paper_dock_undock.toml"),
        &[Override::parse("sensors.latency_ticks=12").unwrap()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("sensors.latency_ticks") && error.contains("at most 8 ticks"),
        "{error}"
    );
    // Flying it uncompensated is a choice the file can make.
    let scenario = with(
        "paper_dock_undock.toml",
        &[
            "sensors.latency_ticks=12".to_owned(),
            "controller.latency_ticks=0".to_owned(),
        ],
    );
    assert_eq!(scenario.config.latency_ticks, 0);
    let error = dfmav_scenario::load_with(
        &common::repo("scenarios/paper_dock_undock.toml"),
        &[Override::parse("controller.latency_ticks=9").unwrap()],
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("controller.latency_ticks"), "{error}");
}
