//! Plans: fixed-capacity tables of phases that the supervisor runs (SPEC 9).
//!
//! A plan can be a `const` in firmware (see [`Plan::new`] and [`Plan::with`]) or be built from
//! data at run time ([`Plan::try_push`]); [`Plan::validate`] checks it either way.

use core::fmt;

use dfmav_model::Real;

use crate::{FaultKind, Primitive};

/// Index of a phase in its plan.
pub type PhaseId = u8;

/// Where a phase takes a number from when it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source<T> {
    /// Continue the previous phase's value (the time law is continuous across the switch). When
    /// the previous phase had another reference shape, this falls back to [`Source::Measured`].
    Keep,
    /// From the measured state at the switch (conditions (26)-(27) of the paper).
    Measured,
    /// A given value.
    Given(T),
}

/// The reference shape of a phase (SPEC 6), with the source of its constant part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape<T> {
    /// Free flight: `x* = rho`, `z* = height` (m).
    Lateral {
        /// Where the constant height `z*` comes from.
        height: Source<T>,
    },
    /// In contact, sliding: `beta* = rho`, `theta* = pitch` (rad).
    Slide {
        /// Where the constant pitch `theta_c` comes from.
        pitch: Source<T>,
    },
    /// In contact, rotating about `P_V1`: `theta* = rho`, `beta* = height` (m).
    Rotate {
        /// Where the constant contact height `beta_c` comes from.
        height: Source<T>,
    },
}

impl<T> Shape<T> {
    /// `true` for the shapes of the VI mode.
    #[must_use]
    pub const fn in_contact(&self) -> bool {
        !matches!(self, Self::Lateral { .. })
    }

    /// `true` when two shapes drive the same quantities (so `Keep` is meaningful across them).
    #[must_use]
    pub const fn same_kind(&self, other: &Self) -> bool {
        matches!(
            (self, other),
            (Self::Lateral { .. }, Self::Lateral { .. })
                | (Self::Slide { .. }, Self::Slide { .. })
                | (Self::Rotate { .. }, Self::Rotate { .. })
        )
    }
}

/// A condition that ends a phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trigger<T> {
    /// At least this long in the phase, ns.
    Elapsed(i64),
    /// At or after this absolute time on the controller's clock, ns, once the plan's minimum
    /// dwell in the phase has passed (SPEC 9).
    AtTime(i64),
    /// The contact sensor reports contact.
    ContactMade,
    /// Inelastic docking: the contact sensor switched on since the previous evaluation.
    Docked,
    /// A rebound: impacts were counted since the previous evaluation and there is no contact.
    Rebound,
    /// The contact sensor reports no contact.
    ContactLost,
    /// The reference is close to the nominal wall: `alpha_nom - rho <= distance` (m).
    WallDistanceBelow(T),
    /// `rho` at or below a value.
    ValueBelow(T),
    /// `rho` at or above a value.
    ValueAbove(T),
}

/// Where a trigger sends the supervisor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Next {
    /// To a phase of the plan (possibly the same one, which restarts it).
    Phase(PhaseId),
    /// To the plan's safe phase for the current contact state, raising a fault.
    Fault(FaultKind),
}

/// The most exit triggers a phase can have.
pub const MAX_TRIGGERS: usize = 4;

/// One phase of a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase<T> {
    /// A short name for logs (`"hover"`, `"dock"`...).
    pub name: &'static str,
    /// The reference shape and its constant part.
    pub shape: Shape<T>,
    /// Where `rho` starts.
    pub value: Source<T>,
    /// Where `rho'` starts.
    pub rate: Source<T>,
    /// How `rho''` evolves.
    pub law: Primitive<T>,
    /// Exit triggers, checked in order after the contact events.
    pub triggers: [Option<(Trigger<T>, Next)>; MAX_TRIGGERS],
}

