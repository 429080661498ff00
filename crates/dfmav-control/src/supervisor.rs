//! The supervisor (SPEC 9): runs a [`Plan`], reads contact events, switches phases and
//! (re)starts the time law.

use dfmav_model::{Params, Real, State, TimeLawSample};

use crate::{
    FaultFlags, FaultKind, Next, PhaseId, Plan, Primitive, Shape, Source, TimeLaw, Trigger,
};

/// The most phase changes in one evaluation. A plan whose new phase's trigger holds at once
/// chains; the bound keeps the work per tick fixed whatever the plan says.
pub const MAX_TRANSITIONS_PER_TICK: usize = 4;

/// What the supervisor saw and did in one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Events {
    /// Impacts counted since the previous evaluation.
    pub impacts: u32,
    /// A rebound was detected: impacts counted besides the one that docked, if any.
    pub rebound: bool,
    /// The contact sensor switched on.
    pub contact_made: bool,
    /// The contact sensor switched off.
    pub contact_lost: bool,
    /// Phase changes in this evaluation.
    pub transitions: u8,
    /// The phases entered in this evaluation, in order; the first `transitions` are valid
    /// (a fault's safe phase included). A rebound and a docking inside one tick enter
    /// `recovery` and then the docking phase, as two ticks would.
    pub entered: [PhaseId; MAX_TRANSITIONS_PER_TICK],
    /// A fault was raised in this evaluation.
    pub fault: Option<FaultKind>,
}

impl Events {
    /// Records a phase change into `phase`.
    pub(crate) fn record(&mut self, phase: PhaseId) {
        if let Some(slot) = self.entered.get_mut(usize::from(self.transitions)) {
            *slot = phase;
        }
        self.transitions = self.transitions.saturating_add(1);
    }

    /// The phases entered in this evaluation, in order.
    pub fn entered(&self) -> impl Iterator<Item = PhaseId> + '_ {
        self.entered
            .iter()
            .take(usize::from(self.transitions))
            .copied()
    }
}

/// The farthest a free-flight reference's `x` may go ([`Supervisor::with_wall_bound`]): the
/// contact point at level pitch [`MAX_OVERRUN`] beyond `wall_upper`.
pub(crate) fn wall_reach<T: Real>(params: &Params<T>, wall_upper: T) -> T {
    let level = params.arm_length * params.arm_angle.cos();
    wall_upper + T::lit(MAX_OVERRUN) - level
}

/// The supervisor's state: the current phase of a plan and its time law. It holds no copy of
/// the plan (kilobytes): every evaluation is given the plan it was made from (a flight
/// computer's, in its configuration).
#[derive(Clone, Copy, Debug)]
pub struct Supervisor<T, const N: usize> {
    phase: PhaseId,
    shape: Shape<T>,
    entered_nanos: i64,
    law: TimeLaw<T>,
    /// The constant part of the shape: `z*` (lateral), `theta_c` (slide) or `beta_c` (rotate).
    constant: T,
    /// The phase must still be entered from a valid measurement.
    pending_entry: bool,
    started: bool,
    last_impact_count: u32,
    previous_contact: bool,
    rebounds_in_a_row: u8,
    faults: FaultFlags,
    active_fault: Option<FaultKind>,
    /// The farthest `x*` a free-flight reference may reach towards the wall: the contact
    /// point at level pitch [`MAX_OVERRUN`] past the far end of the wall interval. `None`: no
    /// bound (a supervisor built without parameters).
    reach: Option<T>,
    /// Since when, ns, the free-flight reference has moved towards the wall without a break.
    approaching_since: Option<i64>,
    /// The last evaluation's reference ran out of the approach's bounds.
    wall_lost: bool,
    /// The phase being entered follows a rebound.
    after_rebound: bool,
}

/// The least jerk limit after a rebound, m/s^3 (SPEC 13: the jerk that keeps a rebound's
/// contact point clearing): a rebound that leaves the vehicle almost at rest still ends its
/// ramps within a second.
pub const MIN_REBOUND_JERK: f64 = 0.5;

