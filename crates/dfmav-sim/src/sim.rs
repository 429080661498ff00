//! The HIL-style loop (SPEC 7): plant -> sensors -> flight computer -> actuators -> plant, at a
//! fixed integration step with the controller ticked every `tick / step` steps.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use dfmav_control::{
    Config, ContactGains, FaultKind, FreeFlightGains, MeasurementLimits, Mode, Plan, SensorFrame,
    Telemetry,
};
use dfmav_link::Precision;
use dfmav_model::{Fidelity, Input, Params, ReboundModel, State};
use serde::Serialize;

use crate::hil::{ActuatorSettings, Actuators, SensorSettings, Sensors, Wind, WindSettings};
use crate::link::LinkFailure;
use crate::link::client::{LinkEvent, LinkStats, RemoteComputer};
use crate::plant::{Advance, MAX_EVENTS_PER_STEP, Plant, PlantEvent, PlantFailure, ZenoSettings};
use crate::precision::Onboard;

/// Capacity of plans built from scenario files.
pub const MAX_PHASES: usize = 32;

/// Everything a run needs, already validated (see [`crate::scenario`]).
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Vehicle, wall and impact parameters. The plant uses the true values; the controller
    /// reads only the nominal ones.
    pub params: Params<f64>,
    /// VI plant fidelity.
    pub fidelity: Fidelity,
    /// Rebound reset model.
    pub rebound: ReboundModel,
    /// Zeno guard.
    pub zeno: ZenoSettings,
    /// Integration step, ns.
    pub step_nanos: i64,
    /// Controller period, ns (a multiple of the step).
    pub tick_nanos: i64,
    /// Run length, ns.
    pub duration_nanos: i64,
    /// Initial state.
    pub initial: State<f64>,
    /// Seed of every random stream.
    pub seed: u64,
    /// FF gains.
    pub free_flight: FreeFlightGains<f64>,
    /// VI gains.
    pub contact: ContactGains<f64>,
    /// Measurement plausibility limits of the controller.
    pub limits: MeasurementLimits<f64>,
    /// The plan.
    pub plan: Plan<f64, MAX_PHASES>,
    /// The flight computer's float precision (`run.controller_precision`). `F32` runs the
    /// flight computer on the configuration rounded to `f32` ([`crate::precision::config_as`]),
    /// each sensor frame narrowed before the tick or interrupt and the command widened after
    /// ([`dfmav_link::narrow_frame`], [`dfmav_link::widen_command`]).
    pub controller_precision: Precision,
    /// Sensors.
    pub sensors: SensorSettings,
    /// Actuators.
    pub actuators: ActuatorSettings,
    /// Wind.
    pub wind: WindSettings,
}

impl SimConfig {
    /// The flight computer's configuration: what the controller is allowed to know of this
    /// run (the nominal parameters, the gains, the plan, the tick period, the limits), in
    /// `f64`; [`crate::precision::config_as`] rounds it to the controller's precision.
    #[must_use]
    pub fn controller_config(&self) -> Config<f64, MAX_PHASES> {
        Config {
            params: self.params,
            free_flight: self.free_flight,
            contact: self.contact,
            plan: self.plan,
            period_nanos: self.tick_nanos,
            limits: self.limits,
        }
    }
}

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
    /// The run reached its duration.
    Completed,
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
    /// A stable name: `completed`, `geometry_failure`, `painleve`, `non_finite`, `zeno`,
    /// `interrupted`, `link_lost`, `link_timeout`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Completed => "completed",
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
            Self::Completed => "run completed",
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
    /// What the sensors reported.
    pub measured: State<f64>,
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

/// A simulation ready to run.
pub struct Simulation {
    config: SimConfig,
    plant: Plant,
    computer: Onboard,
    sensors: Sensors,
    actuators: Actuators,
    wind: Wind,
    impact_count: u32,
    last_phase: u8,
    events: Vec<PlantEvent>,
    link_events: Vec<LinkEvent>,
    stop: Option<Arc<AtomicUsize>>,
    progress: Option<Progress>,
    /// The next integration step (a tick boundary between two [`Simulation::step`] calls).
    next_step: i64,
    /// Integration steps per controller tick (computed once: a division per step costs).
    steps_per_tick: i64,
    /// Integration steps of the whole run.
    total_steps: i64,
    /// The command held since the last evaluation.
    command: Input<f64>,
    input_box_ok: bool,
    finite: bool,
    /// The true state and the frame sensed for the next tick ([`Simulation::sense`]).
    sensed: Option<(State<f64>, SensorFrame<f64>)>,
    outcome: Option<Outcome>,
    /// The telemetry of the last tick whose command came from outside.
    external: Telemetry<f64>,
}

