//! One source of truth: the scenario's defaults are the owning crates' defaults, every numeric
//! key has a range, and the documentation shows the same ranges.

use dfmav_control::{Config, ContactGains, FreeFlightGains, MeasurementLimits, PAPER_PLAN_F64};
use dfmav_model::{Intervals, Params, State};

use std::path::Path;

use super::ranges::{KEY_RANGES, range_of, ranges_markdown};
use super::*;
use dfmav_sim::plant::ZenoSettings;
use dfmav_sim::sensing::{Gust, WindStep};

#[test]
fn the_default_scenario_is_the_owning_crates_defaults() {
    let s = parse("", "empty.toml".as_ref()).unwrap();
    let standard = Config::standard(PAPER_PLAN_F64, 1_000_000);
    assert_eq!(s.config.truth, Params::default());
    // A nominal value defaults to the true one (SPEC 13); the paper's controller assumes half
    // the ram drag, as the shipped scenarios say in their `[nominal]` tables.
    assert_eq!(s.config.nominal, s.config.truth);
    assert_eq!(
        Params {
            ram_drag: 0.5,
            ..s.config.nominal
        },
        standard.params
    );
    assert_eq!(s.config.intervals, Intervals::around(&s.config.nominal));
    assert_eq!(s.config.free_flight, standard.free_flight);
    assert_eq!(s.config.free_flight, FreeFlightGains::standard());
    assert_eq!(s.config.contact, standard.contact);
    assert_eq!(s.config.contact, ContactGains::standard());
    assert_eq!(s.config.limits, MeasurementLimits::default());
    assert_eq!(s.config.limits, standard.limits);
    assert_eq!(s.config.initial, State::paper_initial());
    assert_eq!(s.config.zeno, ZenoSettings::default());
    assert_eq!(s.config.tick_nanos, standard.period_nanos);
    assert_eq!(s.phase_names.len(), PAPER_PLAN_F64.phases().count());
}

/// Every leaf of a document: (key path with `[]` for array elements, is a number).
fn leaves(value: &toml::Value, path: &str, out: &mut Vec<(String, bool)>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                leaves(v, &p, out);
            }
        }
        toml::Value::Array(items) => {
            out.push((path.to_owned(), true));
            for item in items {
                leaves(item, &format!("{path}[]"), out);
            }
        }
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push((path.to_owned(), true)),
        _ => out.push((path.to_owned(), false)),
    }
}

