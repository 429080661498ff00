//! The flight computer: one owned state, one `tick(sensors) -> command` entry point at a fixed
//! period, and an off-grid evaluation for the contact-sensor interrupt (SPEC 7).

use core::fmt;

use dfmav_model::{
    ActuatorArms, Attitude, ContactShape, ContactState, Input, IntervalError, Intervals,
    ParamError, Params, Pitch, Real, State, TimeLawSample, Vehicle, contact_reference,
    free_flight_reference,
};

use crate::{
    ContactGains, Ekf, EstimateStatus, Estimator, EstimatorConfig, EstimatorTelemetry, FaultFlags,
    FaultKind, FreeFlightGains, LatencyPredictor, MAX_LATENCY_TICKS, PhaseId, Plan, PlanError,
    Shape, Supervisor, contact_control, free_flight_control,
    supervisor::{Events, MAX_TRANSITIONS_PER_TICK},
};

/// The actuator command `(u_M, u_F)`, always finite and inside the input box.
pub type ActuatorCommand<T> = Input<T>;

/// What the sensors give the flight computer at one evaluation (SPEC 7).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorFrame<T> {
    /// The controller's clock, ns. Ticks are expected at `first + k * period`.
    pub time_nanos: i64,
    /// The measured free-flight state `(x, xdot, z, zdot, theta, thetadot)`.
    pub state: State<T>,
    /// The contact sensor at `P_V1`: in contact now.
    pub contact: bool,
    /// The latched impact counter: impacts since power-up, wrapping. The flight computer
    /// differences it, so a rebound that starts and ends between two ticks is still seen.
    pub impact_count: u32,
    /// The inertial sample of the period that ends at this evaluation, from an IMU at the
    /// centre of mass (`[sensors] kind = "imu"`); `None` from a full-state sensor.
    pub imu: Option<ImuSample<T>>,
    /// A position fix that arrived at this evaluation (motion capture or vision), taken at
    /// [`PositionFix::taken_nanos`]; `None` when none arrived.
    pub fix: Option<PositionFix<T>>,
}

/// One IMU sample: the averages over the period since the previous tick of the pitch rate and
/// of the specific force in the body frame (what an IMU's integrated delta-angle and
/// delta-velocity outputs give, divided by the period).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuSample<T> {
    /// The gyro: pitch rate, rad/s.
    pub gyro: T,
    /// The accelerometer along the body's `x` axis `(cos theta, -sin theta)`, m/s^2.
    pub accel_x: T,
    /// The accelerometer along the body's thrust axis `(sin theta, cos theta)`, m/s^2 (`g` in a
    /// level hover).
    pub accel_z: T,
}

/// A position fix `(x, z, theta)`, taken at `taken_nanos` on the controller's clock and
/// delivered later.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PositionFix<T> {
    /// When the fix was taken, ns.
    pub taken_nanos: i64,
    /// `x`, m.
    pub x: T,
    /// `z`, m.
    pub z: T,
    /// `theta`, rad.
    pub theta: T,
}

/// The flight mode, chosen by the contact sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Free flight.
    #[default]
    FreeFlight,
    /// Vertical interaction: `P_V1` on the wall.
    Contact,
}

impl Mode {
    /// `"FF"` or `"VI"`, the paper's names.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::FreeFlight => "FF",
            Self::Contact => "VI",
        }
    }
}

/// Plausibility limits of the measured state; anything outside is an invalid measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasurementLimits<T> {
    /// Largest `|x|`, `|z|`, m. Default 1000.
    pub position: T,
    /// Largest `|xdot|`, `|zdot|`, m/s. Default 50.
    pub speed: T,
    /// Largest `|theta|`, rad. Default pi/2 (the FF law needs `cos(theta) > 0`).
    pub pitch: T,
    /// Largest `|thetadot|`, rad/s. Default 50.
    pub pitch_rate: T,
}

