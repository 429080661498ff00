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

use std::cell::Cell;
use std::collections::VecDeque;

use dfmav_model::{
    ActuatorArms, ArmAngle, Attitude, ContactFault, ContactFlow, ContactPlant, ContactState,
    Disturbance, Fidelity, ImpactKind, Input, Params, Pitch, ReboundMap, ReboundModel, State,
    Vehicle,
};
use serde::Serialize;

mod contact;
mod free;

pub use free::wall_force;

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
    /// The lateral force the wall feels at the impact, `F_X + d_x` (see [`wall_force`]), N:
    /// what the restitution law classified.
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
        /// The lateral force the wall feels, `F_X + d_x`, N.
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

/// `(sin, cos)` of one pitch and of its arm angle, each evaluated at most once. The state of
/// a tick needs them for the tick's telemetry (`F_X`, `alpha_V`), the wall force and the first
/// stage of the step that follows, and the end of a step needs the arm angle for the impact
/// guard: keyed by the pitch's bits, a value is reused only where it would be evaluated again
/// from the same argument, so the results are the same bits as without it.
#[derive(Clone, Copy, Debug, Default)]
struct Trig {
    theta: u64,
    pitch: Option<Pitch<f64>>,
    arm: Option<ArmAngle<f64>>,
}

/// The VI flow of the state, input and disturbance of the last tick ([`Plant::normal_force`]),
/// which is also the first stage of the step that follows it. Reused only for the same bits
/// of all three.
#[derive(Clone, Copy, Debug)]
struct CachedFlow {
    state: ContactState<f64>,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
    flow: ContactFlow<f64>,
}