/// Where the command of a controller tick comes from ([`Simulation::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Controller {
    /// The built-in flight computer (`dfmav-control`), with its contact-sensor interrupt.
    Builtin,
    /// A command computed elsewhere (a controller written in Python), `(u_M, u_F)` in N and
    /// rad, before the actuators' saturation.
    External(Input<f64>),
}

/// The telemetry recorded for a tick whose command came from outside: the time, the mode the
/// contact sensor reported, the plan's start phase (the flight computer never leaves it) and
/// the command; everything else default.
fn external_telemetry(frame: &SensorFrame<f64>, phase: u8, command: Input<f64>) -> Telemetry<f64> {
    Telemetry {
        time_nanos: frame.time_nanos,
        phase,
        mode: if frame.contact {
            Mode::Contact
        } else {
            Mode::FreeFlight
        },
        command,
        ..Telemetry::default()
    }
}

/// A progress callback: `(simulated ns so far, total ns)`.
pub type Progress = Box<dyn FnMut(i64, i64) + Send>;

/// Steps between two progress callbacks.
const PROGRESS_EVERY: i64 = 1 << 14;

impl Simulation {
    /// Builds the plant, the flight computer and the HIL models.
    ///
    /// # Errors
    /// [`crate::SimError::Config`] if the flight computer rejects the configuration.
    pub fn new(config: SimConfig) -> Result<Self, crate::SimError> {
        if config.step_nanos <= 0
            || config.tick_nanos <= 0
            || config.tick_nanos % config.step_nanos != 0
            || config.duration_nanos < 0
        {
            return Err(crate::SimError::Timing {
                step_nanos: config.step_nanos,
                tick_nanos: config.tick_nanos,
                duration_nanos: config.duration_nanos,
            });
        }
        let computer = Onboard::new(config.controller_precision, &config.controller_config())
            .map_err(crate::SimError::Config)?;
        let plant = Plant::new(
            config.params,
            config.fidelity,
            config.rebound,
            config.zeno,
            config.initial,
        );
        // Independent, reproducible streams for sensors and wind.
        let sensors = Sensors::new(config.sensors, config.seed ^ 0x5E45_0005);
        let wind = Wind::new(config.wind.clone(), config.seed ^ 0x0057_14D0);
        let hover = Input {
            thrust: config.params.hover_thrust(),
            flap: 0.0,
        };
        let actuators = Actuators::new(config.actuators, hover);
        let command = actuators.output();
        let last_phase = config.plan.start;
        let steps_per_tick = config.tick_nanos / config.step_nanos;
        let total_steps = config.duration_nanos / config.step_nanos;
        Ok(Self {
            config,
            plant,
            computer,
            sensors,
            actuators,
            wind,
            impact_count: 0,
            last_phase,
            events: Vec::with_capacity(MAX_EVENTS_PER_STEP),
            link_events: Vec::new(),
            stop: None,
            progress: None,
            next_step: 0,
            steps_per_tick,
            total_steps,
            command,
            input_box_ok: true,
            finite: true,
            sensed: None,
            outcome: None,
            external: Telemetry::default(),
        })
    }