real_fields!(MeasurementLimits {
    position,
    speed,
    pitch,
    pitch_rate,
});

impl<T: Real> Default for MeasurementLimits<T> {
    fn default() -> Self {
        Self {
            position: T::lit(1000.0),
            speed: T::lit(50.0),
            pitch: T::HALF * T::PI,
            pitch_rate: T::lit(50.0),
        }
    }
}

impl<T: Real> MeasurementLimits<T> {
    /// `true` when the state is finite and inside the limits.
    #[must_use]
    pub fn accepts(&self, state: &State<T>) -> bool {
        // Comparisons with NaN are false, so non-finite values fail here too.
        state.x.abs() <= self.position
            && state.z.abs() <= self.position
            && state.xdot.abs() <= self.speed
            && state.zdot.abs() <= self.speed
            && state.theta.abs() < self.pitch
            && state.thetadot.abs() <= self.pitch_rate
    }
}

/// Everything the flight computer is built from.
///
/// `repr(C)`, the plan last: a flight computer holds its configuration, and the parts every
/// tick reads (the gains, the limits) then stay near the start of the computer, within the
/// M4F's load offsets.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct Config<T, const N: usize> {
    /// The vehicle, wall and impact parameters the controller assumes: the nominal set (SPEC
    /// 13). The plant's true values are never part of a flight computer's configuration.
    pub params: Params<T>,
    /// Where the controller is told the true wall, compliance and mass may lie, around
    /// [`params`](Self::params); the designs made from the model hold over them.
    pub intervals: Intervals<T>,
    /// FF controller gains.
    pub free_flight: FreeFlightGains<T>,
    /// VI controller gains.
    pub contact: ContactGains<T>,
    /// The tick period, ns, > 0.
    pub period_nanos: i64,
    /// Plausibility limits of measurements.
    pub limits: MeasurementLimits<T>,
    /// How many ticks old the measured state is (a full-state sensor's latency, which the
    /// computer compensates by prediction: [`LatencyPredictor`]); 0 to
    /// [`MAX_LATENCY_TICKS`]. 0: the measurement is current and used as it is.
    pub latency_ticks: u32,
    /// The state estimator of an IMU with position fixes (`[sensors] kind = "imu"`): the
    /// frames' `imu` and `fix` are fused by an [`Ekf`] and its estimate replaces the frames'
    /// `state` (and the latency compensation). `None`: the frames carry the state.
    pub estimator: Option<EstimatorConfig<T>>,
    /// The plan.
    pub plan: Plan<T, N>,
}

/// Why a [`Config`] was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A vehicle parameter.
    Params(ParamError),
    /// An interval of the controller's uncertainty.
    Intervals(IntervalError),
    /// The plan.
    Plan(PlanError),
    /// A gain (named) is not finite and positive.
    Gain(&'static str),
    /// The tick period is not positive.
    Period,
    /// A measurement limit is not finite and positive.
    Limits,
    /// The latency to compensate exceeds [`MAX_LATENCY_TICKS`].
    Latency(u32),
    /// A setting of the estimator (named) is out of its domain.
    Estimator(&'static str),
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Params(e) => write!(f, "vehicle parameters: {e}"),
            Self::Intervals(e) => write!(f, "uncertainty: {e}"),
            Self::Plan(e) => write!(f, "plan: {e}"),
            Self::Gain(which) => write!(f, "{which} gains must be finite and positive"),
            Self::Period => f.write_str("the tick period must be positive"),
            Self::Limits => f.write_str("measurement limits must be finite and positive"),
            Self::Latency(ticks) => write!(
                f,
                "a latency of {ticks} ticks exceeds the {MAX_LATENCY_TICKS} the flight computer \
                 compensates"
            ),
            Self::Estimator(which) => write!(f, "estimator setting `{which}` is out of its domain"),
        }
    }
}

