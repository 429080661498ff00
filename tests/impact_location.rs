//! Impact location inside the step: a free-flight coast into the wall at several speeds and
//! step sizes lands the impact within 1e-9 s of the analytic time, with penetration < 1e-9 m.

use dfmav_model::{Disturbance, Fidelity, ImpactKind, Input, Params, ReboundModel, State};
use dfmav_sim::plant::{Advance, Plant, PlantEvent, ZenoSettings};

/// `(located time, analytic time, deepest penetration over the run, guard at the event)`.
fn coast(speed: f64, step: f64, offset: f64) -> (f64, f64, f64, f64) {
    let mut params = Params::<f64>::paper();
    params.ram_drag = 0.0; // a pure coast: x is linear in time, so the impact time is exact
    let start = State {
        x: 4.0 + offset,
        xdot: speed,
        z: 3.0,
        ..State::default()
    };
    let analytic = (params.wall_position - start.contact_point_x(&params)) / speed;
    let hover = Input {
        thrust: params.hover_thrust(),
        flap: 0.0,
    };
    let mut plant = Plant::new(
        params,
        Fidelity::Paper,
        ReboundModel::Translational,
        ZenoSettings::default(),
        start,
    );
    let mut events = Vec::new();
    let mut deepest = f64::NEG_INFINITY;
    for k in 0..200_000 {
        let t = k as f64 * step;
        let advance = plant.advance(t, t + step, hover, Disturbance::default(), &mut events);
        assert_eq!(advance, Advance::Reached);
        if let dfmav_sim::plant::Mode::Free(s) = plant.mode() {
            deepest = deepest.max(s.contact_point_x(&params) - params.wall_position);
        }
        if let Some(PlantEvent::Impact(impact)) = events.first() {
            let penetration = impact.before.contact_point_x(&params) - params.wall_position;
            deepest = deepest.max(penetration);
            assert_eq!(
                impact.kind,
                ImpactKind::Elastic,
                "hover thrust gives F_X = 0"
            );
            return (impact.t, analytic, deepest, penetration);
        }
    }
    panic!("no impact at speed {speed}, step {step}");
}

#[test]
fn impact_times_match_the_analytic_crossing() {
    for speed in [0.05, 0.3, 1.0, 3.0] {
        for step in [1e-4, 1e-3, 2e-3, 1e-2] {
            for offset in [0.0, 0.000_123_4, 0.017] {
                let (located, analytic, penetration, at_event) = coast(speed, step, offset);
                let error = (located - analytic).abs();
                assert!(
                    error <= 1e-9,
                    "speed {speed}, step {step}, offset {offset}: {error:e} s off"
                );
                assert!(
                    penetration <= 1e-9,
                    "speed {speed}, step {step}: penetration {penetration:e} m"
                );
                // The reported event is on the free side of the crossing.
                assert!(at_event <= 0.0, "guard {at_event:e} at the event");
            }
        }
    }
}
