//! Docking that survives an uncertain wall (docs/robustness.md): the `robust` plan across the
//! controller's wall interval `[4.9, 5.1]` m at 1, 2 and 5 ms ticks, with the plant's drag and
//! Coulomb friction off by +-30 %, walls outside the interval, and the paper plan across the
//! interval. About 400 runs of ~40 s each, spread over two threads.

mod common;

use dfmav_scenario::Scenario;

/// What a run's summary says, read in one place (the summary's shape may change).
#[derive(Debug)]
struct Outcome {
    wall: f64,
    tick_ms: i64,
    /// How the run ended ([`dfmav_sim::Termination::name`]).
    termination: &'static str,
    faults: Vec<&'static str>,
    releases: usize,
    /// `(inelastic, F_X / alpha_V_dot, contact speed)` of every impact, in order.
    impacts: Vec<(bool, f64, f64)>,
    /// The phases visited, in order.
    phases: Vec<String>,
    /// The impact times, s.
    impact_times: Vec<f64>,
}

fn outcome(scenario: &Scenario, wall: f64, tick_ms: i64) -> Outcome {
    let report = common::run(scenario);
    let s = &report.summary;
    Outcome {
        wall,
        tick_ms,
        termination: s.termination.name(),
        faults: s.faults.iter().map(|f| f.kind).collect(),
        releases: s.releases.len(),
        impacts: s
            .impacts
            .iter()
            .map(|i| {
                (
                    i.kind == "inelastic",
                    i.f_x / i.contact_speed,
                    i.contact_speed,
                )
            })
            .collect(),
        phases: s.phases.iter().map(|p| p.phase.clone()).collect(),
        impact_times: s.impacts.iter().map(|i| i.t).collect(),
    }
}

/// The plant's drag and Coulomb friction as multiples of their defaults (the controller's
/// nominal values are not touched).
#[derive(Clone, Copy)]
struct Plant {
    drag: f64,
    friction: f64,
}

const NOMINAL: Plant = Plant {
    drag: 1.0,
    friction: 1.0,
};

/// Flies `file` against every wall in `walls` (cm) at every tick in `ticks` (ms).
fn sweep(file: &str, walls: &[i64], ticks: &[i64], plant: Plant) -> Vec<Outcome> {
    let base = common::scenario(file);
    let cases: Vec<(f64, i64)> = ticks
        .iter()
        .flat_map(|&tick| walls.iter().map(move |&cm| (cm as f64 / 100.0, tick)))
        .collect();
    let run = |&(wall, tick_ms): &(f64, i64)| {
        let mut scenario = base.clone();
        let config = &mut scenario.config;
        config.truth.wall_position = wall;
        config.truth.ram_drag *= plant.drag;
        config.truth.coulomb_friction *= plant.friction;
        config.tick_nanos = tick_ms * 1_000_000;
        outcome(&scenario, wall, tick_ms)
    };
    let (first, second) = cases.split_at(cases.len() / 2);
    std::thread::scope(|scope| {
        let other = scope.spawn(|| second.iter().map(run).collect::<Vec<_>>());
        let mut outcomes: Vec<_> = first.iter().map(run).collect();
        outcomes.extend(other.join().expect("the second half ran"));
        outcomes
    })
}

fn threshold() -> f64 {
    dfmav_model::inelastic_threshold(&dfmav_model::Params::<f64>::paper()).unwrap()
}

const INTERVAL: std::ops::RangeInclusive<i64> = 490..=510;
const TICKS: [i64; 3] = [1, 2, 5];

/// Inside the interval: the first contact docks with the margin, the slide and release follow,
/// the run completes without a fault. Returns the smallest ratio.
fn assert_docks_at_first_contact(outcomes: &[Outcome]) -> f64 {
    let margin = 1.25 * threshold();
    let mut smallest = f64::INFINITY;
    for o in outcomes {
        let first = o.impacts.first();
        assert!(
            first.is_some_and(|i| i.0),
            "not inelastic at first contact: {o:?}"
        );
        assert_eq!(o.impacts.len(), 1, "{o:?}");
        assert!(
            o.termination == "mission_complete" && o.faults.is_empty(),
            "{o:?}"
        );
        assert_eq!(o.releases, 1, "{o:?}");
        let ratio = first.map_or(0.0, |i| i.1);
        assert!(ratio >= margin, "ratio {ratio} below {margin}: {o:?}");
        smallest = smallest.min(ratio);
    }
    smallest
}