/// What happened in the last evaluation, for whoever embeds the controller to log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Telemetry<T> {
    /// The evaluation's time, ns.
    pub time_nanos: i64,
    /// Periodic ticks so far.
    pub ticks: u64,
    /// `true` for an off-grid evaluation at a contact-sensor edge.
    pub interrupt: bool,
    /// The mode the contact sensor selected.
    pub mode: Mode,
    /// The current phase.
    pub phase: PhaseId,
    /// When the phase started, ns.
    pub phase_entered_nanos: i64,
    /// The time law `q` at this evaluation.
    pub law: TimeLawSample<T>,
    /// The state reference `xi*` in free-flight coordinates (a VI reference is mapped through
    /// the nominal wall position).
    pub reference: State<T>,
    /// The VI reference `(theta*, theta*', beta*, beta*')` (zero in FF).
    pub contact_reference: ContactState<T>,
    /// The input reference `u*`.
    pub reference_input: Input<T>,
    /// FF tracking errors `xi - xi*` (zero in VI).
    pub error: State<T>,
    /// VI tracking errors (zero in FF).
    pub contact_error: ContactState<T>,
    /// The command sent.
    pub command: Input<T>,
    /// `F_X` of the command at the measured pitch, N.
    pub lateral_force: T,
    /// `true` when the safe fallback command was sent.
    pub safe_command: bool,
    /// Every fault raised so far.
    pub faults: FaultFlags,
    /// The fault raised in this evaluation, if any.
    pub new_fault: Option<FaultKind>,
    /// Impacts counted in this evaluation.
    pub impacts: u32,
    /// A rebound was detected.
    pub rebound: bool,
    /// Phase changes in this evaluation.
    pub transitions: u8,
    /// The phases entered in this evaluation, in order (the first `transitions`).
    pub entered: [PhaseId; MAX_TRANSITIONS_PER_TICK],
}

/// The flight computer: supervisor, controllers and their state, with a fixed tick period.
///
/// # Example
/// ```
/// use dfmav_control::{Config, FlightComputer, PAPER_PLAN_F32, SensorFrame};
/// use dfmav_model::State;
/// let config = Config::standard(PAPER_PLAN_F32, 1_000_000);
/// let mut computer = FlightComputer::new(&config).unwrap();
/// let frame = SensorFrame {
///     time_nanos: 0,
///     state: State { x: 0.1, z: 2.8, ..State::default() },
///     contact: false,
///     impact_count: 0,
///     ..SensorFrame::default()
/// };
/// let command = computer.tick(&frame);
/// assert!(command.thrust > 14.0 && command.thrust.is_finite());
/// ```
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct FlightComputer<T, const N: usize, E = Ekf<T>> {
    /// The vehicle parameters the laws use: the configuration's, with the wall the estimator
    /// found.
    params: Params<T>,
    /// The constant row of `G(theta)`, evaluated once.
    arms: ActuatorArms<T>,
    /// The configuration it flies, as given (the only copy of the plan on a board: a
    /// `dfmav_link::Server` stages an upload in it, [`FlightComputer::config_mut`]).
    config: Config<T, N>,
    supervisor: Supervisor<T, N>,
    next_tick_nanos: Option<i64>,
    last_time_nanos: Option<i64>,
    ticks: u64,
    /// The fault of the last evaluation whose laws could not be evaluated.
    laws_failed: Option<FaultKind>,
    telemetry: Telemetry<T>,
    /// The measurement's latency compensation (nothing to do at 0). Last, and the struct
    /// `repr(C)`: its periods would otherwise push the fields every tick touches past the reach
    /// of the M4F's float load and store offsets (1 226 FF instructions per tick instead of
    /// 1 157, measured with `scripts/firmware-bench.sh`).
    predictor: LatencyPredictor<T>,
    /// The state estimator, when the frames carry an IMU and fixes instead of the state.
    estimator: Option<E>,
    /// What it gave at the last evaluation.
    estimate: EstimateReport<T>,
}