/// How far past the far end of the wall interval, m, an approach's contact point may be
/// carried before the wall counts as not found (SPEC 13).
pub const MAX_OVERRUN: f64 = 0.3;

/// How long, ns, a free-flight reference may move towards the wall without a break before the
/// wall counts as not found (SPEC 13): 30 s. The designed approach must fit in it
/// ([`MAX_APPROACH_TIME`](crate::approach::MAX_APPROACH_TIME)), with the transit before it.
pub const MAX_TOWARDS_WALL_NANOS: i64 = 30_000_000_000;

/// Which event a transition consumed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cause {
    Rebound,
    Docked,
    Other,
}

/// The measured quantities the supervisor reads, in the coordinates of each shape.
#[derive(Clone, Copy, Debug)]
struct Measured<T> {
    x: T,
    xdot: T,
    z: T,
    theta: T,
    thetadot: T,
    beta: T,
    betadot: T,
    /// `lambda_x / M`, 1/s: how the reference's speed shifts that pitch.
    drag: T,
    /// `g`, m/s^2.
    gravity: T,
    /// `l_V`, m: how far the contact point swings per radian of pitch, at most.
    arm: T,
}

impl<T: Real> Measured<T> {
    /// The jerk limit of a lateral law that starts after a rebound at `rate` (SPEC 13): tilting
    /// away from the wall swings the contact point into it at about `l_V theta*'`, and
    /// `theta*' ~ rho''' / g`; half the separation speed the rebound gave, `|rate| / 2`, keeps
    /// the contact point moving clear while the reference turns.
    fn rebound_jerk(&self, rate: T) -> T {
        (self.gravity * rate.abs() / (T::TWO * self.arm)).max(T::lit(MIN_REBOUND_JERK))
    }

    fn of(params: &Params<T>, state: &State<T>) -> Self {
        let contact = state.to_contact(params);
        Self {
            drag: params.ram_drag / params.mass,
            gravity: params.gravity,
            arm: params.arm_length,
            x: state.x,
            xdot: state.xdot,
            z: state.z,
            theta: state.theta,
            thetadot: state.thetadot,
            beta: contact.beta,
            betadot: contact.betadot,
        }
    }

    /// `(rho, rho', constant)` of a shape, measured.
    fn for_shape(&self, shape: &Shape<T>) -> (T, T, T) {
        match shape {
            Shape::Lateral { .. } => (self.x, self.xdot, self.z),
            Shape::Slide { .. } => (self.beta, self.betadot, self.theta),
            Shape::Rotate { .. } => (self.theta, self.thetadot, self.beta),
        }
    }
}

impl<T: Real, const N: usize> Supervisor<T, N> {
    /// A supervisor at the start of a (validated) plan; the start phase is entered at the first
    /// evaluation. Each evaluation is given the same plan.
    #[must_use]
    pub fn new(plan: &Plan<T, N>) -> Self {
        Self::from_plan(plan, None)
    }

    /// [`Supervisor::new`], with the approach bound `reach` ([`Supervisor::with_wall_bound`]).
    #[must_use]
    pub(crate) fn from_plan(plan: &Plan<T, N>, reach: Option<T>) -> Self {
        let start = plan.start;
        let shape = plan.phase(start).map_or(
            Shape::Lateral {
                height: Source::Measured,
            },
            |p| p.shape,
        );
        Self {
            phase: start,
            shape,
            entered_nanos: 0,
            law: TimeLaw::at_rest(0, T::ZERO),
            constant: T::ZERO,
            pending_entry: true,
            started: false,
            last_impact_count: 0,
            previous_contact: false,
            rebounds_in_a_row: 0,
            faults: FaultFlags::NONE,
            active_fault: None,
            reach,
            approaching_since: None,
            wall_lost: false,
            after_rebound: false,
        }
    }

