//! Degenerate cases end cleanly with a stated cause (SPEC 5.5): a slow nudge against the wall
//! rests instead of impacting, a burst of elastic impacts trips the Zeno guard, and a slide
//! that drives the pitch out of the contact geometry ends the run without NaN.

mod common;

use dfmav_model::{Disturbance, Fidelity, Input, Params, ReboundModel, State};
use dfmav_sim::plant::{Advance, Mode, Plant, PlantEvent, RestCause, ZenoSettings};

const NUDGE: &str = r#"
[run]
duration = 6.0

[initial]
x = 4.64584      # P_V1 about 0.6 mm from the wall
xdot = 0.0004    # creeping towards it below v_rest = 1e-3 m/s
z = 3.0

[[plan.phase]]
name = "creep"
shape = "lateral"
constant = 3.0
value = "measured"
rate = "measured"

[[plan.phase]]
name = "retreat"
shape = "lateral"
constant = "measured"
value = "measured"
rate = "measured"
law = { kind = "trapezoid", peak_rate = -0.5, accel = 2.0, duration = 3.0 }

[[plan.phase]]
name = "undock"
shape = "rotate"
constant = "measured"
value = "measured"
rate = 0.0
law = { kind = "accelerate", accel = -10.0 }
triggers = [{ on = "contact_lost", next = "retreat" }]
"#;

#[test]
fn a_slow_nudge_rests_on_the_wall_and_the_run_ends() {
    let report = common::run(&common::parse(NUDGE).unwrap());
    let s = &report.summary;
    // The run flies on to its duration in the safe phases, and ends in the fault it raised.
    assert_eq!(s.termination.name(), "unplanned_contact");
    assert_eq!(s.end_time, 6.0);
    assert!(
        s.impacts.is_empty(),
        "touching is not an impact: {:?}",
        s.impacts
    );
    assert_eq!(s.rests.len(), 1, "{:?}", s.rests);
    assert_eq!(s.rests[0].cause, RestCause::SlowApproach);
    // The plan did not expect contact: fault, undock, retreat.
    assert_eq!(s.faults.first().map(|f| f.kind), Some("unplanned_contact"));
    assert_eq!(s.releases.len(), 1);
    assert!(s.finite && s.input_box_ok);
    assert!(s.final_state.x < 4.6, "{:?}", s.final_state);
}

#[test]
fn repeated_elastic_impacts_trip_the_zeno_guard() {
    // A vehicle tilted towards the wall with a bouncy, barely damped wall: every impact is
    // elastic and the bounces come faster and faster.
    let mut params = Params::<f64>::paper();
    params.restitution = 1.0;
    params.impact_damping = 0.05;
    params = params.with_derived();
    let zeno = ZenoSettings::default();
    let mut start = State {
        xdot: 0.002,
        z: 3.0,
        theta: 0.2,
        ..State::default()
    };
    // P_V1 30 um from the wall.
    start.x = params.wall_position - 3e-5 - start.contact_point_x(&params);
    let mut plant = Plant::new(
        params,
        Fidelity::Paper,
        ReboundModel::Translational,
        zeno,
        start,
    );
    let input = Input {
        thrust: params.hover_thrust(),
        flap: 0.0,
    };
    let mut events = Vec::new();
    let h = 1e-3;
    for k in 0..5_000 {
        let t = f64::from(k) * h;
        assert_eq!(
            plant.advance(t, t + h, input, Disturbance::default(), &mut events),
            Advance::Reached
        );
        if plant.in_contact() {
            break;
        }
    }
    let impacts = events
        .iter()
        .filter(|e| matches!(e, PlantEvent::Impact(_)))
        .count();
    // The `zeno_n`-th impact inside the window is the one that rests (SPEC 5.5): the
    // earlier ones bounce.
    assert_eq!(impacts, zeno.impacts - 1, "{events:#?}");
    assert!(matches!(
        events.last(),
        Some(PlantEvent::Rest {
            cause: RestCause::Zeno,
            ..
        })
    ));
    assert!(matches!(plant.mode(), Mode::Contact { .. }));
}

#[test]
fn a_slide_past_the_geometry_limit_ends_cleanly() {
    // SPEC 10: with the plant's Coulomb friction a 0.5 m/s slide is infeasible and the pitch
    // runs away to the geometry limit in about 1.3 s.
    let text = std::fs::read_to_string(common::repo("scenarios/dock_slide_undock.toml"))
        .unwrap()
        .replace(
            "peak_rate = 0.1, accel = 0.1, duration = 6.0",
            "peak_rate = 0.5, accel = 0.5, duration = 6.0",
        );
    let report = common::run(&common::parse(&text).unwrap());
    let s = &report.summary;
    assert_eq!(s.termination.name(), "geometry_failure");
    assert!(s.faults.iter().any(|f| f.kind == "geometry_limit"));
    assert!(s.finite, "no NaN");
    assert!(s.input_box_ok);
    let docked = s.impacts[0].t;
    let runaway = report.outcome.end_time - docked;
    assert!((0.8..2.5).contains(&runaway), "ran away in {runaway} s");
    let state = &s.final_state;
    for v in [
        state.x,
        state.xdot,
        state.z,
        state.zdot,
        state.theta,
        state.thetadot,
    ] {
        assert!(v.is_finite());
    }
}

#[test]
fn a_slow_touch_pushed_away_is_an_elastic_impact_not_a_rest() {
    // SPEC 5.5: rest needs F_X >= 0; with F_X < 0 the (slow) impact is elastic.
    let params = Params::<f64>::paper();
    let mut start = State {
        xdot: 5e-4,
        z: 3.0,
        theta: -0.05, // thrust tilted away from the wall: F_X < 0
        ..State::default()
    };
    start.x = params.wall_position - 1e-7 - start.contact_point_x(&params);
    let mut plant = Plant::new(
        params,
        Fidelity::Paper,
        ReboundModel::Translational,
        ZenoSettings::default(),
        start,
    );
    let input = Input {
        thrust: params.hover_thrust(),
        flap: 0.0,
    };
    let mut events = Vec::new();
    plant.advance(0.0, 1e-3, input, Disturbance::default(), &mut events);
    match events.as_slice() {
        [PlantEvent::Impact(impact)] => {
            assert!(impact.lateral_force < 0.0);
            assert_eq!(impact.kind, dfmav_model::ImpactKind::Elastic);
        }
        other => panic!("expected one elastic impact, got {other:?}"),
    }
    assert!(!plant.in_contact());
}

#[test]
fn painleve_ends_a_rigid_run_with_its_cause() {
    // SPEC 4: with strong Coulomb friction, sliding down makes 1 + k <= 0 in the rigid
    // fidelity. The docking reset leaves P_V1 sliding down, so the run ends there.
    let text = std::fs::read_to_string(common::repo("scenarios/dock_slide_undock.toml"))
        .unwrap()
        .replace("duration = 30.0", "duration = 30.0\nfidelity = \"rigid\"")
        .replace("[plan]", "[vehicle]\ncoulomb_friction = 3.0\n\n[plan]");
    let report = common::run(&common::parse(&text).unwrap());
    let s = &report.summary;
    assert_eq!(s.termination.name(), "painleve");
    assert_eq!(s.impacts.len(), 1);
    assert!((report.outcome.end_time - s.impacts[0].t).abs() < 1e-3);
    assert!(s.finite && s.input_box_ok);
    assert!(!s.succeeded());
}