/// The state the laws used at the last evaluation and where it came from, for the log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimateReport<T> {
    /// The state the supervisor and the laws used: the measurement, its prediction across
    /// the sensor's latency, or the estimator's estimate.
    pub state: State<T>,
    /// The estimator's status (`Valid` without an estimator whenever the measurement is).
    pub status: EstimateStatus,
    /// The wall position the computer used, m (the nominal one until an estimator found it).
    pub wall: T,
    /// The estimator's internals (zero without one).
    pub estimator: EstimatorTelemetry<T>,
}

impl<T: Real, const N: usize> Config<T, N> {
    /// The paper controller's nominal parameters ([`Params::paper_nominal`]) and the default
    /// intervals around them, the standard gains and limits, and the given plan and period.
    #[must_use]
    pub fn standard(plan: Plan<T, N>, period_nanos: i64) -> Self {
        let params = Params::paper_nominal();
        Self {
            params,
            intervals: Intervals::around(&params),
            free_flight: FreeFlightGains::standard(),
            contact: ContactGains::standard(),
            plan,
            period_nanos,
            limits: MeasurementLimits::default(),
            latency_ticks: 0,
            estimator: None,
        }
    }

    /// Checks every part of the configuration.
    ///
    /// # Errors
    /// The first problem found.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params.validate().map_err(ConfigError::Params)?;
        self.intervals
            .validate(&self.params)
            .map_err(ConfigError::Intervals)?;
        self.plan.validate().map_err(ConfigError::Plan)?;
        if !self.free_flight.is_valid() {
            return Err(ConfigError::Gain("free-flight"));
        }
        if !self.contact.is_valid() {
            return Err(ConfigError::Gain("contact"));
        }
        if self.period_nanos <= 0 {
            return Err(ConfigError::Period);
        }
        let ok = self
            .limits
            .to_array()
            .into_iter()
            .all(|v| v.is_finite() && v > T::ZERO);
        if !ok {
            return Err(ConfigError::Limits);
        }
        if self.latency_ticks > MAX_LATENCY_TICKS {
            return Err(ConfigError::Latency(self.latency_ticks));
        }
        if let Some(estimator) = &self.estimator {
            estimator.validate().map_err(ConfigError::Estimator)?;
        }
        Ok(())
    }
}

/// The result of evaluating the laws for one frame.
struct Evaluation<T> {
    /// The time law's sample the laws used (the current phase's, at the evaluation's time).
    law: TimeLawSample<T>,
    command: Input<T>,
    reference: State<T>,
    contact_reference: ContactState<T>,
    reference_input: Input<T>,
    error: State<T>,
    contact_error: ContactState<T>,
}