    /// This supervisor made again, in place, as [`Supervisor::from_plan`] of `plan` with
    /// [`Supervisor::with_wall_bound`] makes it. The field list is `from_plan`'s; a test
    /// checks that both give the same supervisor.
    pub(crate) fn reset_from(&mut self, plan: &Plan<T, N>, params: &Params<T>, wall_upper: T) {
        let start = plan.start;
        self.shape = plan.phase(start).map_or(
            Shape::Lateral {
                height: Source::Measured,
            },
            |p| p.shape,
        );
        self.phase = start;
        self.entered_nanos = 0;
        self.law = TimeLaw::at_rest(0, T::ZERO);
        self.constant = T::ZERO;
        self.pending_entry = true;
        self.started = false;
        self.last_impact_count = 0;
        self.previous_contact = false;
        self.rebounds_in_a_row = 0;
        self.faults = FaultFlags::NONE;
        self.active_fault = None;
        self.reach = None;
        self.approaching_since = None;
        self.wall_lost = false;
        self.after_rebound = false;
        self.reach = Some(wall_reach(params, wall_upper));
    }

    /// Bounds every approach (SPEC 13): a free-flight reference whose contact point, at level
    /// pitch, passes [`MAX_OVERRUN`] beyond `wall_upper`, or that moves towards the wall for
    /// longer than [`MAX_TOWARDS_WALL_NANOS`] without a contact, raises
    /// [`FaultKind::WallNotFound`].
    #[must_use]
    pub fn with_wall_bound(mut self, params: &Params<T>, wall_upper: T) -> Self {
        self.reach = Some(wall_reach(params, wall_upper));
        self
    }

    /// The current phase.
    #[must_use]
    pub fn phase(&self) -> PhaseId {
        self.phase
    }

    /// The current phase's reference shape.
    #[must_use]
    pub fn shape(&self) -> Shape<T> {
        self.shape
    }

    /// When the current phase started, ns.
    #[must_use]
    pub fn entered_nanos(&self) -> i64 {
        self.entered_nanos
    }

    /// The constant part of the current shape (`z*`, `theta_c` or `beta_c`).
    #[must_use]
    pub fn constant(&self) -> T {
        self.constant
    }

    /// Every fault raised so far.
    #[must_use]
    pub fn faults(&self) -> FaultFlags {
        self.faults
    }

    /// The most recent fault that sent the supervisor to a safe phase.
    #[must_use]
    pub fn active_fault(&self) -> Option<FaultKind> {
        self.active_fault
    }

    /// Rebounds since the last docking.
    #[must_use]
    pub fn rebounds_in_a_row(&self) -> u8 {
        self.rebounds_in_a_row
    }

    /// The time law sampled at `now_nanos`.
    #[must_use]
    pub fn sample(&self, now_nanos: i64) -> TimeLawSample<T> {
        self.law.sample(now_nanos)
    }

    /// Latches a fault flag without a phase change (e.g. timing).
    pub fn flag(&mut self, kind: FaultKind) {
        self.faults.insert(kind);
    }