#[test]
fn every_numeric_key_has_a_range() {
    let mut spec = ScenarioSpec::default();
    spec.controller.free_flight.velocity_level = Some(0.1);
    spec.controller.free_flight.position_gain = Some(0.1);
    spec.controller.free_flight.velocity_gain = Some(0.1);
    spec.controller.latency_ticks = Some(2);
    spec.controller.estimator = crate::spec::EstimatorSpec {
        gyro_noise: Some(1e-4),
        accel_noise: Some(1e-3),
        gyro_bias_walk: Some(1e-4),
        accel_bias_walk: Some(1e-3),
        accel_range: Some(100.0),
        fix_position_noise: Some(1e-3),
        fix_pitch_noise: Some(1e-3),
        gate: Some(5.0),
        max_rejections: Some(20),
    };
    spec.wind.steps.push(WindStep::default());
    spec.wind.gusts.push(Gust::default());
    spec.nominal = Params::paper().map(Some);
    spec.uncertainty.wall_lower = Some(4.9);
    spec.uncertainty.wall_upper = Some(5.1);
    spec.plan.max_rebounds = Some(3);
    spec.plan.approach = Some(ApproachKeys {
        margin: Some(1.25),
        max_contact_speed: Some(0.5),
        near_contact_speed: Some(0.2),
        redock_accel: Some(0.4),
        redock_rate: Some(0.04),
        redock_restitution: Some(0.6),
    });
    let trigger = |f: fn(&mut TriggerSpec)| {
        let mut t = TriggerSpec::default();
        f(&mut t);
        t
    };
    spec.plan.phase.push(PhaseSpec {
        name: "a".into(),
        shape: ShapeSpec::Lateral,
        constant: SourceSpec::Value(1.0),
        value: SourceSpec::Value(1.0),
        rate: SourceSpec::Value(1.0),
        law: LawSpec {
            kind: LawKind::Trapezoid,
            accel: Some(1.0),
            until_rate: Some(1.0),
            peak_rate: Some(1.0),
            duration: Some(1.0),
            gain: Some(1.0),
        },
        triggers: vec![
            trigger(|t| t.elapsed = Some(1.0)),
            trigger(|t| t.at = Some(1.0)),
            trigger(|t| t.wall_distance_below = Some(1.0)),
            trigger(|t| t.value_below = Some(1.0)),
            trigger(|t| t.value_above = Some(1.0)),
        ],
    });
    let value = toml::Value::try_from(&spec).unwrap();
    let mut all = Vec::new();
    leaves(&value, "", &mut all);
    let numeric: Vec<&String> = all.iter().filter(|(_, n)| *n).map(|(k, _)| k).collect();
    assert!(numeric.len() > 100, "{}", numeric.len());
    for key in &numeric {
        assert!(
            range_of(key).is_some(),
            "`{key}` has no range in KEY_RANGES"
        );
    }
    // And no range is stale.
    for r in KEY_RANGES {
        assert!(
            numeric
                .iter()
                .any(|k| range_of(k).is_some_and(|f| f.key == r.key)),
            "`{}` is not a key",
            r.key
        );
    }
}

#[test]
fn the_documentation_shows_the_ranges() {
    let docs = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/scenario.md"
    ))
    .unwrap();
    let begin = "<!-- ranges:begin (generated: a test checks it) -->\n";
    let end = "<!-- ranges:end -->";
    let table = docs
        .split_once(begin)
        .and_then(|(_, rest)| rest.split_once(end))
        .map(|(table, _)| table)
        .unwrap_or("");
    assert_eq!(
        table,
        ranges_markdown(),
        "docs/scenario.md's range table is stale; put this between the markers:\n{}",
        ranges_markdown()
    );
}

#[test]
fn defaults_lie_inside_their_ranges() {
    // The default scenario validates: every default is inside its range.
    assert!(parse("", "empty.toml".as_ref()).is_ok());
}

#[test]
fn overrides_apply_in_order_and_are_hashed() {
    let text = "[vehicle]\nmass = 1.5\n";
    let a = Override::parse("vehicle.mass=1.6").unwrap();
    let b = Override::parse("vehicle.mass=1.7").unwrap();
    let s = parse_with(text, "t.toml".as_ref(), &[a.clone(), b.clone()]).unwrap();
    assert_eq!(s.config.truth.mass, 1.7);
    // thrust_max follows the overridden mass.
    assert_eq!(s.config.truth.thrust_max, 2.0 * 1.7 * 9.81);
    let plain = parse(text, "t.toml".as_ref()).unwrap();
    assert_ne!(s.hash(), plain.hash());
    assert_eq!(s.hash(), plain.with_overrides(&[a, b]).unwrap().hash());
}

#[test]
fn wind_steps_must_be_in_time_order() {
    let e = parse(
        "[wind]\nsteps = [{ t = 2.0, x = 1.0 }, { t = 1.0, x = 1.0 }]\n",
        "t.toml".as_ref(),
    )
    .unwrap_err();
    assert_eq!(e.key, "wind.steps[1].t");
    assert!(e.message.contains("time order"), "{e}");
}