impl<T: Real, const N: usize> FlightComputer<T, N> {
    /// Builds a flight computer, with the [`Ekf`] when the configuration has an estimator.
    ///
    /// The configuration is borrowed, so that a caller on a small stack does not copy it (a
    /// `Config<f32, 12>` is about a kilobyte) on the way in.
    ///
    /// # Errors
    /// The configuration's first problem ([`Config::validate`]).
    pub fn new(config: &Config<T, N>) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self::unvalidated(config))
    }

    /// [`FlightComputer::new`] without the validation, and so without a `Result` around the
    /// computer (a board's flight computer is kilobytes, which a `Result` and the moves out of
    /// it would put on the stack again). For a caller that validated `config` itself, or that
    /// flies no computer before its configuration validates (`dfmav_link::Server::boot`
    /// refuses every session until it does): the evaluations of a computer of an invalid
    /// configuration stay bounded and clamped, but mean nothing.
    #[must_use]
    pub fn unvalidated(config: &Config<T, N>) -> Self {
        Self::build(
            config,
            config
                .estimator
                .map(|settings| Ekf::new(settings, config.period_nanos)),
        )
    }

    /// The computer of `config`, built again in place (as [`FlightComputer::new`] builds it,
    /// without a second computer on the stack); unchanged if `config` is refused.
    ///
    /// # Errors
    /// The configuration's first problem ([`Config::validate`]).
    pub fn rebuild(&mut self, config: &Config<T, N>) -> Result<(), ConfigError> {
        config.validate()?;
        self.config = *config;
        self.restart();
        Ok(())
    }

    /// The configuration, to change in place (a board stages an upload or a parameter in it,
    /// with no second configuration, kilobytes, beside the computer's). Then
    /// [`FlightComputer::reconfigure`] validates it and builds the computer of it. Until then
    /// the computer is neither the old one nor the new: its laws and supervisor read the
    /// changed plan, gains and limits, its parameters, estimator and predictor are the old
    /// ones, and its evaluations, bounded and clamped, mean nothing. Do not fly it (the
    /// link's server opens no session on a configuration that has not validated).
    pub fn config_mut(&mut self) -> &mut Config<T, N> {
        &mut self.config
    }

    /// The computer of its configuration (changed by [`FlightComputer::config_mut`], or not:
    /// then the computer afresh), built again in place. Unchanged if the configuration is
    /// refused.
    ///
    /// # Errors
    /// The configuration's first problem ([`Config::validate`]).
    pub fn reconfigure(&mut self) -> Result<(), ConfigError> {
        self.config.validate()?;
        self.restart();
        Ok(())
    }

    /// Every part but the configuration made again from it, in place, as `build` makes them:
    /// `*self = Self::build(..)` would put a whole computer (kilobytes: the plan, the
    /// estimator's buffers) on the stack first. A test checks that both give the same computer.
    fn restart(&mut self) {
        let config = &self.config;
        self.params = config.params;
        self.arms = ActuatorArms::new(&config.params);
        self.supervisor.reset_from(
            &config.plan,
            &config.params,
            config.intervals.wall_position.upper,
        );
        self.next_tick_nanos = None;
        self.last_time_nanos = None;
        self.ticks = 0;
        self.laws_failed = None;
        self.telemetry = Telemetry::default();
        self.predictor = LatencyPredictor::new(config.latency_ticks);
        match (&mut self.estimator, config.estimator) {
            (Some(ekf), Some(settings)) => ekf.reset(settings, config.period_nanos),
            (estimator, settings) => {
                *estimator = settings.map(|settings| Ekf::new(settings, config.period_nanos));
            }
        }
        self.estimate = EstimateReport {
            wall: config.params.wall_position,
            ..EstimateReport::default()
        };
    }
}

impl<T: Real, const N: usize, E: Estimator<T>> FlightComputer<T, N, E> {
    /// Builds a flight computer around an estimator of one's own (`None`: the frames carry
    /// the state). The configuration's own estimator settings are replaced by the
    /// estimator's ([`Estimator::settings`]).
    ///
    /// # Errors
    /// The configuration's first problem ([`Config::validate`]).
    pub fn with_estimator(
        config: &Config<T, N>,
        estimator: Option<E>,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        let mut computer = Self::build(config, estimator);
        computer.config.estimator = computer.estimator.as_ref().and_then(Estimator::settings);
        Ok(computer)
    }

    /// The computer of `config` (validated or not: the caller's).
    fn build(config: &Config<T, N>, estimator: Option<E>) -> Self {
        let reach =
            crate::supervisor::wall_reach(&config.params, config.intervals.wall_position.upper);
        Self {
            params: config.params,
            arms: ActuatorArms::new(&config.params),
            config: *config,
            supervisor: Supervisor::from_plan(&config.plan, Some(reach)),
            next_tick_nanos: None,
            last_time_nanos: None,
            ticks: 0,
            laws_failed: None,
            telemetry: Telemetry::default(),
            predictor: LatencyPredictor::new(config.latency_ticks),
            estimator,
            estimate: EstimateReport {
                wall: config.params.wall_position,
                ..EstimateReport::default()
            },
        }
    }