    /// One evaluation: reads the contact sensor and the impact counter, fires at most
    /// [`MAX_TRANSITIONS_PER_TICK`] phase changes. `state` is `None` when the measurement is
    /// invalid: then a fault sends the supervisor to its safe phase, whose entry waits for the
    /// next valid measurement.
    pub fn step(
        &mut self,
        plan: &Plan<T, N>,
        params: &Params<T>,
        now_nanos: i64,
        state: Option<&State<T>>,
        contact: bool,
        impact_count: u32,
    ) -> Events {
        let impacts = if self.started {
            impact_count.wrapping_sub(self.last_impact_count)
        } else {
            0
        };
        let contact_made = contact && !self.previous_contact && self.started;
        let contact_lost = !contact && self.previous_contact;
        // In contact now, the last impact counted is the one that put the vehicle there (an
        // inelastic docking); every earlier one bounced. So an elastic impact and an inelastic
        // re-hit inside one tick read as a rebound and a docking, exactly as they do when a
        // tick falls between them (SPEC 9: the phase sequence does not depend on the ticks).
        let rebounds = if contact {
            impacts.saturating_sub(1)
        } else {
            impacts
        };
        let mut events = Events {
            impacts,
            rebound: rebounds > 0,
            contact_made,
            contact_lost,
            transitions: 0,
            entered: [0; MAX_TRANSITIONS_PER_TICK],
            fault: None,
        };

        let Some(state) = state else {
            self.unmeasured(plan, FaultKind::InvalidMeasurement, contact, &mut events);
            return events;
        };
        self.last_impact_count = impact_count;
        self.previous_contact = contact;
        self.started = true;
        // The measured shape coordinates cost a sin/cos: only a phase entry needs them.
        let measured = || Measured::of(params, state);
        if self.pending_entry {
            self.enter(plan, self.phase, now_nanos, &measured());
        }

        let mut rebound = events.rebound;
        let mut docked = contact_made;
        if rebound {
            let counted = u8::try_from(rebounds).unwrap_or(u8::MAX);
            self.rebounds_in_a_row = self.rebounds_in_a_row.saturating_add(counted);
        }
        for _ in 0..MAX_TRANSITIONS_PER_TICK {
            let Some((next, cause)) =
                self.decide(plan, params, now_nanos, contact, docked, rebound)
            else {
                break;
            };
            // An event is consumed by the transition it causes, and only by that one: a
            // docking edge that arrives with a timer still reaches the next phase.
            self.after_rebound = cause == Cause::Rebound;
            match cause {
                Cause::Rebound => rebound = false,
                Cause::Docked => docked = false,
                Cause::Other => {}
            }
            match next {
                Next::Phase(id) => {
                    self.active_fault = None;
                    self.enter(plan, id, now_nanos, &measured());
                }
                Next::Fault(kind) => {
                    self.raise(plan, kind, contact, &mut events);
                    self.enter(plan, self.phase, now_nanos, &measured());
                }
            }
            events.record(self.phase);
        }
        // The rebounds of this evaluation were judged above (they may have raised
        // `RepeatedRebounds`) before the docking that follows them clears the count.
        if contact_made {
            self.rebounds_in_a_row = 0;
        }
        events
    }

    /// Raises a fault from outside the plan (the control law could not be evaluated) and moves
    /// to the safe phase. The flight computer calls it once per failure, not at every tick
    /// while the failure persists.
    pub fn fault(
        &mut self,
        plan: &Plan<T, N>,
        kind: FaultKind,
        params: &Params<T>,
        now_nanos: i64,
        state: &State<T>,
        contact: bool,
    ) -> Events {
        let mut events = Events::default();
        self.raise(plan, kind, contact, &mut events);
        self.enter(plan, self.phase, now_nanos, &Measured::of(params, state));
        events.record(self.phase);
        events
    }

    /// An evaluation without a state to act on, for `kind` (an estimator that diverged): the
    /// fault and the safe phase, whose entry waits for the next state, as for an invalid
    /// measurement.
    pub fn lost_state(&mut self, plan: &Plan<T, N>, kind: FaultKind, contact: bool) -> Events {
        let mut events = Events::default();
        self.unmeasured(plan, kind, contact, &mut events);
        events
    }

    fn unmeasured(
        &mut self,
        plan: &Plan<T, N>,
        kind: FaultKind,
        contact: bool,
        events: &mut Events,
    ) {
        // The counter and the contact edge are left unread: the next valid measurement sees
        // the impacts and the edge that arrived meanwhile.
        self.raise(plan, kind, contact, events);
        self.pending_entry = true;
    }

    fn raise(&mut self, plan: &Plan<T, N>, kind: FaultKind, contact: bool, events: &mut Events) {
        self.faults.insert(kind);
        self.active_fault = Some(kind);
        events.fault = Some(kind);
        self.phase = if contact {
            plan.safe_contact
        } else {
            plan.safe_free_flight
        };
    }