#[test]
fn an_initial_table_sets_only_the_keys_it_names() {
    let s = parse(
        "[initial]\nxdot = 0.25\ntheta = -0.1\n",
        "initial.toml".as_ref(),
    )
    .unwrap();
    let paper = State::paper_initial();
    assert_eq!(
        s.config.initial,
        State {
            xdot: 0.25,
            theta: -0.1,
            ..paper
        }
    );
    // The keys are the state's own: any other is refused, by name.
    let error = parse("[initial]\nzz = 1.0\n", "initial.toml".as_ref()).unwrap_err();
    let message = error.to_string();
    assert!(
        message.contains("zz") && message.contains("thetadot"),
        "{message}"
    );
    // A value out of range names its key.
    let error = parse("[initial]\nthetadot = 1e9\n", "initial.toml".as_ref()).unwrap_err();
    assert!(error.to_string().contains("initial.thetadot"), "{error}");
}

/// The paper scenario as shipped.
fn paper_file() -> (String, &'static Path) {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/paper_dock_undock.toml"
    ));
    (std::fs::read_to_string(path).unwrap(), path)
}

fn set(argument: &str) -> Override {
    Override::parse(argument).unwrap()
}

#[test]
fn a_payload_the_controller_does_not_know_changes_the_plant_alone() {
    // Issue 19, section 1: the plant's mass 10 % above the controller's.
    let (text, path) = paper_file();
    let plain = parse_with(&text, path, &[]).unwrap();
    let heavy = parse_with(&text, path, &[set("vehicle.mass=1.65")]).unwrap();
    assert_eq!(heavy.config.truth.mass, 1.65);
    // Its derived thrust limit follows the true mass; the controller's stays where it was.
    assert!((heavy.config.truth.thrust_max - 2.0 * 1.65 * 9.81).abs() < 1e-12);
    let (a, b) = (
        plain.config.controller_config(),
        heavy.config.controller_config(),
    );
    assert_eq!(a.params, b.params);
    assert_eq!(a.params.mass, 1.5);
    assert_eq!(a.intervals, b.intervals);
    assert_eq!(
        dfmav_link::parameter_hash(&a),
        dfmav_link::parameter_hash(&b)
    );
    assert_eq!(
        dfmav_link::plan_hash(&a.plan),
        dfmav_link::plan_hash(&b.plan)
    );
    // And the heavier plant flies differently under the same controller.
    let run = |s: &Scenario| {
        let mut s = s.clone();
        s.config.duration_nanos = 2_000_000_000;
        crate::run(&s, None).unwrap().summary.final_state
    };
    assert_ne!(run(&plain), run(&heavy));
}

#[test]
fn the_true_wall_is_never_in_the_controllers_configuration() {
    let (text, path) = paper_file();
    let at = |wall: &str| {
        let s = parse_with(
            &text,
            path,
            &[set(&format!("vehicle.wall_position={wall}"))],
        )
        .unwrap();
        let config = s.config.controller_config();
        (
            s.config.truth.wall_position,
            dfmav_link::parameter_hash(&config),
        )
    };
    let (near, near_hash) = at("4.93");
    let (far, far_hash) = at("5.07");
    assert_eq!((near, far), (4.93, 5.07));
    assert_eq!(near_hash, far_hash);
    // The controller's own wall, though, is part of it.
    let moved = parse_with(&text, path, &[set("nominal.wall_position=5.02")]).unwrap();
    assert_ne!(
        dfmav_link::parameter_hash(&moved.config.controller_config()),
        near_hash
    );
}

#[test]
fn a_nominal_value_defaults_to_the_true_one_and_derived_ones_follow_the_nominal_set() {
    let s = parse(
        "[vehicle]\nmass = 1.65\nimpact_stiffness = 1200.0\n[nominal]\nmass = 1.5\n",
        "n.toml".as_ref(),
    )
    .unwrap();
    let (truth, nominal) = (s.config.truth, s.config.nominal);
    assert_eq!((truth.mass, nominal.mass), (1.65, 1.5));
    assert_eq!(nominal.impact_stiffness, 1200.0);
    assert!((nominal.thrust_max - 2.0 * 1.5 * 9.81).abs() < 1e-12);
    assert_eq!(nominal.impact_window, truth.impact_window);
    // A nominal law of its own has its own window.
    let s = parse("[nominal]\nimpact_damping = 40.0\n", "n.toml".as_ref()).unwrap();
    assert_eq!(
        s.config.nominal.impact_window,
        s.config.nominal.derived_impact_window().unwrap()
    );
    assert_ne!(s.config.nominal.impact_window, s.config.truth.impact_window);
    // The intervals follow the nominal values.
    let i = s.config.intervals;
    assert_eq!(
        (i.impact_damping.lower, i.impact_damping.upper),
        (20.0, 60.0)
    );
    assert!((i.wall_position.lower - 4.9).abs() < 1e-12);
}