    /// The configuration it flies (with the estimator's settings, an estimator of one's own
    /// reporting them: [`Estimator::settings`]).
    #[must_use]
    pub fn config(&self) -> &Config<T, N> {
        &self.config
    }

    /// Its configuration written into `out` (in place: a configuration is kilobytes):
    /// [`FlightComputer::config`].
    pub fn write_config(&self, out: &mut Config<T, N>) {
        *out = self.config;
    }

    /// The tick period, ns.
    #[must_use]
    pub fn period_nanos(&self) -> i64 {
        self.config.period_nanos
    }

    /// The vehicle parameters the computer was built with.
    #[must_use]
    pub fn params(&self) -> &Params<T> {
        &self.params
    }

    /// The intervals it was given.
    #[must_use]
    pub fn intervals(&self) -> &Intervals<T> {
        &self.config.intervals
    }

    /// The supervisor (phase, faults, plan).
    #[must_use]
    pub fn supervisor(&self) -> &Supervisor<T, N> {
        &self.supervisor
    }

    /// The state the last evaluation used, and the estimator's report.
    #[must_use]
    pub fn estimate(&self) -> &EstimateReport<T> {
        &self.estimate
    }

    /// The computer estimates its state (it has an estimator).
    #[must_use]
    pub fn estimates(&self) -> bool {
        self.estimator.is_some()
    }

    /// What happened in the last evaluation.
    #[must_use]
    pub fn telemetry(&self) -> &Telemetry<T> {
        &self.telemetry
    }

    /// The periodic evaluation. Call it at `first + k * period`; a tick off that grid still
    /// runs but latches [`FaultKind::Timing`].
    pub fn tick(&mut self, sensors: &SensorFrame<T>) -> ActuatorCommand<T> {
        if let Some(expected) = self.next_tick_nanos {
            if sensors.time_nanos != expected {
                self.supervisor.flag(FaultKind::Timing);
            }
        }
        self.next_tick_nanos = Some(sensors.time_nanos.saturating_add(self.config.period_nanos));
        self.ticks = self.ticks.saturating_add(1);
        self.evaluate(sensors, false)
    }

    /// An extra evaluation off the tick grid, at a contact-sensor edge (SPEC 7). It uses the
    /// same laws and supervisor but leaves the periodic schedule untouched.
    pub fn interrupt(&mut self, sensors: &SensorFrame<T>) -> ActuatorCommand<T> {
        self.evaluate(sensors, true)
    }

    /// The command when nothing better can be computed: hover thrust, flap neutral.
    #[must_use]
    pub fn safe_command(&self) -> ActuatorCommand<T> {
        Input {
            thrust: self.params.hover_thrust(),
            flap: T::ZERO,
        }
        .clamped(&self.params)
    }