impl<T: Copy> Phase<T> {
    /// A phase with no triggers.
    #[must_use]
    pub const fn new(
        name: &'static str,
        shape: Shape<T>,
        value: Source<T>,
        rate: Source<T>,
        law: Primitive<T>,
    ) -> Self {
        Self {
            name,
            shape,
            value,
            rate,
            law,
            triggers: [None; MAX_TRIGGERS],
        }
    }

    /// Adds a trigger in the first free slot; a fifth trigger is recorded as an overflow that
    /// [`Plan::validate`] reports.
    #[must_use]
    #[allow(
        clippy::indexing_slicing,
        reason = "`i < MAX_TRIGGERS` is checked by the loop; `get_mut` is not a const fn"
    )]
    pub const fn on(mut self, trigger: Trigger<T>, next: Next) -> Self {
        let mut i = 0;
        while i < MAX_TRIGGERS {
            if self.triggers[i].is_none() {
                self.triggers[i] = Some((trigger, next));
                return self;
            }
            i += 1;
        }
        self.name = OVERFLOW_NAME;
        self
    }
}

const OVERFLOW_NAME: &str = "\u{0}overflow";

/// Every phase name a flight computer knows: those of the built-in plans, and `"scenario"`
/// for a scenario file's phases (which keep their own names on the simulator's side). A phase
/// name is a `&'static str`, so a configuration received over a link
/// (`dfmav_link::upload`) names its phases from this table.
pub const PHASE_NAMES: [&str; 21] = [
    "scenario",
    "approach",
    "back_off",
    "brake",
    "creep",
    "depart",
    "dock",
    "emergency_undock",
    "hold",
    "hover",
    "level",
    "press",
    "push",
    "recovery",
    "retreat",
    "rotate",
    "settle",
    "slide",
    "tilt",
    "transit",
    "wall_hold",
];

/// The name of [`PHASE_NAMES`] spelled by `bytes`, if it is one.
#[must_use]
pub fn known_phase_name(bytes: &[u8]) -> Option<&'static str> {
    PHASE_NAMES
        .into_iter()
        .find(|name| name.as_bytes() == bytes)
}

/// A plan of at most `N` phases, with its special phases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan<T, const N: usize> {
    phases: [Option<Phase<T>>; N],
    len: usize,
    overflow: bool,
    /// The phase the plan starts in.
    pub start: PhaseId,
    /// Where a rebound goes when the current phase has no `Rebound` trigger.
    pub recovery: PhaseId,
    /// The safe phase for faults in free flight: retreat from the wall and hover.
    pub safe_free_flight: PhaseId,
    /// The safe phase for faults in contact: undock.
    pub safe_contact: PhaseId,
    /// Where an inelastic docking goes when the current (free-flight) phase has no
    /// [`Trigger::Docked`] of its own, typically an elastic impact followed by an inelastic
    /// re-hit during `recovery` (SPEC 9). `None`: such a docking is an
    /// [`FaultKind::UnplannedContact`]. Must be a wall-contact phase.
    pub docked: Option<PhaseId>,
    /// A timed trigger ([`Trigger::AtTime`]) fires only after this long in the phase, ns
    /// (SPEC 9: 2 s).
    pub min_dwell_nanos: i64,
    /// Rebounds in a row (without docking in between) that raise
    /// [`FaultKind::RepeatedRebounds`]. SPEC 9 / issue: 3.
    pub max_rebounds: u8,
    /// What the plan is for (SPEC 13): a run that reaches it ends in `mission_complete`.
    pub goal: Goal,
    /// The largest jerk (third derivative of `rho`) of a time law outside `rotate` phases, per
    /// second cubed (SPEC 13: bumpless, jerk-limited laws); `None`: the paper's laws, whose
    /// acceleration steps.
    pub max_jerk: Option<T>,
}

/// The jerk limit of the built-in plans and of a scenario's custom plans by default, m/s^3:
/// a `theta*` that changes by at most about `J h / g` per tick of `h` s (0.06 deg at 1 ms,
/// 0.3 deg at 5 ms).
pub const DEFAULT_MAX_JERK: f64 = 10.0;

