//! The HIL-style loop (SPEC 7): plant -> sensors -> flight computer -> actuators -> plant, at a
//! fixed integration step with the controller ticked every `tick / step` steps.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use dfmav_control::{SensorFrame, Telemetry};
use dfmav_model::{Disturbance, Input, State};

mod events;

use events::{Mission, controller_events, external_telemetry};

use crate::config::SimConfig;
use crate::onboard::{CommandBox, Onboard};
use crate::plant::{Advance, MAX_EVENTS_PER_STEP, Plant, PlantEvent, PlantFailure};
use crate::record::{Outcome, Recorder, Signal, SimEvent, Termination, TickSample};
use crate::remote::{LinkEvent, LinkStats, RemoteComputer};
use crate::sensing::{Actuators, Sensors, Wind};

/// A progress callback: `(simulated ns so far, total ns)`.
pub type Progress = Box<dyn FnMut(i64, i64) + Send>;

/// Steps between two progress callbacks.
const PROGRESS_EVERY: i64 = 1 << 14;

/// A simulation ready to run.
pub struct Simulation {
    config: SimConfig,
    plant: Plant,
    computer: Onboard,
    sensors: Sensors,
    actuators: Actuators,
    wind: Wind,
    impact_count: u32,
    /// The goal so far, and the controller's phase.
    mission: Mission,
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
            config.truth,
            config.fidelity,
            config.rebound,
            config.zeno,
            config.initial,
        );
        // Independent, reproducible streams for sensors and wind.
        let sensors = Sensors::new(
            config.sensors,
            config.seed ^ 0x5E45_0005,
            config.truth.gravity,
        );
        let wind = Wind::new(config.wind.clone(), config.seed ^ 0x0057_14D0);
        let hover = Input {
            thrust: config.truth.hover_thrust(),
            flap: 0.0,
        };
        let actuators = Actuators::new(config.actuators, hover);
        let command = actuators.output();
        let mission = Mission::new(config.plan.goal, config.plan.start);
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
            mission,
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
    /// connected, `dfmav_hil::LinkClient::connect`): every tick and contact-sensor
    /// interrupt goes over it, and a link failure ends the run ([`Termination::Link`]).
    #[must_use]
    pub fn with_remote(mut self, remote: Box<dyn RemoteComputer>) -> Self {
        let limits = CommandBox::of(&self.config.nominal);
        self.computer = Onboard::Remote(remote, Box::default(), limits);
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
        let time_nanos = self.next_step * self.config.step_nanos;
        let measured = self.sensors.tick(time_nanos, &truth);
        let frame = SensorFrame {
            time_nanos,
            state: measured.state,
            contact: self.plant.in_contact(),
            impact_count: self.impact_count,
            imu: measured.imu,
            fix: measured.fix,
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
        let h = step as f64 * 1e-9;
        let time_nanos = k * step;
        // The last pass (`k == total_steps`) only observes: the final tick is logged and
        // summarised, and the run ends there.
        let last = k == self.total_steps;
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
        let tick = k % self.steps_per_tick == 0;
        if last && !tick {
            return self.complete(recorder).map(|outcome| self.ended(outcome));
        }
        let applied = if tick {
            let Some(applied) = self.tick(time_nanos, h, controller, disturbance, recorder)? else {
                return Ok(true);
            };
            applied
        } else {
            self.actuators.apply(&self.config.truth, self.command, h)
        };
        if last {
            return self.complete(recorder).map(|outcome| self.ended(outcome));
        }
        let Some(command) = self.integrate(t, end, applied, disturbance, controller, recorder)?
        else {
            return Ok(true);
        };
        let state = self.plant.state();
        self.finite &= state.is_finite() && command.thrust.is_finite() && command.flap.is_finite();
        if !state.is_finite() {
            return self
                .finish(end, Termination::Plant(PlantFailure::NonFinite), recorder)
                .map(|outcome| self.ended(outcome));
        }
        Ok(false)
    }

    /// The controller tick at `time_nanos`: the controller evaluates the sensed frame, the
    /// actuators apply its command over the step of `h` s, and the recorder sees the tick.
    /// Returns the applied input, or `None` when the run ended (a link failure). All inside
    /// one function, so that the sensed state and frame are not moved around.
    fn tick(
        &mut self,
        time_nanos: i64,
        h: f64,
        controller: Controller,
        disturbance: Disturbance<f64>,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<Input<f64>>, crate::SimError> {
        let t = time_nanos as f64 * 1e-9;
        let (truth, frame) = self.take_sensed();
        match controller {
            Controller::Builtin => {
                let evaluated = self.computer.evaluate(&frame, false);
                self.link_events(t, recorder)?;
                match evaluated {
                    Ok(command) => self.command = command,
                    Err(failure) => return self.end_with(t, Termination::Link(failure), recorder),
                }
                controller_events(&mut self.mission, t, self.computer.telemetry(), recorder)?;
            }
            Controller::External(command) => {
                self.command = command;
                self.external = external_telemetry(&frame, self.config.plan.start, command);
            }
        }
        let applied = self.actuators.apply(&self.config.truth, self.command, h);
        let (telemetry, estimate) = match controller {
            Controller::Builtin => (self.computer.telemetry(), self.computer.estimate()),
            Controller::External(_) => (&self.external, None),
        };
        let attitude = self.plant.attitude(truth.theta);
        recorder.tick(&TickSample {
            time_nanos,
            truth,
            measured: frame.state,
            imu: frame.imu,
            fix: frame.fix,
            in_contact: frame.contact,
            impact_count: frame.impact_count,
            applied,
            contact_point_x: attitude.contact_point_x(&truth),
            lateral_force: attitude.lateral_force(applied),
            normal_force: self.plant.normal_force(applied, disturbance),
            telemetry,
            estimate,
        })?;
        Ok(Some(applied))
    }

    /// The plant from `t` to `end`, segment by segment with the input held: at a release
    /// inside the step, the built-in controller evaluates there (the contact-sensor interrupt)
    /// and its command drives the rest of the step. Returns the command held at the end, or
    /// `None` when the run ended.
    fn integrate(
        &mut self,
        t: f64,
        end: f64,
        applied: Input<f64>,
        disturbance: Disturbance<f64>,
        controller: Controller,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<Input<f64>>, crate::SimError> {
        let mut applied = applied;
        let mut command = self.command;
        let mut segment_start = t;
        for _ in 0..=MAX_EVENTS_PER_STEP {
            self.input_box_ok &= applied.is_inside_box(&self.config.truth);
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
                Advance::Reached => return Ok(Some(command)),
                Advance::Released(at) => {
                    if let Controller::Builtin = controller {
                        let Some(evaluated) = self.release_interrupt(at, recorder)? else {
                            return Ok(None);
                        };
                        command = evaluated;
                    }
                    // The new command drives the rest of the step (through the lag and rate
                    // limit, if any, from where the actuators are).
                    applied = self.actuators.apply(&self.config.truth, command, end - at);
                    segment_start = at;
                }
                Advance::Failed(at, failure) => {
                    return self.end_with(at, Termination::Plant(failure), recorder);
                }
            }
        }
        self.end_with(end, Termination::Plant(PlantFailure::Zeno), recorder)
    }

    /// The contact-sensor interrupt: the controller evaluates at the release at `at`. Returns
    /// its command, or `None` when the run ended (a link failure).
    fn release_interrupt(
        &mut self,
        at: f64,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<Input<f64>>, crate::SimError> {
        let truth = self.plant.state();
        let time_nanos = (at * 1e9).round() as i64;
        let measured = self.sensors.interrupt(time_nanos, &truth);
        let frame = SensorFrame {
            time_nanos,
            state: measured.state,
            contact: false,
            impact_count: self.impact_count,
            imu: measured.imu,
            fix: measured.fix,
        };
        let evaluated = self.computer.evaluate(&frame, true);
        self.link_events(at, recorder)?;
        let command = match evaluated {
            Ok(command) => command,
            Err(failure) => return self.end_with(at, Termination::Link(failure), recorder),
        };
        self.command = command;
        controller_events(&mut self.mission, at, self.computer.telemetry(), recorder)?;
        Ok(Some(command))
    }

    /// Ends the run at `t` for `termination`, for the helpers of a step that return `None` when
    /// it ended.
    fn end_with<V>(
        &mut self,
        t: f64,
        termination: Termination,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<V>, crate::SimError> {
        let outcome = self.finish(t, termination, recorder)?;
        self.ended(outcome);
        Ok(None)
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
        let verdict = self.mission.verdict();
        self.finish(end, verdict, recorder)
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
        // A summary of link events closing left pending.
        self.link_events(t, recorder)?;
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
}
