//! The HIL-style loop (SPEC 7): plant -> sensors -> flight computer -> actuators -> plant, at a
//! fixed integration step with the controller ticked every `tick / step` steps.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use dfmav_control::{Mode, SensorFrame, Telemetry};
use dfmav_model::{Input, State};

use crate::config::SimConfig;
use crate::onboard::{CommandBox, Onboard};
use crate::plant::{Advance, MAX_EVENTS_PER_STEP, Plant, PlantEvent, PlantFailure};
use crate::record::{Outcome, Recorder, Signal, SimEvent, Termination, TickSample};
use crate::remote::{LinkEvent, LinkStats, RemoteComputer};
use crate::sensing::{Actuators, Sensors, Wind};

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
    /// connected, `dfmav_hil::LinkClient::connect`): every tick and contact-sensor
    /// interrupt goes over it, and a link failure ends the run ([`Termination::Link`]).
    #[must_use]
    pub fn with_remote(mut self, remote: Box<dyn RemoteComputer>) -> Self {
        let limits = CommandBox::of(&self.config.params);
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