/// A plan's goal (SPEC 13).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Goal {
    /// Flying the run's duration without a fault (a hover test): no phase to reach.
    #[default]
    Duration,
    /// Entering `phase`; with `after_release`, only after the vehicle has left the wall once
    /// (the built-in plans: a release, then the final phase).
    Phase {
        /// The goal phase.
        phase: PhaseId,
        /// Whether a release must come first.
        after_release: bool,
    },
}

impl<T: Copy, const N: usize> Plan<T, N> {
    /// An empty plan; every special phase is 0 until set.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            phases: [None; N],
            len: 0,
            overflow: false,
            start: 0,
            recovery: 0,
            safe_free_flight: 0,
            safe_contact: 0,
            docked: None,
            min_dwell_nanos: 2_000_000_000,
            max_rebounds: 3,
            goal: Goal::Duration,
            max_jerk: None,
        }
    }

    /// Appends a phase (for `const` plans); a phase beyond `N` is recorded as an overflow that
    /// [`Plan::validate`] reports.
    #[must_use]
    #[allow(
        clippy::indexing_slicing,
        reason = "`len < N` is checked first; `get_mut` is not a const fn"
    )]
    pub const fn with(mut self, phase: Phase<T>) -> Self {
        if self.len < N {
            self.phases[self.len] = Some(phase);
            self.len += 1;
        } else {
            self.overflow = true;
        }
        self
    }

    /// Sets the special phases (for `const` plans).
    #[must_use]
    pub const fn with_special(
        mut self,
        start: PhaseId,
        recovery: PhaseId,
        safe_free_flight: PhaseId,
        safe_contact: PhaseId,
    ) -> Self {
        self.start = start;
        self.recovery = recovery;
        self.safe_free_flight = safe_free_flight;
        self.safe_contact = safe_contact;
        self
    }

    /// Sets the jerk limit (for `const` plans); see [`Plan::max_jerk`].
    #[must_use]
    pub const fn with_max_jerk(mut self, jerk: T) -> Self {
        self.max_jerk = Some(jerk);
        self
    }

    /// Sets how many rebounds in a row raise a fault (for `const` plans); see
    /// [`Plan::max_rebounds`].
    #[must_use]
    pub const fn with_max_rebounds(mut self, rebounds: u8) -> Self {
        self.max_rebounds = rebounds;
        self
    }

    /// Sets the goal (for `const` plans); see [`Plan::goal`].
    #[must_use]
    pub const fn with_goal(mut self, goal: Goal) -> Self {
        self.goal = goal;
        self
    }

    /// Names the plan-level docking phase (for `const` plans); see [`Plan::docked`].
    #[must_use]
    pub const fn with_docked(mut self, docked: PhaseId) -> Self {
        self.docked = Some(docked);
        self
    }

    /// The same plan at capacity `M`: every phase, the special phases and the settings. A plan
    /// with more phases than `M` records an overflow that [`Plan::validate`] reports.
    #[must_use]
    pub fn resized<const M: usize>(&self) -> Plan<T, M> {
        self.map_phases(|phase| *phase, self.max_jerk)
    }

    /// The plan at capacity `M` with every phase through `f` and the rest copied: the one copy
    /// of the plan's header ([`Plan::resized`], [`Plan::cast`]).
    pub(crate) fn map_phases<U: Copy, const M: usize>(
        &self,
        f: impl Fn(&Phase<T>) -> Phase<U>,
        max_jerk: Option<U>,
    ) -> Plan<U, M> {
        let mut plan = Plan::<U, M>::new();
        for phase in self.phases() {
            plan = plan.with(f(phase));
        }
        plan.overflow |= self.overflow;
        plan.start = self.start;
        plan.recovery = self.recovery;
        plan.safe_free_flight = self.safe_free_flight;
        plan.safe_contact = self.safe_contact;
        plan.docked = self.docked;
        plan.min_dwell_nanos = self.min_dwell_nanos;
        plan.max_rebounds = self.max_rebounds;
        plan.goal = self.goal;
        plan.max_jerk = max_jerk;
        plan
    }

    /// Removes every phase (in place: a plan is kilobytes, too much for a copy on a small
    /// stack); the special phases and settings stay.
    pub fn clear(&mut self) {
        for slot in &mut self.phases {
            *slot = None;
        }
        self.len = 0;
        self.overflow = false;
    }

    /// Appends a phase and returns its id.
    ///
    /// # Errors
    /// Hands the phase back when the plan is full.
    pub fn try_push(&mut self, phase: Phase<T>) -> Result<PhaseId, Phase<T>> {
        let id = PhaseId::try_from(self.len).map_err(|_| phase)?;
        match self.phases.get_mut(self.len) {
            Some(slot) => {
                *slot = Some(phase);
                self.len += 1;
                Ok(id)
            }
            None => Err(phase),
        }
    }

    /// The number of phases.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.len
    }

    /// `true` when the plan has no phase.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The phase with this id.
    #[must_use]
    pub fn phase(&self, id: PhaseId) -> Option<&Phase<T>> {
        self.phases.get(usize::from(id)).and_then(Option::as_ref)
    }

    /// The phases in order.
    pub fn phases(&self) -> impl Iterator<Item = &Phase<T>> {
        self.phases.iter().filter_map(Option::as_ref)
    }
}