    fn evaluate(&mut self, sensors: &SensorFrame<T>, interrupt: bool) -> ActuatorCommand<T> {
        let now = sensors.time_nanos;
        if self.last_time_nanos.is_some_and(|last| now < last) {
            self.supervisor.flag(FaultKind::Timing);
        }
        self.last_time_nanos = Some(now);
        let (observed, mut events) = match self.observe(sensors, interrupt) {
            // No estimate yet: the supervisor starts at the first one.
            Observed::Waiting => (None, Events::default()),
            Observed::Diverged => (
                None,
                self.supervisor.lost_state(
                    &self.config.plan,
                    FaultKind::EstimatorDiverged,
                    sensors.contact,
                ),
            ),
            Observed::State(state) => {
                let events = self.supervisor.step(
                    &self.config.plan,
                    &self.params,
                    now,
                    state.as_ref(),
                    sensors.contact,
                    sensors.impact_count,
                );
                (state, events)
            }
        };
        let valid = observed.is_some();
        let measured = &observed.unwrap_or(sensors.state);
        let mode = if sensors.contact {
            Mode::Contact
        } else {
            Mode::FreeFlight
        };
        let mut evaluation = None;
        // The vehicle at the measured pitch, for the laws and the telemetry's `F_X`.
        let attitude = Vehicle::with_arms(&self.params, self.arms)
            .at(measured.theta)
            .with_pitch(Pitch::at(measured.theta));
        if valid {
            // At most two attempts: the phase's law, then (after a fault) the safe phase's.
            for _ in 0..2 {
                match self.laws(measured, &attitude, mode, now) {
                    Ok(found) => {
                        evaluation = Some(found);
                        self.laws_failed = None;
                        break;
                    }
                    Err(kind) if self.laws_failed == Some(kind) => {
                        // Still failing for the same reason: keep the safe command without
                        // re-entering the safe phase at every tick.
                        break;
                    }
                    Err(kind) => {
                        self.laws_failed = Some(kind);
                        let fault_events = self.supervisor.fault(
                            &self.config.plan,
                            kind,
                            &self.params,
                            now,
                            measured,
                            sensors.contact,
                        );
                        merge(&mut events, fault_events);
                    }
                }
            }
        }
        let safe = evaluation.is_none();
        let evaluation = evaluation.unwrap_or_else(|| self.safe_evaluation(now));
        self.supervisor
            .observe(now, &evaluation.law, sensors.contact);
        let command = if evaluation.command.is_inside_box(&self.params)
            && evaluation.command.thrust.is_finite()
            && evaluation.command.flap.is_finite()
        {
            evaluation.command
        } else {
            self.safe_command()
        };
        if self.predictor.latency() > 0 && self.estimator.is_none() {
            // What the prediction of later evaluations crosses: the switches and the command.
            if interrupt {
                self.predictor
                    .record_interrupt(now, sensors.contact, command);
            } else {
                self.predictor
                    .record_tick(now, sensors.contact, sensors.impact_count, command);
            }
        }
        let lateral = if valid {
            attitude.lateral_force(command)
        } else {
            T::ZERO
        };
        self.telemetry = Telemetry {
            time_nanos: now,
            ticks: self.ticks,
            interrupt,
            mode,
            phase: self.supervisor.phase(),
            phase_entered_nanos: self.supervisor.entered_nanos(),
            law: evaluation.law,
            reference: evaluation.reference,
            contact_reference: evaluation.contact_reference,
            reference_input: evaluation.reference_input,
            error: evaluation.error,
            contact_error: evaluation.contact_error,
            command,
            lateral_force: lateral,
            safe_command: safe,
            faults: self.supervisor.faults(),
            new_fault: events.fault,
            impacts: events.impacts,
            rebound: events.rebound,
            transitions: events.transitions,
            entered: events.entered,
        };
        command
    }

    /// The state this evaluation acts on: the estimator's (with the wall it found), or the
    /// measurement's (predicted across the sensor's latency when that is plausible too).
    fn observe(&mut self, sensors: &SensorFrame<T>, interrupt: bool) -> Observed<T> {
        if let Some(estimator) = self.estimator.as_mut() {
            let estimate = estimator.estimate(&self.params, sensors, interrupt);
            if let Some(wall) = estimate.wall {
                if wall.is_finite() {
                    self.params.wall_position = wall;
                }
            }
            self.estimate = EstimateReport {
                state: estimate.state,
                status: estimate.status,
                wall: self.params.wall_position,
                estimator: estimator.telemetry(),
            };
            return match estimate.status {
                EstimateStatus::Initialising => Observed::Waiting,
                EstimateStatus::Diverged => Observed::Diverged,
                EstimateStatus::Valid => Observed::State(
                    self.config
                        .limits
                        .accepts(&estimate.state)
                        .then_some(estimate.state),
                ),
            };
        }
        let valid = self.config.limits.accepts(&sensors.state);
        let mut state = sensors.state;
        if valid && self.predictor.latency() > 0 {
            let predicted = self.predictor.predict(
                &self.params,
                &sensors.state,
                sensors.time_nanos,
                sensors.contact,
                sensors.impact_count,
                interrupt,
            );
            if self.config.limits.accepts(&predicted) {
                state = predicted;
            }
        }
        self.estimate.state = state;
        self.estimate.status = if valid {
            EstimateStatus::Valid
        } else {
            EstimateStatus::Initialising
        };
        Observed::State(valid.then_some(state))
    }