    /// Notes the time law's sample the laws of this evaluation used (the flight computer
    /// calls it once per evaluation): whether the free-flight reference moves towards the wall,
    /// since when, and whether it has run out of the approach's bounds
    /// ([`Self::with_wall_bound`]). The next evaluation raises the fault.
    pub fn observe(&mut self, now_nanos: i64, sample: &TimeLawSample<T>, contact: bool) {
        let Some(reach) = self.reach else {
            return;
        };
        let free = matches!(self.shape, Shape::Lateral { .. }) && !contact;
        if !free || sample.rate <= T::ZERO {
            self.approaching_since = None;
            self.wall_lost = false;
            return;
        }
        let since = *self.approaching_since.get_or_insert(now_nanos);
        self.wall_lost =
            sample.value > reach || now_nanos.saturating_sub(since) > MAX_TOWARDS_WALL_NANOS;
    }

    fn decide(
        &self,
        plan: &Plan<T, N>,
        params: &Params<T>,
        now_nanos: i64,
        contact: bool,
        docked: bool,
        rebound: bool,
    ) -> Option<(Next, Cause)> {
        let phase = plan.phase(self.phase)?;
        let listed = |wanted: Trigger<T>| {
            phase
                .triggers
                .iter()
                .flatten()
                .find(|(trigger, _)| *trigger == wanted)
                .map(|(_, next)| *next)
        };
        // A rebound in a wall-contact phase means the contact was lost (a release and a
        // bounce between two ticks): that is the phase's contact-lost case, handled below.
        if rebound && !phase.shape.in_contact() {
            let next = if self.rebounds_in_a_row >= plan.max_rebounds {
                Next::Fault(FaultKind::RepeatedRebounds)
            } else {
                listed(Trigger::Rebound).unwrap_or(Next::Phase(plan.recovery))
            };
            return Some((next, Cause::Rebound));
        }
        let in_phase = now_nanos.saturating_sub(self.entered_nanos);
        // Sampled only for a trigger on the law's value (most phases have none), at most once.
        let mut sampled = None;
        let mut value = || {
            sampled
                .get_or_insert_with(|| self.law.sample(now_nanos))
                .value
        };
        for (trigger, next) in phase.triggers.iter().flatten() {
            let fires = match *trigger {
                Trigger::Elapsed(duration) => in_phase >= duration,
                Trigger::AtTime(at) => now_nanos >= at && in_phase >= plan.min_dwell_nanos,
                Trigger::ContactMade => contact,
                Trigger::Docked => docked,
                Trigger::Rebound => false,
                Trigger::ContactLost => !contact,
                Trigger::WallDistanceBelow(distance) => params.wall_position - value() <= distance,
                Trigger::ValueBelow(limit) => value() <= limit,
                Trigger::ValueAbove(limit) => value() >= limit,
            };
            if fires {
                let cause = if matches!(trigger, Trigger::Docked) {
                    Cause::Docked
                } else {
                    Cause::Other
                };
                return Some((*next, cause));
            }
        }
        // The docking the plan wants, in a free-flight phase that does not expect it itself
        // (an inelastic re-hit during `recovery`): the plan's `docked` phase, not a fault. A
        // phase with its own `Docked` trigger has used the edge above.
        if docked && !phase.shape.in_contact() {
            if let Some(id) = plan.docked {
                return Some((Next::Phase(id), Cause::Docked));
            }
        }
        // The approach ran out of its bounds: once, then the safe phase moves away.
        if self.wall_lost
            && !phase.shape.in_contact()
            && self.active_fault != Some(FaultKind::WallNotFound)
        {
            return Some((Next::Fault(FaultKind::WallNotFound), Cause::Other));
        }
        let mismatch = match (phase.shape.in_contact(), contact) {
            (true, false) => Some(Next::Fault(FaultKind::ContactLost)),
            (false, true) => Some(Next::Fault(FaultKind::UnplannedContact)),
            _ => None,
        };
        mismatch.map(|next| (next, Cause::Other))
    }