impl<T: Copy, const N: usize> Default for Plan<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const N: usize> Plan<T, N> {
    /// Checks that the plan can run: not empty, no overflow, every target and special phase
    /// (including an optional `docked`) exists, every number finite, every time law feasible, special phases of the right shape,
    /// and no `Keep` in the start phase (it has no previous phase).
    ///
    /// # Errors
    /// The first problem, with the phase it is in.
    pub fn validate(&self) -> Result<(), PlanError> {
        use PlanErrorKind as K;
        if self.overflow || N > usize::from(PhaseId::MAX) + 1 {
            return Err(PlanError::plan(K::TooManyPhases));
        }
        if self.is_empty() {
            return Err(PlanError::plan(K::Empty));
        }
        let exists = |id: PhaseId| usize::from(id) < self.len;
        for (field, id) in [
            ("start", self.start),
            ("recovery", self.recovery),
            ("safe_free_flight", self.safe_free_flight),
            ("safe_contact", self.safe_contact),
        ] {
            if !exists(id) {
                return Err(PlanError::plan(K::UnknownSpecial(field)));
            }
        }
        if let Some(docked) = self.docked {
            if !exists(docked) {
                return Err(PlanError::plan(K::UnknownSpecial("docked")));
            }
        }
        if self
            .max_jerk
            .is_some_and(|jerk| !(jerk.is_finite() && jerk > T::ZERO))
        {
            return Err(PlanError::plan(K::InvalidLaw));
        }
        if let Goal::Phase { phase, .. } = self.goal {
            if !exists(phase) {
                return Err(PlanError::plan(K::UnknownSpecial("goal")));
            }
        }
        let shape_of = |id: PhaseId| self.phase(id).map(|p| p.shape.in_contact());
        if shape_of(self.recovery) != Some(false) || shape_of(self.safe_free_flight) != Some(false)
        {
            return Err(PlanError::plan(K::SpecialShape(
                "recovery and safe_free_flight must be free-flight phases",
            )));
        }
        if shape_of(self.safe_contact) != Some(true) {
            return Err(PlanError::plan(K::SpecialShape(
                "safe_contact must be a wall-contact phase",
            )));
        }
        if self.docked.is_some_and(|id| shape_of(id) != Some(true)) {
            return Err(PlanError::plan(K::SpecialShape(
                "docked must be a wall-contact phase",
            )));
        }
        if self.min_dwell_nanos < 0 {
            return Err(PlanError::plan(K::NegativeTime));
        }
        if self.max_rebounds == 0 {
            return Err(PlanError::plan(K::ZeroRebounds));
        }
        for (index, phase) in self.phases().enumerate() {
            let error = |kind| {
                Err(PlanError {
                    phase: Some(index),
                    kind,
                })
            };
            if phase.name == OVERFLOW_NAME {
                return error(K::TooManyTriggers);
            }
            if !phase.law.is_valid() {
                return error(K::InvalidLaw);
            }
            let constant = match phase.shape {
                Shape::Lateral { height } | Shape::Rotate { height } => height,
                Shape::Slide { pitch } => pitch,
            };
            for source in [constant, phase.value, phase.rate] {
                match source {
                    Source::Given(v) if !v.is_finite() => return error(K::NotFinite),
                    Source::Keep if index == usize::from(self.start) => {
                        return error(K::KeepAtStart);
                    }
                    _ => {}
                }
            }
            for (trigger, next) in phase.triggers.iter().flatten() {
                match *trigger {
                    Trigger::Elapsed(t) | Trigger::AtTime(t) if t < 0 => {
                        return error(K::NegativeTime);
                    }
                    Trigger::WallDistanceBelow(v)
                    | Trigger::ValueBelow(v)
                    | Trigger::ValueAbove(v)
                        if !v.is_finite() =>
                    {
                        return error(K::NotFinite);
                    }
                    _ => {}
                }
                if let Next::Phase(id) = next {
                    if !exists(*id) {
                        return error(K::UnknownTarget(*id));
                    }
                }
            }
        }
        Ok(())
    }
}