    /// What the tick reports when no law could be evaluated: the safe command, no reference.
    fn safe_evaluation(&self, now: i64) -> Evaluation<T> {
        Evaluation {
            law: self.supervisor.sample(now),
            command: self.safe_command(),
            reference: State::default(),
            contact_reference: ContactState::default(),
            reference_input: Input::default(),
            error: State::default(),
            contact_error: ContactState::default(),
        }
    }

    /// Reference and control law for the current phase and mode. When the phase's shape does
    /// not match the mode (a chain of transitions longer than the per-tick bound), the vehicle
    /// holds where it is in the mode it is in.
    fn laws(
        &self,
        state: &State<T>,
        attitude: &Attitude<'_, T>,
        mode: Mode,
        now: i64,
    ) -> Result<Evaluation<T>, FaultKind> {
        let params = &self.params;
        let law = self.supervisor.sample(now);
        let constant = self.supervisor.constant();
        match (mode, self.supervisor.shape()) {
            (Mode::FreeFlight, shape) => {
                let (x, z) = match shape {
                    Shape::Lateral { .. } => (law, TimeLawSample::constant(constant)),
                    _ => (
                        TimeLawSample::constant(state.x),
                        TimeLawSample::constant(state.z),
                    ),
                };
                let reference = free_flight_reference(params, &x, &z).ok_or(FaultKind::Singular)?;
                let output =
                    free_flight_control(attitude, &self.config.free_flight, &reference, state);
                Ok(Evaluation {
                    law,
                    command: output.command,
                    reference: reference.state,
                    contact_reference: ContactState::default(),
                    reference_input: reference.input,
                    error: output.error,
                    contact_error: ContactState::default(),
                })
            }
            (Mode::Contact, shape) => {
                let measured = attitude.to_contact(state);
                if !self.config.contact.pitch_allowed(params, measured.theta) {
                    return Err(FaultKind::GeometryLimit);
                }
                let (contact_shape, target) = match shape {
                    Shape::Slide { .. } => (ContactShape::Slide { pitch: constant }, law),
                    Shape::Rotate { .. } => (ContactShape::Rotate { height: constant }, law),
                    Shape::Lateral { .. } => (
                        ContactShape::Slide {
                            pitch: measured.theta,
                        },
                        TimeLawSample::constant(measured.beta),
                    ),
                };
                let vehicle = Vehicle::with_arms(params, self.arms);
                let reference = contact_reference(&vehicle, contact_shape, &target)
                    .ok_or(FaultKind::Singular)?;
                let output = contact_control(attitude, &self.config.contact, &reference, &measured)
                    .ok_or(FaultKind::Singular)?;
                Ok(Evaluation {
                    law,
                    command: output.command,
                    reference: reference
                        .attitude(params)
                        .to_free_flight(&reference.state, params.wall_position),
                    contact_reference: reference.state,
                    reference_input: reference.input,
                    error: State::default(),
                    contact_error: output.error,
                })
            }
        }
    }
}

/// The state an evaluation acts on.
enum Observed<T> {
    /// The estimator has no estimate yet: hold the safe command, the supervisor not started.
    Waiting,
    /// The estimator diverged at this evaluation.
    Diverged,
    /// The state, if it is a usable one (`None`: an invalid measurement).
    State(Option<State<T>>),
}

fn merge(events: &mut Events, more: Events) {
    for phase in more.entered() {
        events.record(phase);
    }
    if more.fault.is_some() {
        events.fault = more.fault;
    }
}
