//! Free flight: one RK4 step, the impact located inside it and the reset that follows (SPEC
//! 5.1-5.5).

use dfmav_model::{
    ContactState, Disturbance, ImpactKind, Input, Params, State, dock_reset, impact_guard,
    lateral_force, rebound_reset, restitution,
};

use super::{FreeOutcome, Impact, Mode, Plant, PlantEvent, RestCause, bisect};
use crate::integrator::rk4_free_from;

impl Plant {
    pub(super) fn flow_free(
        &mut self,
        t: f64,
        state: &State<f64>,
        h: f64,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> FreeOutcome {
        let params = &self.params;
        let first = self
            .vehicle()
            .at(state.theta)
            .with_pitch(self.pitch_of(state.theta))
            .free_flight_plant(state, input, disturbance);
        let next = rk4_free_from(params, state, &first, input, disturbance, h);
        // The arm angle of the step's end is the next tick's too (its `alpha_V`).
        let guard_end = self
            .vehicle()
            .at(next.theta)
            .with_arm(self.arm_of(next.theta))
            .impact_guard(&next);
        if guard_end <= 0.0 {
            return FreeOutcome::Flowed(next);
        }
        let (offset, before) = locate_impact(params, state, &first, h, input, disturbance);
        self.impact(t + offset, &before, input, disturbance)
    }

    /// The contact of `before` with the wall at `at`: a rest (SPEC 5.5) or an impact classified
    /// by the restitution law (SPEC 5.2), with its reset.
    fn impact(
        &mut self,
        at: f64,
        before: &State<f64>,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> FreeOutcome {
        let params = &self.params;
        let speed = before.contact_point_x_rate(params);
        // The wall feels the whole lateral force, the actuators' F_X and the wind's d_x (SPEC
        // 5.2): the restitution law, the rest rule, friction and the release guard all use it.
        let force = wall_force(params, before.theta, input, disturbance);
        while self
            .recent_impacts
            .front()
            .is_some_and(|first| *first < at - self.zeno.window)
        {
            self.recent_impacts.pop_front();
        }
        // SPEC 5.5: the `zeno_n`-th impact inside the window is the one that rests.
        let zeno = self.recent_impacts.len() + 1 >= self.zeno.impacts;
        // SPEC 5.5: rest after too many impacts, or for a slow approach with F_X >= 0. A touch
        // without any approach speed cannot be an impact either.
        if zeno || (speed < self.zeno.rest_speed && force >= 0.0) || speed <= 0.0 {
            let cause = if zeno {
                self.recent_impacts.clear();
                RestCause::Zeno
            } else {
                RestCause::SlowApproach
            };
            let (after, contact) = rest_reset(params, before);
            let normal = self
                .contact_model()
                .flow(&contact, input, disturbance)
                .map_or(force, |flow| flow.normal_force);
            self.mode = Mode::Contact {
                state: contact,
                held: normal < 0.0,
            };
            return FreeOutcome::Event(
                at,
                PlantEvent::Rest {
                    t: at,
                    cause,
                    lateral_force: force,
                    contact_speed: speed,
                    energy_before: before.kinetic_energy(params),
                    energy_after: after.kinetic_energy(params),
                },
            );
        }
        self.recent_impacts.push_back(at);
        let law = restitution(params, force, speed);
        let energy_before = before.kinetic_energy(params);
        let (after, map) = match law.kind {
            ImpactKind::Inelastic => {
                let after = dock_reset(params, before);
                self.mode = Mode::Contact {
                    state: after.to_contact(params),
                    held: false,
                };
                (after, None)
            }
            ImpactKind::Elastic => {
                let (after, map) = rebound_reset(params, before, law.coefficient, self.rebound);
                self.mode = Mode::Free(after);
                (after, Some(map))
            }
        };
        FreeOutcome::Event(
            at,
            PlantEvent::Impact(Impact {
                t: at,
                lateral_force: force,
                contact_speed: speed,
                restitution: law.coefficient,
                kind: law.kind,
                map,
                energy_before,
                energy_after: after.kinetic_energy(params),
                before: *before,
                after,
            }),
        )
    }
}

/// Where the step from `state` crosses the wall (or `0` if it starts on it), to
/// [`TIME_TOLERANCE`](super::TIME_TOLERANCE), and the state there. `first` is the step's first RK4 stage.
fn locate_impact(
    params: &Params<f64>,
    state: &State<f64>,
    first: &State<f64>,
    h: f64,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
) -> (f64, State<f64>) {
    let guard_start = impact_guard(params, state);
    // Crossed (or started on) the wall: locate the crossing.
    if guard_start >= 0.0 {
        (0.0, *state)
    } else {
        let guard = |tau: f64| {
            impact_guard(
                params,
                &rk4_free_from(params, state, first, input, disturbance, tau),
            )
        };
        let offset = bisect(h, guard);
        let before = if offset > 0.0 {
            rk4_free_from(params, state, first, input, disturbance, offset)
        } else {
            *state
        };
        (offset, before)
    }
}

/// The lateral force the wall feels at an impact, `F_X + d_x`, N (SPEC 5.2). The controller
/// knows only its own `F_X`; the plant classifies impacts with the total.
#[must_use]
pub fn wall_force(
    params: &Params<f64>,
    theta: f64,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
) -> f64 {
    lateral_force(params, theta, input) + disturbance.x
}

/// The reset of a resting contact (SPEC 5.5): FF -> VI through the constraint, not through an
/// impact or rebound map. The VI state keeps `theta`, `thetadot`, `z` and `zdot` (so
/// `beta = z - l_V s`, `betadot = zdot - l_V c thetadot`), and the constraint gives
/// `xdot+ = l_V s thetadot`: the contact point's remaining approach speed (below `v_rest`, or the
/// last of a Zeno burst) is removed. If that would add kinetic energy (the contact point
/// approached through the pitch rate while the centre of mass moved away), the plastic FF -> VI
/// map of an inelastic impact is used instead, which never does.
fn rest_reset(params: &Params<f64>, before: &State<f64>) -> (State<f64>, ContactState<f64>) {
    let contact = before.to_contact(params);
    let after = contact.to_free_flight(params, before.contact_point_x(params));
    let after = State {
        x: before.x,
        z: before.z,
        ..after
    };
    if after.kinetic_energy(params) <= before.kinetic_energy(params) {
        return (after, contact);
    }
    let after = dock_reset(params, before);
    (after, after.to_contact(params))
}
