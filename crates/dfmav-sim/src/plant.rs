//! The hybrid plant (SPEC 5, 7): free flight and wall contact, impacts located inside the
//! integration step, resets, releases, the Zeno guard and degenerate cases.
//!
//! # Event times and jump priority
//!
//! A guard crossing inside a step is bracketed by re-integrating RK4 sub-steps from the step's
//! start and bisecting until the bracket is at most [`TIME_TOLERANCE`] wide (or the guard value
//! is within [`GUARD_TOLERANCE`]). The reported event time is the bracket's **left** end: the
//! last instant still on the pre-event side (before the impact `alpha_V < alpha_bar`, before a
//! release the contact force `>= 0`). The reset is applied to the state there, so the vehicle
//! never penetrates the wall, and the rest of the step is integrated in the new mode: the time
//! grid does not move.
//!
//! When the state is in both the flow set and the jump set (exactly on a guard), the jump is
//! taken (HyEQ's jump-priority rule, `rule = 1`).

use std::collections::VecDeque;

use dfmav_model::{
    ContactFault, ContactState, Disturbance, Fidelity, ImpactKind, Input, Params, ReboundMap,
    ReboundModel, State, contact_plant, dock_reset, impact_guard, lateral_force, rebound_reset,
    restitution,
};
use serde::Serialize;

use crate::integrator::{rk4_contact_from, rk4_free};

/// Width of the final bracket of a located event, s (SPEC 7).
pub const TIME_TOLERANCE: f64 = 1e-9;
/// A located guard value this close to zero ends the bisection early (SPEC 7).
pub const GUARD_TOLERANCE: f64 = 1e-12;
/// The most events inside one integration step before the run ends as Zeno.
pub const MAX_EVENTS_PER_STEP: usize = 16;

/// Settings of the Zeno guard (SPEC 5.5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ZenoSettings {
    /// Impacts inside `window` that make the contact resting (5).
    pub impacts: usize,
    /// The window, s (0.5).
    pub window: f64,
    /// Approach speeds below this, with `F_X >= 0`, make the contact resting, m/s (1e-3).
    pub rest_speed: f64,
}

impl Default for ZenoSettings {
    fn default() -> Self {
        Self {
            impacts: 5,
            window: 0.5,
            rest_speed: 1e-3,
        }
    }
}

/// The continuous state in its mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Free flight.
    Free(State<f64>),
    /// `P_V1` on the wall. `held`: a resting contact with `F_X < 0` is kept until the next
    /// controller tick (SPEC 5.5).
    Contact {
        /// The VI state.
        state: ContactState<f64>,
        /// Held until the next tick.
        held: bool,
    },
}

/// An impact, as logged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Impact {
    /// Event time (left of the crossing), s.
    pub t: f64,
    /// `F_X` at the impact, N.
    pub lateral_force: f64,
    /// `alpha_V_dot` just before, m/s.
    pub contact_speed: f64,
    /// `c_R`.
    pub restitution: f64,
    /// Elastic (rebound) or inelastic (dock).
    pub kind: ImpactKind,
    /// The reset formula used for a rebound.
    pub map: Option<ReboundMap>,
    /// Kinetic energy before and after, J.
    pub energy_before: f64,
    /// Kinetic energy after, J.
    pub energy_after: f64,
    /// State before the reset.
    pub before: State<f64>,
    /// State after the reset (free-flight coordinates).
    pub after: State<f64>,
}

/// Why a resting contact was declared instead of an impact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RestCause {
    /// `zeno_n` impacts inside `zeno_window`.
    Zeno,
    /// Approach speed below `v_rest`.
    SlowApproach,
}

/// Why the plant cannot go on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantFailure {
    /// The pitch left `(-gamma_M, gamma_F)` in contact.
    GeometryFailure,
    /// Painleve's paradox in the rigid fidelity.
    Painleve,
    /// A state became non-finite.
    NonFinite,
    /// More than [`MAX_EVENTS_PER_STEP`] events in one step.
    Zeno,
}

impl PlantFailure {
    /// A one-line description.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Self::GeometryFailure => {
                "geometry failure: the pitch left (-gamma_M, gamma_F) in wall contact"
            }
            Self::Painleve => "Painleve paradox: friction and normal force have no unique solution",
            Self::NonFinite => "the plant state became non-finite",
            Self::Zeno => "Zeno: too many impacts inside one integration step",
        }
    }
}

impl From<ContactFault> for PlantFailure {
    fn from(fault: ContactFault) -> Self {
        match fault {
            ContactFault::GeometryLimit => Self::GeometryFailure,
            ContactFault::Painleve => Self::Painleve,
            _ => Self::NonFinite,
        }
    }
}