#[test]
fn bad_nominal_and_uncertainty_values_are_named() {
    let error = parse("[nominal]\nmass = -1.0\n", "n.toml".as_ref()).unwrap_err();
    assert_eq!((error.line, error.key.as_str()), (2, "nominal.mass"));
    let error = parse("[nominal]\nthrust_min = 40.0\n", "n.toml".as_ref()).unwrap_err();
    assert_eq!(error.key, "nominal.thrust_min", "{error}");
    assert!(error.to_string().contains("nominal value"), "{error}");
    let error = parse("[uncertainty]\nwall_upper = 4.95\n", "u.toml".as_ref()).unwrap_err();
    assert_eq!(
        (error.line, error.key.as_str()),
        (2, "uncertainty.wall_upper")
    );
    assert!(error.to_string().contains("hold the nominal"), "{error}");
    let error = parse("[uncertainty]\nmass_spread = 1.0\n", "u.toml".as_ref()).unwrap_err();
    assert_eq!(error.key, "uncertainty.mass_spread");
    let error = parse("[uncertainty]\nwall_lower = 5.05\n", "u.toml".as_ref()).unwrap_err();
    assert_eq!(error.key, "uncertainty.wall_lower", "{error}");
}

#[test]
fn the_old_nominal_keys_name_their_new_place() {
    for (old, new) in MOVED_KEYS {
        let (table, field) = old.split_once('.').unwrap();
        let text = format!("[run]\nduration = 1.0\n[{table}]\n{field} = 5.0\n");
        let error = parse(&text, "old.toml".as_ref()).unwrap_err();
        assert_eq!((error.line, error.key.as_str()), (4, old), "{error}");
        assert!(error.to_string().contains(new), "{error}");
        let error = parse_with("", "old.toml".as_ref(), &[set(&format!("{old}=5.0"))]).unwrap_err();
        assert_eq!(error.key, old);
        assert!(error.to_string().contains(new), "{error}");
    }
}

#[test]
fn a_goal_names_a_phase_of_a_custom_plan_only() {
    let custom = "[plan]\ngoal = \"hoverr\"\n[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\n[[plan.phase]]\nname = \"hold\"\nshape = \"slide\"\nconstant = \"measured\"\nvalue = \"measured\"\nrate = 0.0\n";
    let error = parse(custom, "g.toml".as_ref()).unwrap_err();
    assert_eq!(error.key, "plan.goal", "{error}");
    assert!(error.to_string().contains("hoverr"), "{error}");
    let s = parse(&custom.replace("hoverr", "hold"), "g.toml".as_ref()).unwrap();
    assert_eq!(
        s.config.plan.goal,
        dfmav_control::Goal::Phase {
            phase: 1,
            after_release: false
        }
    );
    let error = parse(
        "[plan]\nbuiltin = \"paper\"\ngoal = \"depart\"\n",
        "g.toml".as_ref(),
    )
    .unwrap_err();
    assert_eq!(error.key, "plan.goal");
    // The built-in plans: a release, then `depart`.
    let s = parse("", "g.toml".as_ref()).unwrap();
    assert_eq!(
        s.config.plan.goal,
        dfmav_control::Goal::Phase {
            phase: dfmav_control::phase::DEPART,
            after_release: true
        }
    );
}