#[test]
fn robust_plan_docks_at_the_first_contact_for_every_wall_in_the_interval() {
    let walls: Vec<i64> = INTERVAL.collect();
    let outcomes = sweep("robust_dock.toml", &walls, &TICKS, NOMINAL);
    assert_eq!(outcomes.len(), 63);
    let smallest = assert_docks_at_first_contact(&outcomes);
    // The prediction is conservative: the plant's drag (1.0) is above the nominal 0.5.
    assert!(smallest >= 1.4 * threshold(), "smallest ratio {smallest}");
    // The contact speed stays below the design bound of 0.47 m/s.
    let fastest = outcomes
        .iter()
        .filter_map(|o| o.impacts.first().map(|i| i.2))
        .fold(0.0, f64::max);
    assert!(fastest <= 0.47, "fastest contact {fastest} m/s");
}

#[test]
fn robust_plan_survives_drag_and_friction_off_by_30_percent() {
    let walls: Vec<i64> = INTERVAL.collect();
    for (drag, friction) in [(0.7, 1.0), (1.3, 1.0), (1.0, 0.7), (1.0, 1.3)] {
        let outcomes = sweep("robust_dock.toml", &walls, &TICKS, Plant { drag, friction });
        let smallest = assert_docks_at_first_contact(&outcomes);
        assert!(smallest.is_finite(), "drag x{drag}, friction x{friction}");
    }
}

#[test]
fn robust_plan_completes_for_walls_outside_the_interval() {
    // A rebound and a redock are allowed; no fault.
    let walls: Vec<i64> = (480..490).chain(511..=520).collect();
    for o in sweep("robust_dock.toml", &walls, &TICKS, NOMINAL) {
        assert!(
            o.termination == "mission_complete" && o.faults.is_empty(),
            "{o:?}"
        );
        // A docking that does not hold (released while the pitch turns to the slide's) is
        // pressed again: one more release before the goal's.
        assert!((1..=2).contains(&o.releases), "{o:?}");
        assert!(o.impacts.last().is_some_and(|i| i.0), "{o:?}");
        assert!(o.impacts.len() <= 4, "{o:?}");
    }
}

#[test]
fn paper_plan_never_docks_as_a_re_hit_and_redocks_beyond_the_nominal_wall() {
    // Issue 19, section 3. 12 of these 21 walls used to dock as an inelastic re-hit 2.6 to 4.3 ms
    // after an elastic impact: the recovery's attitude kick swung the contact point back into
    // the wall. The bumpless recovery turns the vehicle no faster than the rebound lets the
    // contact point clear: no docking within 50 ms of a rebound, at any tick.
    let walls: Vec<i64> = INTERVAL.collect();
    let outcomes = sweep("paper_dock_undock.toml", &walls, &TICKS, NOMINAL);
    for o in &outcomes {
        for (pair, times) in o.impacts.windows(2).zip(o.impact_times.windows(2)) {
            let docked_at_once = pair[1].0 && !pair[0].0 && times[1] - times[0] < 0.05;
            assert!(!docked_at_once, "a re-hit docking: {o:?}");
        }
        if o.wall <= 5.0 + 1e-9 {
            // Up to the nominal wall the paper's redock (0.1 m/s, then 0.2 m/s^2 from 0.45 m
            // before the nominal wall) docks.
            assert!(
                o.termination == "mission_complete" && o.faults.is_empty(),
                "{o:?}"
            );
            assert_eq!(o.releases, 1, "{o:?}");
            let expected = [
                "hover", "dock", "recovery", "approach", "push", "slide", "hold", "rotate",
                "depart",
            ];
            assert_eq!(o.phases, expected, "{o:?}");
        } else {
            // Beyond it the push runs longer before the contact: a faster, elastic second
            // attempt. Before issue 19's redock it rebounded again and again
            // (`repeated_rebounds`); now it backs off, creeps and presses until a contact docks
            // (SPEC 13), then slides as the paper does.
            assert!(
                o.termination == "mission_complete" && o.faults.is_empty(),
                "{o:?}"
            );
            assert_eq!(o.releases, 1, "{o:?}");
            assert_eq!(
                o.phases[..6],
                ["hover", "dock", "recovery", "approach", "push", "back_off"],
                "{o:?}"
            );
            assert!(o.impacts.last().is_some_and(|i| i.0), "{o:?}");
            assert!(o.phases.iter().any(|p| p == "slide"), "{o:?}");
        }
    }
    // Every wall of the interval reaches the goal, at every tick (before the redock: the 11
    // walls up to the nominal one).
    assert_eq!(outcomes.len(), 63);
    for tick in TICKS {
        let complete = outcomes
            .iter()
            .filter(|o| o.tick_ms == tick && o.termination == "mission_complete")
            .count();
        assert_eq!(complete, 21, "at a {tick} ms tick");
    }
}

/// The robust scenario's text with `extra` appended to its `[plan]` table (the last table).
fn robust_with(extra: &str) -> String {
    let text = std::fs::read_to_string(common::repo("scenarios/robust_dock.toml")).unwrap();
    format!("{text}{extra}\n")
}