/// Something that happened inside a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlantEvent {
    /// An impact (elastic or inelastic).
    Impact(Impact),
    /// A resting contact: FF -> VI without an impact.
    Rest {
        /// Time, s.
        t: f64,
        /// Why.
        cause: RestCause,
        /// `F_X`, N.
        lateral_force: f64,
        /// Approach speed, m/s.
        contact_speed: f64,
        /// Kinetic energy before, J.
        energy_before: f64,
        /// Kinetic energy after (never more than before), J.
        energy_after: f64,
    },
    /// VI -> FF.
    Release {
        /// Time (last instant in contact), s.
        t: f64,
        /// Pitch at the release, rad.
        theta: f64,
        /// Contact force at the release, N.
        normal_force: f64,
    },
}

/// How a call to [`Plant::advance`] ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Advance {
    /// Reached the requested end time.
    Reached,
    /// The contact was lost at this time; the caller evaluates the controller (contact-sensor
    /// interrupt) and continues from here.
    Released(f64),
    /// The plant failed at this time.
    Failed(f64, PlantFailure),
}

/// The hybrid plant.
#[derive(Clone, Debug)]
pub struct Plant {
    params: Params<f64>,
    fidelity: Fidelity,
    rebound: ReboundModel,
    zeno: ZenoSettings,
    mode: Mode,
    recent_impacts: VecDeque<f64>,
}

impl Plant {
    /// A plant in free flight at `state`.
    #[must_use]
    pub fn new(
        params: Params<f64>,
        fidelity: Fidelity,
        rebound: ReboundModel,
        zeno: ZenoSettings,
        state: State<f64>,
    ) -> Self {
        Self {
            params,
            fidelity,
            rebound,
            zeno,
            mode: Mode::Free(state),
            recent_impacts: VecDeque::with_capacity(zeno.impacts + 1),
        }
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &Params<f64> {
        &self.params
    }

    /// The current mode and state.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// `true` in wall contact.
    #[must_use]
    pub fn in_contact(&self) -> bool {
        matches!(self.mode, Mode::Contact { .. })
    }

    /// The state in free-flight coordinates (on the wall, through the true wall position).
    #[must_use]
    pub fn state(&self) -> State<f64> {
        match self.mode {
            Mode::Free(state) => state,
            Mode::Contact { state, .. } => {
                state.to_free_flight(&self.params, self.params.wall_position)
            }
        }
    }

    /// The wall's normal force now with `input` (`None` in free flight), N.
    #[must_use]
    pub fn normal_force(&self, input: Input<f64>, disturbance: Disturbance<f64>) -> Option<f64> {
        match self.mode {
            Mode::Free(_) => None,
            Mode::Contact { state, .. } => {
                contact_plant(&self.params, self.fidelity, &state, input, disturbance)
                    .ok()
                    .map(|flow| flow.normal_force)
            }
        }
    }

    /// Ends a resting contact's hold (called at every controller tick).
    pub fn release_hold(&mut self) {
        if let Mode::Contact { held, .. } = &mut self.mode {
            *held = false;
        }
    }

    /// Integrates from `start` to `end` (s) with the input and disturbance held, handling every
    /// event on the way; returns early at a release so that the caller can evaluate the
    /// controller there. Events are appended to `events`.
    pub fn advance(
        &mut self,
        start: f64,
        end: f64,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
        events: &mut Vec<PlantEvent>,
    ) -> Advance {
        let mut t = start;
        for _ in 0..MAX_EVENTS_PER_STEP {
            let remaining = end - t;
            if remaining <= 0.0 {
                return Advance::Reached;
            }
            match self.mode {
                Mode::Free(state) => match self.flow_free(t, &state, remaining, input, disturbance)
                {
                    FreeOutcome::Flowed(next) => {
                        if !next.is_finite() {
                            return Advance::Failed(t, PlantFailure::NonFinite);
                        }
                        self.mode = Mode::Free(next);
                        return Advance::Reached;
                    }
                    FreeOutcome::Event(at, event) => {
                        events.push(event);
                        t = at;
                    }
                },
                Mode::Contact { state, held } => {
                    match self.flow_contact(t, &state, held, remaining, input, disturbance) {
                        Ok(ContactOutcome::Flowed(next)) => {
                            self.mode = Mode::Contact { state: next, held };
                            return Advance::Reached;
                        }
                        Ok(ContactOutcome::Released(at, event, contact)) => {
                            events.push(event);
                            self.mode = Mode::Free(
                                contact.to_free_flight(&self.params, self.params.wall_position),
                            );
                            return Advance::Released(at);
                        }
                        Err(failure) => return Advance::Failed(t, failure),
                    }
                }
            }
        }
        Advance::Failed(t, PlantFailure::Zeno)
    }

    fn flow_free(
        &mut self,
        t: f64,
        state: &State<f64>,
        h: f64,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> FreeOutcome {
        let params = &self.params;
        let next = rk4_free(params, state, input, disturbance, h);
        let guard_end = impact_guard(params, &next);
        if guard_end <= 0.0 {
            return FreeOutcome::Flowed(next);
        }
        let guard_start = impact_guard(params, state);
        // Crossed (or started on) the wall: locate the crossing.
        let (offset, before) = if guard_start >= 0.0 {
            (0.0, *state)
        } else {
            let guard =
                |tau: f64| impact_guard(params, &rk4_free(params, state, input, disturbance, tau));
            let offset = bisect(h, guard);
            let before = if offset > 0.0 {
                rk4_free(params, state, input, disturbance, offset)
            } else {
                *state
            };
            (offset, before)
        };
        let at = t + offset;
        let speed = before.contact_point_x_rate(params);
        let force = lateral_force(params, before.theta, input);
        while self
            .recent_impacts
            .front()
            .is_some_and(|first| *first < at - self.zeno.window)
        {
            self.recent_impacts.pop_front();
        }
        let zeno = self.recent_impacts.len() >= self.zeno.impacts;
        // SPEC 5.5: rest after too many impacts, or for a slow approach with F_X >= 0. A touch
        // without any approach speed cannot be an impact either.
        if zeno || (speed < self.zeno.rest_speed && force >= 0.0) || speed <= 0.0 {
            let cause = if zeno {
                self.recent_impacts.clear();
                RestCause::Zeno
            } else {
                RestCause::SlowApproach
            };
            // A plastic contact: P_V1 stops against the wall (c_R = 0), through the same reset
            // maps as a rebound, so the rest never adds energy.
            let (after, _) = rebound_reset(params, &before, 0.0, self.rebound);
            let contact = after.to_contact(params);
            let normal = contact_plant(params, self.fidelity, &contact, input, disturbance)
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
                let after = dock_reset(params, &before);
                self.mode = Mode::Contact {
                    state: after.to_contact(params),
                    held: false,
                };
                (after, None)
            }
            ImpactKind::Elastic => {
                let (after, map) = rebound_reset(params, &before, law.coefficient, self.rebound);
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
                before,
                after,
            }),
        )
    }

