//! The paper scenario reproduces every row of SPEC 11.

mod common;

use common::{run, scenario};

#[test]
fn paper_scenario_reproduces_spec_11() {
    let report = run(&scenario("paper_dock_undock.toml"));
    let s = &report.summary;
    assert_eq!(s.termination.name(), "mission_complete");
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    assert!(s.input_box_ok, "inputs always inside the box");
    assert!(s.finite, "no NaN");
    assert_eq!(s.impacts.len(), 2, "{:#?}", s.impacts);

    let first = &s.impacts[0];
    assert!((first.t - 14.9).abs() <= 0.3, "impact 1 at {}", first.t);
    assert_eq!(first.kind, "elastic");
    assert!((first.f_x - 1.0).abs() <= 0.3, "F_X {}", first.f_x);
    assert!(
        (first.contact_speed - 1.0).abs() <= 0.3,
        "speed {}",
        first.contact_speed
    );

    let second = &s.impacts[1];
    assert!((second.t - 27.9).abs() <= 1.5, "impact 2 at {}", second.t);
    assert_eq!(second.kind, "inelastic");
    assert!(
        (second.contact_speed - 0.22).abs() <= 0.3 * 0.22,
        "speed {}",
        second.contact_speed
    );
    assert!(
        (second.f_x - 0.57).abs() <= 0.3 * 0.57,
        "F_X {}",
        second.f_x
    );

    assert_eq!(s.releases.len(), 1, "{:?}", s.releases);
    let release = &s.releases[0];
    let expected = second.t + 8.0 + 0.2;
    assert!(
        (release.t - expected).abs() <= 0.3,
        "release at {} (expected {expected})",
        release.t
    );
    let degrees = release.theta.to_degrees();
    assert!(
        (degrees + 11.0).abs() <= 4.0,
        "theta at release {degrees} deg"
    );

    // After the release: free flight away from the wall, no further contact.
    let switches: Vec<_> = s.mode_switches.iter().map(|m| (m.from, m.to)).collect();
    assert_eq!(switches, [("FF", "VI"), ("VI", "FF")]);
    assert!(s.mode_switches[1].t >= release.t);
    assert!(s.rests.is_empty());
    assert!(
        s.final_state.xdot < 0.0 && s.final_state.x < 4.0,
        "{:?}",
        s.final_state
    );

    // Small tracking errors in every steady phase.
    for phase in &s.phases {
        match phase.phase.as_str() {
            "slide" | "hold" => assert!(phase.max_error_beta < 0.03, "{phase:?}"),
            "push" => assert!(phase.max_error_x < 0.02, "{phase:?}"),
            "dock" | "recovery" | "depart" => assert!(phase.max_error_x < 0.06, "{phase:?}"),
            _ => {}
        }
    }
}

#[test]
fn paper_rebound_map_re_hits_the_wall_within_tens_of_milliseconds() {
    // SPEC 5.4: with the paper's written rebound map the recovery cannot work. (The bumpless
    // recovery, which turns the vehicle no faster than the rebound lets the contact point
    // clear, puts the re-hit about 0.11 s after the first impact instead of milliseconds.)
    let text = common::paper_with_run("duration = 20.0\nrebound = \"paper\"");
    let report = run(&common::parse(&text).unwrap());
    let impacts = &report.summary.impacts;
    assert!(impacts.len() >= 2, "{impacts:#?}");
    let gap = impacts[1].t - impacts[0].t;
    assert!(
        gap > 0.0 && gap < 0.2,
        "second impact {gap} s after the first"
    );
}

#[test]
fn rigid_fidelity_runs_the_paper_scenario_to_a_stated_outcome() {
    let text = common::paper_with_run("fidelity = \"rigid\"");
    let rigid = run(&common::parse(&text).unwrap());
    let paper = run(&scenario("paper_dock_undock.toml"));
    let s = &rigid.summary;
    assert_eq!(s.termination.name(), "mission_complete");
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    assert_eq!(s.impacts.len(), 2);
    // Same impacts: free flight does not depend on the VI fidelity.
    for (a, b) in s.impacts.iter().zip(&paper.summary.impacts) {
        assert_eq!(a.t, b.t);
        assert_eq!(a.kind, b.kind);
    }
    // The release comes later and at a lower pitch (SPEC 4: ~40 ms later, -13.1 deg).
    let (r, p) = (&s.releases[0], &paper.summary.releases[0]);
    let delay = r.t - p.t;
    assert!(
        (0.01..0.08).contains(&delay),
        "rigid release {delay} s after the paper's"
    );
    let degrees = r.theta.to_degrees();
    assert!(
        (-16.0..-10.0).contains(&degrees),
        "rigid release at {degrees} deg"
    );
}

#[test]
fn single_precision_flight_computer_flies_the_paper_plan() {
    // `run.controller_precision = "f32"`: the firmware's flight computer, in process.
    let text = common::paper_with_run(
        "duration = 45.0\nstep = 0.001\ntick = 0.001\ncontroller_precision = \"f32\"",
    );
    let single = run(&common::parse(&text).unwrap());
    let double = run(&scenario("paper_dock_undock.toml"));
    let s = &single.summary;
    assert_eq!(s.termination.name(), "mission_complete");
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    assert!(s.input_box_ok && s.finite);
    // The same plan: an elastic impact, a recovery, an inelastic docking, one release.
    let kinds: Vec<_> = s.impacts.iter().map(|i| i.kind).collect();
    assert_eq!(kinds, ["elastic", "inelastic"], "{:#?}", s.impacts);
    assert_eq!(s.releases.len(), 1);
    let phases = |r: &dfmav_scenario::RunReport| -> Vec<String> {
        r.summary.phases.iter().map(|p| p.phase.clone()).collect()
    };
    assert_eq!(phases(&single), phases(&double));
    // Close to the double-precision run, but not bit-identical: the conversion is real.
    for (a, b) in s.impacts.iter().zip(&double.summary.impacts) {
        assert!((a.t - b.t).abs() < 0.05, "{} vs {}", a.t, b.t);
    }
    assert_ne!(s.final_state, double.summary.final_state);
    assert!((s.final_state.x - double.summary.final_state.x).abs() < 0.05);
}
