//! What a run reports as it happens: events, tick samples, the [`Recorder`] seam, and how it
//! ended.

use dfmav_control::{EstimateReport, FaultKind, ImuSample, Mode, PositionFix, Telemetry};
use dfmav_model::{Input, State};
use serde::Serialize;

use crate::plant::{PlantEvent, PlantFailure};
use crate::remote::{LinkEvent, LinkFailure};

/// A signal that stopped a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    /// SIGHUP (the terminal closed).
    Hangup,
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGQUIT (Ctrl-\\).
    Quit,
    /// SIGTERM.
    Terminate,
}

impl Signal {
    /// Every signal that stops a run cleanly.
    pub const ALL: [Self; 4] = [Self::Hangup, Self::Interrupt, Self::Quit, Self::Terminate];

    /// The signal's number: 1, 2, 3 or 15.
    #[must_use]
    pub const fn number(self) -> usize {
        match self {
            Self::Hangup => 1,
            Self::Interrupt => 2,
            Self::Quit => 3,
            Self::Terminate => 15,
        }
    }

    /// The signal with this number, if it is one of these.
    #[must_use]
    pub const fn from_number(number: usize) -> Option<Self> {
        match number {
            1 => Some(Self::Hangup),
            2 => Some(Self::Interrupt),
            3 => Some(Self::Quit),
            15 => Some(Self::Terminate),
            _ => None,
        }
    }

    /// The exit code of a process stopped by it: 128 + the number (129, 130, 131, 143).
    #[must_use]
    pub const fn exit_code(self) -> u8 {
        match self {
            Self::Hangup => 129,
            Self::Interrupt => 130,
            Self::Quit => 131,
            Self::Terminate => 143,
        }
    }

    /// `SIGHUP`, `SIGINT`, `SIGQUIT` or `SIGTERM`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Hangup => "SIGHUP",
            Self::Interrupt => "SIGINT",
            Self::Quit => "SIGQUIT",
            Self::Terminate => "SIGTERM",
        }
    }
}

/// Why a run ended. Serialised as its [`name`](Termination::name).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The plan reached its goal (SPEC 13) and no controller fault was raised; the run flew on
    /// to its duration.
    MissionComplete,
    /// The duration ended before the goal, in this phase, and no fault was raised.
    TimedOut(u8),
    /// The controller raised this fault (the first), and the run flew on in the safe phase to
    /// its duration.
    Fault(FaultKind),
    /// The plant failed.
    Plant(PlantFailure),
    /// A signal stopped the run at a step boundary.
    Interrupted(Signal),
    /// The link to the flight computer failed (a HIL run, `docs/hil.md`).
    Link(LinkFailure),
}

impl Serialize for Termination {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl core::fmt::Display for Termination {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl Termination {
    /// A stable name: `mission_complete`, `timed_out`, a controller fault's name
    /// (`unplanned_contact`, `wall_not_found`, ...), `geometry_failure`, `painleve`,
    /// `non_finite`, `zeno`, `interrupted`, `link_lost`, `link_timeout`, `invalid_command`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::MissionComplete => "mission_complete",
            Self::TimedOut(_) => "timed_out",
            Self::Fault(kind) => kind.name(),
            Self::Plant(PlantFailure::GeometryFailure) => "geometry_failure",
            Self::Plant(PlantFailure::Painleve) => "painleve",
            Self::Plant(PlantFailure::NonFinite) => "non_finite",
            Self::Plant(PlantFailure::Zeno) => "zeno",
            Self::Interrupted(_) => "interrupted",
            Self::Link(failure) => failure.name(),
        }
    }

    /// A one-line description.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Self::MissionComplete => "the plan reached its goal",
            Self::TimedOut(_) => "the duration ended before the plan reached its goal",
            Self::Fault(_) => "the controller raised a fault",
            Self::Plant(failure) => failure.describe(),
            Self::Interrupted(Signal::Hangup) => "interrupted by SIGHUP",
            Self::Interrupted(Signal::Interrupt) => "interrupted by SIGINT",
            Self::Interrupted(Signal::Quit) => "interrupted by SIGQUIT",
            Self::Interrupted(Signal::Terminate) => "interrupted by SIGTERM",
            Self::Link(failure) => failure.describe(),
        }
    }
}

