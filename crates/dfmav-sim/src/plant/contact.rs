//! Wall contact: one RK4 step of the VI plant and the release located inside it (SPEC 4, 5.4).

use dfmav_model::{ContactState, Disturbance, Input};

use super::{ContactOutcome, Plant, PlantEvent, PlantFailure, TIME_TOLERANCE, bisect};
use crate::integrator::rk4_contact_from;

impl Plant {
    pub(super) fn flow_contact(
        &self,
        t: f64,
        state: &ContactState<f64>,
        held: bool,
        h: f64,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> Result<ContactOutcome, PlantFailure> {
        let plant = self.contact_model();
        let release = |at: f64, contact: &ContactState<f64>, normal: f64| {
            ContactOutcome::Released(
                at,
                PlantEvent::Release {
                    t: at,
                    theta: contact.theta,
                    normal_force: normal,
                },
                *contact,
            )
        };
        let normal_at = |s: &ContactState<f64>| {
            plant
                .flow(s, input, disturbance)
                .map(|flow| flow.normal_force)
        };
        // The wall force now: a negative one (a new command at a tick) releases at once. The
        // flow evaluated here is also the first RK4 stage of the step and of every sub-step;
        // at a tick it is the one the tick's telemetry evaluated.
        let first = match self.flow.take() {
            Some(cached) if cached.holds(state, input, disturbance) => cached.flow,
            _ => self.contact_flow(&plant, state, input, disturbance)?,
        };
        if !held && first.normal_force < 0.0 {
            return Ok(release(t, state, first.normal_force));
        }
        let sub_step = |tau: f64| rk4_contact_from(&plant, state, &first, input, disturbance, tau);
        let full = sub_step(h);
        if held {
            return full.map(ContactOutcome::Flowed).map_err(Into::into);
        }
        // The end of the step is the next tick's state: its pitch and arm angle are kept.
        if let Ok(next) = full
            && self
                .contact_flow(&plant, &next, input, disturbance)?
                .normal_force
                >= 0.0
        {
            return Ok(ContactOutcome::Flowed(next));
        }
        // The contact force turns negative, or the flow fails (geometry, Painleve), inside the
        // step: locate whichever comes first.
        let guard = |tau: f64| {
            sub_step(tau)
                .and_then(|s| normal_at(&s))
                .map_or(1.0, |n| -n)
        };
        let offset = bisect(h, guard);
        let before = if offset > 0.0 {
            sub_step(offset)?
        } else {
            *state
        };
        let right = (offset + TIME_TOLERANCE).min(h);
        let released = sub_step(right)
            .and_then(|s| normal_at(&s))
            .is_ok_and(|n| n < 0.0);
        match full {
            Err(failure) if !released => Err(failure.into()),
            _ => Ok(release(t + offset, &before, normal_at(&before)?)),
        }
    }
}