impl CachedFlow {
    fn holds(
        &self,
        state: &ContactState<f64>,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> bool {
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        same(self.state.theta, state.theta)
            & same(self.state.thetadot, state.thetadot)
            & same(self.state.beta, state.beta)
            & same(self.state.betadot, state.betadot)
            & same(self.input.thrust, input.thrust)
            & same(self.input.flap, input.flap)
            & same(self.disturbance.x, disturbance.x)
            & same(self.disturbance.z, disturbance.z)
    }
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
    /// The constant row of `G(theta)` for the VI plant, evaluated once.
    arms: ActuatorArms<f64>,
    trig: Cell<Trig>,
    flow: Cell<Option<CachedFlow>>,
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
            arms: ActuatorArms::new(&params),
            trig: Cell::new(Trig::default()),
            flow: Cell::new(None),
        }
    }

    /// The vehicle of these parameters, its geometry's constants evaluated once.
    fn vehicle(&self) -> Vehicle<'_, f64> {
        Vehicle::with_arms(&self.params, self.arms)
    }

    /// The VI plant of these parameters and fidelity.
    fn contact_model(&self) -> ContactPlant<'_, f64> {
        ContactPlant::of(self.vehicle(), self.fidelity)
    }

    /// The vehicle at `theta`, its trigonometry through the pitch cache: the step's end pitch is
    /// the next tick's and the next step's start.
    #[must_use]
    pub fn attitude(&self, theta: f64) -> Attitude<'_, f64> {
        self.vehicle()
            .at(theta)
            .with_pitch(self.pitch_of(theta))
            .with_arm(self.arm_of(theta))
    }

    /// The cache entry of `theta`, emptied if it held another pitch.
    fn trig_of(&self, theta: f64) -> Trig {
        let trig = self.trig.get();
        if trig.theta == theta.to_bits() {
            trig
        } else {
            Trig {
                theta: theta.to_bits(),
                pitch: None,
                arm: None,
            }
        }
    }

    /// `(sin, cos)` of `theta`, reused if the last pitch asked for was the same.
    #[must_use]
    fn pitch_of(&self, theta: f64) -> Pitch<f64> {
        let mut trig = self.trig_of(theta);
        let pitch = *trig.pitch.get_or_insert_with(|| Pitch::at(theta));
        self.trig.set(trig);
        pitch
    }

    /// `(sin, cos)` of `theta + gamma_M`, reused if the last pitch asked for was the same.
    #[must_use]
    fn arm_of(&self, theta: f64) -> ArmAngle<f64> {
        let mut trig = self.trig_of(theta);
        let arm = *trig
            .arm
            .get_or_insert_with(|| ArmAngle::at(&self.params, theta));
        self.trig.set(trig);
        arm
    }

    /// The VI flow at `state`, through the pitch cache.
    fn contact_flow(
        &self,
        plant: &ContactPlant<'_, f64>,
        state: &ContactState<f64>,
        input: Input<f64>,
        disturbance: Disturbance<f64>,
    ) -> Result<ContactFlow<f64>, ContactFault> {
        plant.flow_in(&self.attitude(state.theta), state, input, disturbance)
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
            Mode::Contact { state, .. } => self
                .vehicle()
                .at(state.theta)
                .with_arm(self.arm_of(state.theta))
                .to_free_flight(&state, self.params.wall_position),
        }
    }

    /// The wall's normal force now with `input` (`None` in free flight), N.
    #[must_use]
    pub fn normal_force(&self, input: Input<f64>, disturbance: Disturbance<f64>) -> Option<f64> {
        match self.mode {
            Mode::Free(_) => None,
            Mode::Contact { state, .. } => {
                let plant = self.contact_model();
                let flow = self.contact_flow(&plant, &state, input, disturbance).ok()?;
                self.flow.set(Some(CachedFlow {
                    state,
                    input,
                    disturbance,
                    flow,
                }));
                Some(flow.normal_force)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::rk4_free_from;
    use dfmav_model::dock_reset;

    /// A plant in free flight with `P_V1` `gap` m before the wall, level, moving at `speed`.
    fn approaching(gap: f64, speed: f64, rebound: ReboundModel) -> Plant {
        let params = Params::<f64>::paper();
        let mut state = State {
            xdot: speed,
            z: 3.0,
            ..State::default()
        };
        state.x = params.wall_position - gap - state.contact_point_x(&params);
        Plant::new(
            params,
            Fidelity::Paper,
            rebound,
            ZenoSettings::default(),
            state,
        )
    }

    fn hover(plant: &Plant) -> Input<f64> {
        Input {
            thrust: plant.params().hover_thrust(),
            flap: 0.0,
        }
    }

    fn first_event(plant: &mut Plant, disturbance: Disturbance<f64>) -> PlantEvent {
        let input = hover(plant);
        let mut events = Vec::new();
        plant.advance(0.0, 0.005, input, disturbance, &mut events);
        *events.first().expect("an event inside the step")
    }

    /// The pitch and flow caches reuse a value only for the same bits: whatever was asked
    /// before (another input, another disturbance, another state's pitch), a step gives the
    /// same state as a plant that never cached anything.
    #[test]
    fn cached_trigonometry_and_flows_never_leak_into_another_evaluation() {
        let params = Params::<f64>::paper();
        let docked = dock_reset(
            &params,
            &State {
                x: params.wall_position - 0.5 * core::f64::consts::FRAC_1_SQRT_2,
                xdot: 0.2,
                z: 3.0,
                theta: 0.05,
                ..State::default()
            },
        );
        let contact = |state: &State<f64>| {
            let mut plant = Plant::new(
                params,
                Fidelity::Paper,
                ReboundModel::Translational,
                ZenoSettings::default(),
                *state,
            );
            plant.mode = Mode::Contact {
                state: state.to_contact(&params),
                held: false,
            };
            plant
        };
        let push = Input {
            thrust: 16.0,
            flap: 0.1,
        };
        let gust = Disturbance { x: 0.3, z: -0.1 };
        let step = |plant: &mut Plant, input: Input<f64>, disturbance: Disturbance<f64>| {
            let mut events = Vec::new();
            let advance = plant.advance(0.0, 1e-3, input, disturbance, &mut events);
            (advance, plant.mode(), events)
        };
        let mut fresh = contact(&docked);
        let expected = step(&mut fresh, push, gust);
        // Warm the caches with a flow that differs in one number only (each of the input's and
        // the disturbance's), or with another pitch.
        let nudge = |v: f64| v + 1e-3;
        let others = [
            (
                Input {
                    thrust: nudge(push.thrust),
                    ..push
                },
                gust,
            ),
            (
                Input {
                    flap: nudge(push.flap),
                    ..push
                },
                gust,
            ),
            (
                push,
                Disturbance {
                    x: nudge(gust.x),
                    ..gust
                },
            ),
            (
                push,
                Disturbance {
                    z: nudge(gust.z),
                    ..gust
                },
            ),
        ];
        for (input, disturbance) in others {
            let mut warmed = contact(&docked);
            let _ = warmed.normal_force(input, disturbance);
            assert_eq!(
                step(&mut warmed, push, gust),
                expected,
                "{input:?} {disturbance:?}"
            );
        }
        let mut warmed = contact(&docked);
        let _ = warmed.pitch_of(0.3);
        let _ = warmed.arm_of(-0.2);
        assert_eq!(step(&mut warmed, push, gust), expected);
        // And with the same ones, as at a tick: still the same step.
        let mut ticked = contact(&docked);
        let _ = ticked.state();
        let _ = ticked.normal_force(push, gust);
        assert_eq!(step(&mut ticked, push, gust), expected);
        // Free flight: the first stage reuses the tick's pitch.
        let free = |state: &State<f64>| {
            Plant::new(
                params,
                Fidelity::Paper,
                ReboundModel::Translational,
                ZenoSettings::default(),
                *state,
            )
        };
        let flying = State {
            x: 1.0,
            xdot: 0.4,
            z: 3.0,
            theta: 0.1,
            thetadot: -0.2,
            ..State::default()
        };
        let expected = step(&mut free(&flying), push, gust);
        let mut warmed = free(&flying);
        let _ = warmed.pitch_of(flying.theta + 1e-3);
        let _ = warmed.arm_of(flying.theta);
        assert_eq!(step(&mut warmed, push, gust), expected);
        let Mode::Free(next) = expected.1 else {
            panic!("still in free flight")
        };
        assert_eq!(
            next,
            rk4_free_from(
                &params,
                &flying,
                &dfmav_model::free_flight_plant(&params, &flying, push, gust),
                push,
                gust,
                1e-3,
            )
        );
    }

    #[test]
    fn the_restitution_law_sees_the_wind_as_the_wall_does() {
        // Level, flap neutral: F_X = 0. Alone that is elastic (nu undershoots); with d_x = 1 N at
        // 0.3 m/s the wall feels 3.3 N s/m, above the 2.2547 threshold: inelastic.
        let mut plant = approaching(1e-3, 0.3, ReboundModel::Translational);
        let calm = first_event(&mut plant, Disturbance::default());
        let PlantEvent::Impact(calm) = calm else {
            panic!("{calm:?}")
        };
        assert_eq!(calm.kind, ImpactKind::Elastic);
        let wind = Disturbance { x: 1.0, z: 0.0 };
        let mut plant = approaching(1e-3, 0.3, ReboundModel::Translational);
        let PlantEvent::Impact(windy) = first_event(&mut plant, wind) else {
            panic!("an impact")
        };
        assert_eq!(windy.kind, ImpactKind::Inelastic);
        assert!((windy.lateral_force - 1.0).abs() < 1e-12, "{windy:?}");
        assert!(plant.in_contact());
    }

    #[test]
    fn the_fifth_impact_inside_the_window_rests() {
        // Four impacts already inside the window: this one is the fifth (SPEC 5.5 zeno_n = 5).
        let mut plant = approaching(1e-3, 0.3, ReboundModel::Translational);
        plant.recent_impacts.extend([-0.4, -0.3, -0.2, -0.1]);
        // A wind keeps the resting vehicle on the wall for the rest of the step.
        let event = first_event(&mut plant, Disturbance { x: 1.0, z: 0.0 });
        assert!(
            matches!(
                event,
                PlantEvent::Rest {
                    cause: RestCause::Zeno,
                    ..
                }
            ),
            "{event:?}"
        );
        assert!(plant.in_contact());
        // Three before it: the fourth is still an impact.
        let mut plant = approaching(1e-3, 0.3, ReboundModel::Translational);
        plant.recent_impacts.extend([-0.3, -0.2, -0.1]);
        let event = first_event(&mut plant, Disturbance::default());
        assert!(matches!(event, PlantEvent::Impact(_)), "{event:?}");
        // Four, but the oldest left the 0.5 s window: the fourth inside it, an impact.
        let mut plant = approaching(1e-3, 0.3, ReboundModel::Translational);
        plant.recent_impacts.extend([-0.6, -0.3, -0.2, -0.1]);
        let event = first_event(&mut plant, Disturbance::default());
        assert!(matches!(event, PlantEvent::Impact(_)), "{event:?}");
    }

    #[test]
    fn a_touch_without_approach_speed_rests_and_keeps_the_pitch_rate() {
        // P_V1 on the wall, not approaching (alpha_V_dot = 0: the centre of mass moves back as
        // fast as the pitch rate swings P_V1 forward), pushed by a wind. Not an impact; the
        // contact keeps thetadot (the paper's rebound map with c_R = 0 would flip it).
        let params = Params::<f64>::paper();
        let thetadot = -0.2;
        let mut state = State {
            z: 3.0,
            thetadot,
            ..State::default()
        };
        state.xdot = params.arm_length * (params.arm_angle).sin() * thetadot;
        state.x = params.wall_position - state.contact_point_x(&params);
        assert!(state.contact_point_x_rate(&params).abs() < 1e-15);
        let mut plant = Plant::new(
            params,
            Fidelity::Paper,
            ReboundModel::Paper,
            ZenoSettings::default(),
            state,
        );
        let event = first_event(&mut plant, Disturbance { x: 2.0, z: 0.0 });
        let PlantEvent::Rest {
            cause,
            energy_before,
            energy_after,
            ..
        } = event
        else {
            panic!("a rest, not an impact: {event:?}")
        };
        assert_eq!(cause, RestCause::SlowApproach);
        assert!(energy_after <= energy_before);
        let Mode::Contact { state: contact, .. } = plant.mode() else {
            panic!("in contact")
        };
        assert!(contact.thetadot < 0.0, "{contact:?}");
    }

    #[test]
    fn painleve_with_a_separating_solution_releases_instead_of_failing() {
        // Rigid fidelity, J = 0, mu_c = 5, sliding down at -0.5 rad: 1 + k < 0. With the flap
        // rotating the vehicle off the wall N_0 < 0: the contact is lost (SPEC 4); with the flap
        // neutral N_0 > 0 and the run fails as Painleve.
        let mut params = Params::<f64>::paper();
        params.inertia = 0.0;
        params.coulomb_friction = 5.0;
        let contact = ContactState {
            theta: -0.5,
            thetadot: 0.0,
            beta: 2.0,
            betadot: -1.0,
        };
        let plant_at = || {
            let mut plant = Plant::new(
                params,
                Fidelity::Rigid,
                ReboundModel::Translational,
                ZenoSettings::default(),
                State::default(),
            );
            plant.mode = Mode::Contact {
                state: contact,
                held: false,
            };
            plant
        };
        let thrust = params.hover_thrust();
        let mut events = Vec::new();
        let away = Input { thrust, flap: -0.5 };
        let mut plant = plant_at();
        let advance = plant.advance(0.0, 1e-3, away, Disturbance::default(), &mut events);
        assert_eq!(advance, Advance::Released(0.0));
        assert!(!plant.in_contact());
        assert!(matches!(events.as_slice(), [PlantEvent::Release { .. }]));
        let neutral = Input { thrust, flap: 0.0 };
        let mut plant = plant_at();
        let advance = plant.advance(0.0, 1e-3, neutral, Disturbance::default(), &mut events);
        assert_eq!(advance, Advance::Failed(0.0, PlantFailure::Painleve));
    }
}