/// Something the run reports: plant events and what the controller did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimEvent {
    /// An impact, a resting contact or a release.
    Plant(PlantEvent),
    /// The plant changed mode.
    ModeSwitch {
        /// Time, s.
        t: f64,
        /// From.
        from: Mode,
        /// To.
        to: Mode,
    },
    /// The supervisor changed phase.
    PhaseChange {
        /// Time, s.
        t: f64,
        /// From (phase index).
        from: u8,
        /// To (phase index).
        to: u8,
    },
    /// The controller raised a fault.
    Fault {
        /// Time, s.
        t: f64,
        /// Which.
        kind: FaultKind,
    },
    /// A reset would have raised the kinetic energy (never expected; logged if it happens).
    EnergyGain {
        /// Time, s.
        t: f64,
        /// Before, J.
        before: f64,
        /// After, J.
        after: f64,
    },
    /// The link to the flight computer dropped or repeated something (a HIL run).
    Link {
        /// Time of the evaluation, s.
        t: f64,
        /// What happened.
        event: LinkEvent,
    },
    /// The plan reached its goal (SPEC 13; once).
    Goal {
        /// Time, s.
        t: f64,
    },
    /// The run ended.
    Termination {
        /// Time, s.
        t: f64,
        /// Why.
        cause: Termination,
    },
}

/// One controller tick as the loggers see it.
#[derive(Clone, Copy, Debug)]
pub struct TickSample<'a> {
    /// Simulation time, ns.
    pub time_nanos: i64,
    /// True state (free-flight coordinates).
    pub truth: State<f64>,
    /// What the sensors reported (`kind = "state"`; zero for `"imu"`).
    pub measured: State<f64>,
    /// The IMU's sample (`kind = "imu"`, from the second tick on).
    pub imu: Option<ImuSample<f64>>,
    /// The position fix that arrived at this tick (`kind = "imu"`).
    pub fix: Option<PositionFix<f64>>,
    /// The plant's mode (what the contact sensor reported).
    pub in_contact: bool,
    /// The latched impact counter the controller saw.
    pub impact_count: u32,
    /// The applied input.
    pub applied: Input<f64>,
    /// `alpha_V`, m.
    pub contact_point_x: f64,
    /// The true `F_X` of the applied input, N.
    pub lateral_force: f64,
    /// The wall's normal force (paper: `F_X + d_x`; rigid: `N`), N, in contact.
    pub normal_force: Option<f64>,
    /// The controller's telemetry.
    pub telemetry: &'a Telemetry<f64>,
    /// The state the controller used and its estimator's report (`None` for a flight computer
    /// over a link or an external controller).
    pub estimate: Option<EstimateReport<f64>>,
}

/// Receives the run as it happens (the MCAP logger, the summary builder).
pub trait Recorder {
    /// Called at every controller tick.
    ///
    /// # Errors
    /// A recorder may fail (I/O); the run stops and reports it.
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), crate::SimError>;
    /// Called for every event, in time order.
    ///
    /// # Errors
    /// As for [`Recorder::tick`].
    fn event(&mut self, event: &SimEvent) -> Result<(), crate::SimError>;
}

/// A recorder that ignores everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoRecorder;

impl Recorder for NoRecorder {
    fn tick(&mut self, _: &TickSample<'_>) -> Result<(), crate::SimError> {
        Ok(())
    }
    fn event(&mut self, _: &SimEvent) -> Result<(), crate::SimError> {
        Ok(())
    }
}

/// Fans out to two recorders.
pub struct Both<'a, A: ?Sized, B: ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: Recorder + ?Sized, B: Recorder + ?Sized> Recorder for Both<'_, A, B> {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), crate::SimError> {
        self.0.tick(sample)?;
        self.1.tick(sample)
    }
    fn event(&mut self, event: &SimEvent) -> Result<(), crate::SimError> {
        self.0.event(event)?;
        self.1.event(event)
    }
}

/// What a finished run reports directly (the summary has the rest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Why it ended.
    pub termination: Termination,
    /// When, s.
    pub end_time: f64,
    /// The final true state.
    pub final_state: State<f64>,
    /// Every applied input was inside the box.
    pub input_box_ok: bool,
    /// Every state and command was finite.
    pub finite: bool,
    /// Controller faults raised.
    pub faults: dfmav_control::FaultFlags,
}