    fn flow_contact(
        &self,
        t: f64,
        state: &ContactState<f64>,
        held: bool,
        h: f64,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> Result<ContactOutcome, PlantFailure> {
        let params = &self.params;
        let fidelity = self.fidelity;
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
            contact_plant(params, fidelity, s, input, disturbance).map(|flow| flow.normal_force)
        };
        // The wall force now: a negative one (a new command at a tick) releases at once. The
        // flow evaluated here is also the first RK4 stage of the step and of every sub-step.
        let first = contact_plant(params, fidelity, state, input, disturbance)?;
        if !held && first.normal_force < 0.0 {
            return Ok(release(t, state, first.normal_force));
        }
        let sub_step =
            |tau: f64| rk4_contact_from(params, fidelity, state, &first, input, disturbance, tau);
        let full = sub_step(h);
        if held {
            return full.map(ContactOutcome::Flowed).map_err(Into::into);
        }
        if let Ok(next) = full
            && normal_at(&next)? >= 0.0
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

enum FreeOutcome {
    Flowed(State<f64>),
    Event(f64, PlantEvent),
}

enum ContactOutcome {
    Flowed(ContactState<f64>),
    Released(f64, PlantEvent, ContactState<f64>),
}

/// Bisects `guard` (negative at 0, positive at `h`) down to [`TIME_TOLERANCE`]; returns the
/// left end of the final bracket. At most 64 halvings.
fn bisect(h: f64, guard: impl Fn(f64) -> f64) -> f64 {
    let (mut low, mut high) = (0.0, h);
    for _ in 0..64 {
        if high - low <= TIME_TOLERANCE {
            break;
        }
        let middle = 0.5 * (low + high);
        let value = guard(middle);
        if value.abs() <= GUARD_TOLERANCE && value < 0.0 {
            return middle;
        }
        if value < 0.0 {
            low = middle;
        } else {
            high = middle;
        }
    }
    low
}