#[test]
fn robust_plan_requirements_come_from_the_scenario_and_unreachable_ones_are_errors() {
    let scenario = common::parse(&robust_with("")).unwrap();
    assert_eq!(scenario.phase_names[3], "approach");
    assert!(scenario.config.plan.docked.is_some());
    // Both requirements cannot hold: the error names the key and the best reachable values.
    let error = common::parse(&robust_with(
        "[plan.approach]\nmargin = 2.0\nmax_contact_speed = 0.4",
    ))
    .unwrap_err();
    assert_eq!(error.key, "plan.approach");
    assert!(error.message.contains("reachable: margin 1.045"), "{error}");
    assert!(error.message.contains("0.684 m/s"), "{error}");
    let error = common::parse(
        &(common::paper_with_run("duration = 1.0") + "[plan.approach]\nmargin = 1.3\n"),
    )
    .unwrap_err();
    assert_eq!(error.key, "plan.approach");
    // A custom plan names its docking phase; an exponential law is a law kind.
    let custom = r#"
[run]
duration = 1.0
[plan]
docked = "on_wall"
[[plan.phase]]
name = "go"
shape = "lateral"
constant = 3.0
value = 0.0
rate = 0.02
law = { kind = "exponential", gain = 1.4, until_rate = 0.4 }
[[plan.phase]]
name = "on_wall"
shape = "slide"
"#;
    let scenario = common::parse(custom).unwrap();
    assert_eq!(scenario.config.plan.docked, Some(1));
    let error = common::parse(&custom.replace("gain = 1.4", "gain = -1.4")).unwrap_err();
    assert_eq!(error.key, "plan.phase[0].law.gain");
    let error =
        common::parse(&custom.replace("docked = \"on_wall\"", "docked = \"go\"")).unwrap_err();
    assert!(
        error
            .message
            .contains("docked must be a wall-contact phase"),
        "{error}"
    );
}

#[test]
fn robust_plan_without_a_wall_gives_up_with_a_fault() {
    // No wall within 0.3 m past the far end's contact point: `wall_not_found`, retreat, no contact.
    let mut scenario = common::scenario("robust_dock.toml");
    scenario.config.truth.wall_position = 6.0;
    let o = outcome(&scenario, 6.0, 1);
    assert_eq!(o.termination, "wall_not_found", "{o:?}");
    assert_eq!(o.faults, ["wall_not_found"], "{o:?}");
    assert!(o.impacts.is_empty(), "{o:?}");
    let report = common::run(&scenario);
    assert!(report.summary.phases.iter().any(|p| p.phase == "retreat"));
    assert!(
        report.summary.final_state.x < 5.0,
        "{:?}",
        report.summary.final_state
    );
}

/// A docking plan whose approach crawls at 1 cm/s towards the wall and never gets there in
/// the run: the approach's time bound (SPEC 13) names it, where the run used to end
/// `completed` without a contact.
const CRAWL: &str = r#"
[run]
duration = 60.0

[initial]
x = 3.0
z = 3.0

[plan]
goal = "hold"
safe_free_flight = "retreat"
safe_contact = "hold"

[[plan.phase]]
name = "hover"
shape = "lateral"
constant = 3.0
value = 3.0
rate = 0.0
triggers = [{ elapsed = 1.0, next = "crawl" }]

[[plan.phase]]
name = "crawl"
shape = "lateral"
law = { kind = "accelerate", accel = 0.1, until_rate = 0.01 }
triggers = [{ on = "docked", next = "hold" }, { wall_distance_below = 0.38, next = "push" }]

[[plan.phase]]
name = "push"
shape = "lateral"
law = { kind = "accelerate", accel = 0.2 }
triggers = [{ on = "docked", next = "hold" }]

[[plan.phase]]
name = "hold"
shape = "slide"
constant = "measured"
value = "measured"
rate = 0.0

[[plan.phase]]
name = "retreat"
shape = "lateral"
constant = "measured"
value = "measured"
rate = "measured"
law = { kind = "trapezoid", peak_rate = -0.3, accel = 1.0, duration = 2.0 }
"#;