    /// Stops the run at the next step once `flag` holds a signal number (2 or 15, as
    /// `signal_hook::flag::register_usize` stores it): the run then ends
    /// [`Termination::Interrupted`], with its recorders finished as for any other end.
    #[must_use]
    pub fn with_stop(mut self, flag: Arc<AtomicUsize>) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Replaces the in-process flight computer by one at the other end of a link (already
    /// connected, [`crate::link::LinkClient::connect`]): every tick and contact-sensor
    /// interrupt goes over it, and a link failure ends the run ([`Termination::Link`]).
    #[must_use]
    pub fn with_remote(mut self, remote: Box<dyn RemoteComputer>) -> Self {
        self.computer = Onboard::Remote(remote, Box::default());
        self
    }

    /// The link's counts, in a HIL run.
    #[must_use]
    pub fn link_stats(&mut self) -> Option<LinkStats> {
        self.computer.remote().map(|remote| remote.stats())
    }

    /// Calls `progress` every few thousand steps.
    #[must_use]
    pub fn with_progress(mut self, progress: Progress) -> Self {
        self.progress = Some(progress);
        self
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The flight computer's telemetry of its last evaluation, in `f64` (exact for an `f32`
    /// flight computer).
    #[must_use]
    pub fn telemetry(&self) -> Telemetry<f64> {
        *self.computer.telemetry()
    }

    /// Runs to the end (or to a plant failure), feeding `recorder`: [`Simulation::step`] with
    /// the built-in controller until the run ends.
    ///
    /// # Errors
    /// Only a recorder's error; the simulation itself always ends with an [`Outcome`].
    pub fn run(&mut self, recorder: &mut dyn Recorder) -> Result<Outcome, crate::SimError> {
        loop {
            if let Some(outcome) = self.step(Controller::Builtin, recorder)? {
                return Ok(outcome);
            }
        }
    }

    /// The run's outcome once it has ended ([`Simulation::step`] returned it).
    #[must_use]
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// Simulation time of the next controller tick, ns (the end time once the run has ended).
    #[must_use]
    pub fn time_nanos(&self) -> i64 {
        match self.outcome {
            Some(outcome) => (outcome.end_time * 1e9).round() as i64,
            None => self.next_step * self.config.step_nanos,
        }
    }

    /// What the sensors report at the next controller tick: the frame the flight computer sees
    /// (and an external controller should use). Sensing draws the tick's sensor noise once: a
    /// second call before [`Simulation::step`] returns the same frame, and the step uses it.
    /// `None` once the run has ended.
    pub fn sense(&mut self) -> Option<SensorFrame<f64>> {
        if self.outcome.is_some() {
            return None;
        }
        let sensed = match self.sensed {
            Some(sensed) => sensed,
            None => self.measure_tick(),
        };
        self.sensed = Some(sensed);
        Some(sensed.1)
    }

    /// The frame of the tick at the next step, sensed now unless [`Simulation::sense`] already
    /// did.
    fn take_sensed(&mut self) -> (State<f64>, SensorFrame<f64>) {
        match self.sensed.take() {
            Some(sensed) => sensed,
            None => self.measure_tick(),
        }
    }

    fn measure_tick(&mut self) -> (State<f64>, SensorFrame<f64>) {
        self.plant.release_hold();
        let truth = self.plant.state();
        self.sensors.record_tick(&truth);
        let measured = self.sensors.measure(&truth);
        let frame = SensorFrame {
            time_nanos: self.next_step * self.config.step_nanos,
            state: measured,
            contact: self.plant.in_contact(),
            impact_count: self.impact_count,
        };
        (truth, frame)
    }

    /// Advances one controller period: the tick at the current time (sensing, the command of
    /// `controller`, the actuators, the recorder), then every integration step up to the next
    /// tick, with impacts, releases and resets located inside them. Returns the outcome when
    /// the run ends in this period (the last tick, at the end time, is observed and recorded,
    /// but its command is never applied), and the same outcome again on every later call,
    /// without recording anything.
    ///
    /// With [`Controller::External`] the flight computer is not evaluated: the given command
    /// goes through the actuators (saturation, lag, rate limit) and is held over the period,
    /// also across a release (there is no contact-sensor interrupt); the recorder sees a
    /// telemetry that holds only the command, the mode, the plan's start phase and the tick
    /// time.
    ///
    /// # Errors
    /// Only a recorder's error.
    pub fn step(
        &mut self,
        controller: Controller,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<Outcome>, crate::SimError> {
        if let Some(outcome) = self.outcome {
            return Ok(Some(outcome));
        }
        let steps_per_tick = self.steps_per_tick;
        loop {
            let k = self.next_step;
            let ended = self.integration_step(k, controller, recorder)?;
            self.next_step += 1;
            if ended {
                return Ok(self.outcome);
            }
            if self.next_step % steps_per_tick == 0 {
                return Ok(None);
            }
        }
    }

    /// Integration step `k`, with the controller tick at its start when it falls on the tick
    /// grid. Returns whether the run ended (its outcome is then in `self.outcome`).
    fn integration_step(
        &mut self,
        k: i64,
        controller: Controller,
        recorder: &mut dyn Recorder,
    ) -> Result<bool, crate::SimError> {
        let step = self.config.step_nanos;
        let steps_per_tick = self.steps_per_tick;
        let total_steps = self.total_steps;
        let h = step as f64 * 1e-9;
        let time_nanos = k * step;
        // The last pass (`k == total_steps`) only observes: the final tick is logged and
        // summarised, and the run ends there.
        let last = k == total_steps;
        if let Some(signal) = self
            .stop
            .as_ref()
            .and_then(|flag| Signal::from_number(flag.load(Ordering::Relaxed)))
        {
            let t = time_nanos as f64 * 1e-9;
            return self
                .finish(t, Termination::Interrupted(signal), recorder)
                .map(|outcome| self.ended(outcome));
        }
        if k % PROGRESS_EVERY == 0
            && let Some(progress) = self.progress.as_mut()
        {
            progress(time_nanos, self.config.duration_nanos);
        }
        let t = time_nanos as f64 * 1e-9;
        let end = (time_nanos + step) as f64 * 1e-9;
        let disturbance = self.wind.at(t, h);
        let tick = k % steps_per_tick == 0;
        if last && !tick {
            return self.complete(recorder).map(|outcome| self.ended(outcome));
        }
        // The command held over the step and the applied input; at a tick the controller
        // evaluates first and the recorder sees the tick (all inside this branch, so that the
        // sensed state and frame are not moved around).
        let applied = if tick {
            let (truth, frame) = self.take_sensed();
            match controller {
                Controller::Builtin => {
                    let evaluated = self.computer.evaluate(&frame, false);
                    self.link_events(t, recorder)?;
                    match evaluated {
                        Ok(command) => self.command = command,
                        Err(failure) => {
                            return self
                                .finish(t, Termination::Link(failure), recorder)
                                .map(|outcome| self.ended(outcome));
                        }
                    }
                    controller_events(
                        &mut self.last_phase,
                        t,
                        self.computer.telemetry(),
                        recorder,
                    )?;
                }
                Controller::External(command) => {
                    self.command = command;
                    self.external = external_telemetry(&frame, self.config.plan.start, command);
                }
            }
            let applied = self.actuators.apply(&self.config.params, self.command, h);
            let telemetry = match controller {
                Controller::Builtin => self.computer.telemetry(),
                Controller::External(_) => &self.external,
            };
            let params = &self.config.params;
            recorder.tick(&TickSample {
                time_nanos,
                truth,
                measured: frame.state,
                in_contact: frame.contact,
                impact_count: frame.impact_count,
                applied,
                contact_point_x: truth.contact_point_x_at(params, self.plant.arm_of(truth.theta)),
                lateral_force: dfmav_model::lateral_force_at(
                    params,
                    self.plant.pitch_of(truth.theta),
                    applied,
                ),
                normal_force: self.plant.normal_force(applied, disturbance),
                telemetry,
            })?;
            applied
        } else {
            self.actuators.apply(&self.config.params, self.command, h)
        };
        let mut applied = applied;
        let mut command = self.command;
        if last {
            return self.complete(recorder).map(|outcome| self.ended(outcome));
        }
        let mut segment_start = t;
        let mut done = false;
        for _ in 0..=MAX_EVENTS_PER_STEP {
            self.input_box_ok &= applied.is_inside_box(&self.config.params);
            let was_contact = self.plant.in_contact();
            self.events.clear();
            let advance =
                self.plant
                    .advance(segment_start, end, applied, disturbance, &mut self.events);
            let events = std::mem::take(&mut self.events);
            let mut contact = was_contact;
            for event in &events {
                contact = self.plant_event(event, contact, recorder)?;
            }
            self.events = events;
            match advance {
                Advance::Reached => {
                    done = true;
                    break;
                }
                Advance::Released(at) => {
                    if let Controller::Builtin = controller {
                        // Contact-sensor interrupt: evaluate the controller at the release.
                        let truth = self.plant.state();
                        let frame = SensorFrame {
                            time_nanos: (at * 1e9).round() as i64,
                            state: self.sensors.measure(&truth),
                            contact: false,
                            impact_count: self.impact_count,
                        };
                        let evaluated = self.computer.evaluate(&frame, true);
                        self.link_events(at, recorder)?;
                        command = match evaluated {
                            Ok(command) => command,
                            Err(failure) => {
                                return self
                                    .finish(at, Termination::Link(failure), recorder)
                                    .map(|outcome| self.ended(outcome));
                            }
                        };
                        self.command = command;
                        controller_events(
                            &mut self.last_phase,
                            at,
                            self.computer.telemetry(),
                            recorder,
                        )?;
                    }
                    // The new command drives the rest of the step (through the lag and rate
                    // limit, if any, from where the actuators are).
                    applied = self.actuators.apply(&self.config.params, command, end - at);
                    segment_start = at;
                }
                Advance::Failed(at, failure) => {
                    return self
                        .finish(at, Termination::Plant(failure), recorder)
                        .map(|outcome| self.ended(outcome));
                }
            }
        }
        if !done {
            return self
                .finish(end, Termination::Plant(PlantFailure::Zeno), recorder)
                .map(|outcome| self.ended(outcome));
        }
        let state = self.plant.state();
        self.finite &= state.is_finite() && command.thrust.is_finite() && command.flap.is_finite();
        if !state.is_finite() {
            return self
                .finish(end, Termination::Plant(PlantFailure::NonFinite), recorder)
                .map(|outcome| self.ended(outcome));
        }
        Ok(false)
    }

    /// Keeps the outcome of the run that just ended (the step's result is only whether it
    /// did: a small value on the hot path).
    fn ended(&mut self, outcome: Outcome) -> bool {
        self.outcome = Some(outcome);
        true
    }

    /// The run reached its duration.
    fn complete(&mut self, recorder: &mut dyn Recorder) -> Result<Outcome, crate::SimError> {
        if let Some(progress) = self.progress.as_mut() {
            progress(self.config.duration_nanos, self.config.duration_nanos);
        }
        // A duration that is not a whole number of steps ends at the last whole step.
        let step = self.config.step_nanos;
        let end = ((self.config.duration_nanos / step) * step) as f64 * 1e-9;
        self.finish(end, Termination::Completed, recorder)
    }

    fn finish(
        &mut self,
        t: f64,
        termination: Termination,
        recorder: &mut dyn Recorder,
    ) -> Result<Outcome, crate::SimError> {
        if let Some(remote) = self.computer.remote() {
            remote.close();
        }
        recorder.event(&SimEvent::Termination {
            t,
            cause: termination,
        })?;
        Ok(Outcome {
            termination,
            end_time: t,
            final_state: self.plant.state(),
            input_box_ok: self.input_box_ok,
            finite: self.finite,
            faults: self.computer.faults(),
        })
    }

    /// Records what the link noticed in the last evaluation.
    fn link_events(&mut self, t: f64, recorder: &mut dyn Recorder) -> Result<(), crate::SimError> {
        let Some(remote) = self.computer.remote() else {
            return Ok(());
        };
        remote.drain_events(&mut self.link_events);
        for event in self.link_events.drain(..) {
            recorder.event(&SimEvent::Link { t, event })?;
        }
        Ok(())
    }

    fn plant_event(
        &mut self,
        event: &PlantEvent,
        was_contact: bool,
        recorder: &mut dyn Recorder,
    ) -> Result<bool, crate::SimError> {
        let mode = |contact: bool| {
            if contact {
                Mode::Contact
            } else {
                Mode::FreeFlight
            }
        };
        recorder.event(&SimEvent::Plant(*event))?;
        let (t, contact_after) = match *event {
            PlantEvent::Impact(impact) => {
                self.impact_count = self.impact_count.wrapping_add(1);
                if impact.energy_after > impact.energy_before * (1.0 + 1e-12) {
                    recorder.event(&SimEvent::EnergyGain {
                        t: impact.t,
                        before: impact.energy_before,
                        after: impact.energy_after,
                    })?;
                }
                (impact.t, impact.kind == dfmav_model::ImpactKind::Inelastic)
            }
            PlantEvent::Rest {
                t,
                energy_before,
                energy_after,
                ..
            } => {
                if energy_after > energy_before * (1.0 + 1e-12) {
                    recorder.event(&SimEvent::EnergyGain {
                        t,
                        before: energy_before,
                        after: energy_after,
                    })?;
                }
                (t, true)
            }
            PlantEvent::Release { t, .. } => (t, false),
        };
        if contact_after != was_contact {
            recorder.event(&SimEvent::ModeSwitch {
                t,
                from: mode(was_contact),
                to: mode(contact_after),
            })?;
        }
        Ok(contact_after)
    }
}

/// The fault and phase changes of the evaluation whose telemetry this is.
fn controller_events(
    last_phase: &mut u8,
    t: f64,
    telemetry: &Telemetry<f64>,
    recorder: &mut dyn Recorder,
) -> Result<(), crate::SimError> {
    if let Some(kind) = telemetry.new_fault {
        recorder.event(&SimEvent::Fault { t, kind })?;
    }
    // Every phase entered, also those passed through inside one evaluation (a rebound and
    // a docking in the same tick), so the log does not depend on where the ticks fall.
    let entered = telemetry.entered;
    let count = usize::from(telemetry.transitions).min(entered.len());
    for &to in entered.iter().take(count) {
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: *last_phase,
            to,
        })?;
        *last_phase = to;
    }
    if telemetry.phase != *last_phase {
        // More changes than the record holds (a fault after a full chain).
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: *last_phase,
            to: telemetry.phase,
        })?;
        *last_phase = telemetry.phase;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::messages::State as StateMessage;