    /// `g tan(theta*)` of the reference being left (`previous` its law's sample now): the
    /// lateral acceleration, at zero speed, of a reference with that attitude.
    fn reference_tilt(&self, previous: &TimeLawSample<T>, measured: &Measured<T>) -> T {
        let of_pitch = |pitch: T| {
            let (sin, cos) = pitch.sin_cos();
            if cos > T::ZERO {
                measured.gravity * sin / cos
            } else {
                measured.gravity * sin.sign()
            }
        };
        let g = measured.gravity;
        let tilt = match self.shape {
            _ if self.pending_entry => of_pitch(measured.theta),
            Shape::Lateral { .. } => previous.accel + measured.drag * previous.rate,
            Shape::Slide { .. } => of_pitch(self.constant),
            Shape::Rotate { .. } => of_pitch(previous.value),
        };
        // Within +-45 deg: beyond, the clamp holds the reference there.
        tilt.max(-g).min(g)
    }

    fn enter(&mut self, plan: &Plan<T, N>, id: PhaseId, now_nanos: i64, measured: &Measured<T>) {
        let Some(phase) = plan.phase(id).copied() else {
            return;
        };
        let keep = !self.pending_entry && phase.shape.same_kind(&self.shape);
        let previous = self.law.sample(now_nanos);
        let (value_measured, rate_measured, constant_measured) = measured.for_shape(&phase.shape);
        let resolve = |source: Source<T>, kept: T, measured: T| match source {
            Source::Keep if keep => kept,
            Source::Keep | Source::Measured => measured,
            Source::Given(value) => value,
        };
        let constant_source = match phase.shape {
            Shape::Lateral { height } | Shape::Rotate { height } => height,
            Shape::Slide { pitch } => pitch,
        };
        let value = resolve(phase.value, previous.value, value_measured);
        let rate = resolve(phase.rate, previous.rate, rate_measured);
        // Bumpless (SPEC 13): the new reference starts at the measured position and speed (or
        // the kept or given ones) and continues the attitude the vehicle was tracking: a
        // lateral law starts at the acceleration whose `theta*` is the previous reference's,
        // also after a rebound (the translational rebound keeps the pitch; starting at the
        // measured pitch instead put the attitude tracking error, 1.94 deg in the paper run,
        // into `theta*` as a step), and at the measured pitch only at the run's start or after
        // an invalid measurement. Every change of acceleration is then a ramp at the plan's
        // jerk limit (after a rebound no faster than the contact point clears, unless the law
        // pushes back towards the wall), except in a `rotate` phase, which may turn the
        // vehicle as fast as its law asks. Before the constant changes: a slide's `theta*` is
        // its constant.
        let jerk = plan.max_jerk;
        let (accel, jerk) = match phase.shape {
            Shape::Rotate { .. } => (T::ZERO, None),
            Shape::Lateral { .. } => {
                // A law that pushes towards the wall (a redock's press) wants the contact
                // back: the rebound's limit is for laws that move clear.
                let pushes =
                    matches!(phase.law, Primitive::Accelerate { accel, .. } if accel > T::ZERO);
                let tilt = self.reference_tilt(&previous, measured);
                let jerk = if self.after_rebound && !pushes {
                    jerk.map(|limit| limit.min(measured.rebound_jerk(rate)))
                } else {
                    jerk
                };
                (tilt - measured.drag * rate, jerk)
            }
            Shape::Slide { .. } if keep && matches!(phase.rate, Source::Keep) => {
                (previous.accel, jerk)
            }
            Shape::Slide { .. } => (T::ZERO, jerk),
        };
        self.constant = resolve(constant_source, self.constant, constant_measured);
        self.after_rebound = false;
        self.law
            .restart(now_nanos, (value, rate, accel), phase.law, jerk);
        self.phase = id;
        self.shape = phase.shape;
        self.entered_nanos = now_nanos;
        self.pending_entry = false;
    }
}