/// A problem [`Plan::validate`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanError {
    /// The phase (index in the plan) the problem is in, `None` for the plan as a whole.
    pub phase: Option<usize>,
    /// What is wrong.
    pub kind: PlanErrorKind,
}

impl PlanError {
    const fn plan(kind: PlanErrorKind) -> Self {
        Self { phase: None, kind }
    }
}

/// What is wrong with a plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PlanErrorKind {
    /// The plan has no phase.
    Empty,
    /// More phases than the capacity `N` (or than 256).
    TooManyPhases,
    /// More than [`MAX_TRIGGERS`] triggers in a phase.
    TooManyTriggers,
    /// A special phase (named) does not exist.
    UnknownSpecial(&'static str),
    /// A special phase has the wrong shape.
    SpecialShape(&'static str),
    /// A trigger targets a phase that does not exist.
    UnknownTarget(PhaseId),
    /// A given number is not finite.
    NotFinite,
    /// A time is negative.
    NegativeTime,
    /// A time law is infeasible (non-finite, or a trapezoid without positive acceleration and
    /// duration).
    InvalidLaw,
    /// The start phase uses `Keep`, but nothing precedes it.
    KeepAtStart,
    /// `max_rebounds` is zero.
    ZeroRebounds,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(phase) = self.phase {
            write!(f, "phase {phase}: ")?;
        }
        match self.kind {
            PlanErrorKind::Empty => f.write_str("the plan has no phase"),
            PlanErrorKind::TooManyPhases => f.write_str("the plan has more phases than its capacity"),
            PlanErrorKind::TooManyTriggers => {
                write!(f, "more than {MAX_TRIGGERS} exit triggers")
            }
            PlanErrorKind::UnknownSpecial(name) => {
                write!(f, "the `{name}` phase does not exist")
            }
            PlanErrorKind::SpecialShape(what) => f.write_str(what),
            PlanErrorKind::UnknownTarget(id) => {
                write!(f, "a trigger goes to phase {id}, which does not exist")
            }
            PlanErrorKind::NotFinite => f.write_str("a given value is not finite"),
            PlanErrorKind::NegativeTime => f.write_str("a time is negative"),
            PlanErrorKind::InvalidLaw => f.write_str(
                "the time law is infeasible (non-finite, or a trapezoid without positive accel and duration)",
            ),
            PlanErrorKind::KeepAtStart => {
                f.write_str("the start phase cannot `keep` values: no phase precedes it")
            }
            PlanErrorKind::ZeroRebounds => f.write_str("max_rebounds must be at least 1"),
        }
    }
}