#[test]
fn every_approach_is_bounded_in_time_and_past_the_wall_interval() {
    // In time: 30 s of moving towards the wall without a contact.
    let report = common::run(&common::parse(CRAWL).unwrap());
    let s = &report.summary;
    assert_eq!(s.termination.name(), "wall_not_found", "{s:?}");
    let fault = &s.faults[0];
    // The crawl starts at 1 s; the bound runs out 30 s later.
    assert!((fault.t - 31.0).abs() < 0.01, "{}", fault.t);
    assert!(s.impacts.is_empty() && s.goal_time.is_none());
    assert!(s.phases.iter().any(|p| p.phase == "retreat"));
    // The same plan at 10 cm/s, with its push, docks: it reaches its goal phase,
    // `mission_complete`, with the goal's time.
    let fast = common::parse(&CRAWL.replace("until_rate = 0.01", "until_rate = 0.1")).unwrap();
    let report = common::run(&fast);
    let s = &report.summary;
    assert_eq!(s.termination.name(), "mission_complete", "{:?}", s.faults);
    let docked = s.impacts.first().map(|i| i.t).unwrap();
    assert!(
        s.goal_time.is_some_and(|t| (t - docked).abs() < 2e-3),
        "{:?}",
        s.goal_time
    );

    // Past the interval: the paper plan against a wall 0.9 m beyond its far end (5.1 m) gives up
    // 0.3 m past it, names the fault and retreats without touching anything (it closes in at
    // 1 m/s: the retreat's braking carries it another 0.3 m).
    let mut scenario = common::scenario("paper_dock_undock.toml");
    scenario.config.truth.wall_position = 6.0;
    let report = common::run(&scenario);
    let s = &report.summary;
    assert_eq!(s.termination.name(), "wall_not_found", "{s:?}");
    assert!(s.impacts.is_empty(), "{:?}", s.impacts);
    assert!(s.final_state.x < 5.0, "{:?}", s.final_state);
}

#[test]
fn theta_star_has_no_steps_outside_rotate_phases() {
    // Issue 19, section 3: the largest one-tick change of theta* in each phase (the summary's
    // `max_step_theta_ref`, the entry's step included), at the nominal wall and at both ends of
    // the interval. Before: 29.72 deg in the paper's `recovery`, 11.52 in `dock`, 8.48 in
    // `depart`; 8.68 deg in the robust plan's `depart`.
    let limit = 0.5_f64.to_radians();
    // Phases of the `rotate` shape may turn the vehicle fast.
    let rotating = ["rotate", "level", "tilt", "emergency_undock"];
    for name in ["paper_dock_undock.toml", "robust_dock.toml"] {
        for wall in [4.9, 5.0, 5.1] {
            let mut scenario = common::scenario(name);
            scenario.config.truth.wall_position = wall;
            let report = common::run(&scenario);
            for phase in &report.summary.phases {
                if rotating.contains(&phase.phase.as_str()) {
                    continue;
                }
                // After a rebound the reference continues the attitude it was tracking too
                // (before: the measured pitch, which differed from theta* by the attitude
                // tracking error, a 1.94 deg step at the paper run's rebound).
                let bound = limit;
                assert!(
                    phase.max_step_theta_ref <= bound,
                    "{name} at {wall} m: {phase:?}"
                );
            }
        }
    }
}

#[test]
fn both_plans_reach_the_goal_on_every_corner_of_the_compliance_box() {
    // Issue 19, section 4: the plant's wall law anywhere in the controller's +-50 % box (the
    // nominal law stays the paper's), with the restitution the redock is designed for (0.7).
    // The stiffest, least damped corner (2400, 25) is the worst law: no first approach docks on
    // it, and the redock's press does at its designed third contact.
    for name in ["paper_dock_undock.toml", "robust_dock.toml"] {
        for (stiffness, damping) in [(800.0, 25.0), (800.0, 75.0), (2400.0, 25.0), (2400.0, 75.0)] {
            let overrides: Vec<_> = [
                format!("vehicle.impact_stiffness={stiffness}"),
                format!("vehicle.impact_damping={damping}"),
                "vehicle.restitution=0.7".to_owned(),
            ]
            .iter()
            .map(|o| dfmav_scenario::Override::parse(o).unwrap())
            .collect();
            let scenario = common::scenario(name).with_overrides(&overrides).unwrap();
            // The controller's law is the scenario's [nominal] one, not the plant's.
            assert_eq!(scenario.config.nominal.impact_stiffness, 1600.0);
            let report = common::run(&scenario);
            let s = &report.summary;
            let case = format!("{name} at (k_e, k_d) = ({stiffness}, {damping})");
            assert_eq!(s.termination.name(), "mission_complete", "{case}: {s:?}");
            assert!(s.faults.is_empty(), "{case}: {:?}", s.faults);
            assert!(s.phases.iter().any(|p| p.phase == "slide"), "{case}");
            if (stiffness, damping) == (2400.0, 25.0) {
                // Rebounds first, then redocks through the press (on the wall by the law or by
                // the plant's resting rule, SPEC 5.5, as the press's contacts accumulate).
                assert_eq!(s.impacts[0].kind, "elastic", "{case}");
                assert!(
                    s.phases.iter().any(|p| p.phase == "press"),
                    "{case}: {:?}",
                    s.phases.iter().map(|p| &p.phase).collect::<Vec<_>>()
                );
            }
        }
    }
}