    /// Every tick's message and every event, as recorded.
    #[derive(Default)]
    struct Tape {
        params: Option<Params<f64>>,
        ticks: Vec<StateMessage>,
        events: Vec<SimEvent>,
    }

    impl Recorder for Tape {
        fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), crate::SimError> {
            let params = self.params.unwrap_or_else(Params::paper);
            self.ticks.push(StateMessage::of(sample, &params));
            Ok(())
        }
        fn event(&mut self, event: &SimEvent) -> Result<(), crate::SimError> {
            self.events.push(*event);
            Ok(())
        }
    }

    fn scenario(name: &str) -> crate::Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(name);
        crate::scenario::load(&path).unwrap()
    }

    #[test]
    fn stepping_reproduces_run_exactly() {
        for name in ["paper_dock_undock.toml", "gusty_dock.toml"] {
            let scenario = scenario(name);
            let params = Some(scenario.config.params);
            let mut whole = Tape {
                params,
                ..Tape::default()
            };
            let outcome = Simulation::new(scenario.config.clone())
                .unwrap()
                .run(&mut whole)
                .unwrap();
            let mut stepped = Tape {
                params,
                ..Tape::default()
            };
            let mut simulation = Simulation::new(scenario.config.clone()).unwrap();
            let mut periods = 0_i64;
            let stepped_outcome = loop {
                let before = simulation.time_nanos();
                // Sensing first (as a Python controller does) must not change the run.
                let frame = simulation.sense().unwrap();
                assert_eq!(frame.time_nanos, before);
                assert_eq!(
                    simulation.sense(),
                    Some(frame),
                    "sensing twice draws no noise"
                );
                periods += 1;
                if let Some(outcome) = simulation.step(Controller::Builtin, &mut stepped).unwrap() {
                    break outcome;
                }
                assert_eq!(simulation.time_nanos(), before + scenario.config.tick_nanos);
            };
            assert_eq!(outcome, stepped_outcome, "{name}");
            assert_eq!(whole.ticks, stepped.ticks, "{name}");
            assert_eq!(whole.events, stepped.events, "{name}");
            assert_eq!(periods as usize, whole.ticks.len());
            // A finished simulation reports the same outcome and records nothing more.
            let recorded = stepped.ticks.len();
            assert_eq!(
                simulation.step(Controller::Builtin, &mut stepped).unwrap(),
                Some(outcome)
            );
            assert_eq!(simulation.sense(), None);
            assert_eq!(stepped.ticks.len(), recorded);
        }
    }

    #[test]
    fn an_external_controller_drives_the_actuators() {
        let scenario = scenario("hover.toml");
        let mut simulation = Simulation::new(scenario.config.clone()).unwrap();
        let mut tape = Tape::default();
        let command = Input {
            thrust: 100.0,
            flap: 0.0,
        };
        simulation
            .step(Controller::External(command), &mut tape)
            .unwrap();
        let first = tape.ticks.first().unwrap();
        assert_eq!(first.thrust_cmd, 100.0);
        // Saturated to the box by the actuators.
        assert_eq!(
            f64::from(first.thrust),
            scenario.config.params.thrust_max as f32 as f64
        );
        simulation
            .step(Controller::External(command), &mut tape)
            .unwrap();
        let second = tape.ticks.get(1).unwrap();
        assert!(second.zdot > 0.0, "full thrust climbs");
    }
}
