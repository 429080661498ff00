//! Each table checks and converts itself into what the simulator and the controller take.

use dfmav_control::{
    ContactGains, EstimatorConfig, FreeFlightGains, FreeFlightRecipe, MAX_FIX_LATENCY_TICKS,
    MAX_LATENCY_TICKS, MeasurementLimits,
};
use dfmav_model::{Interval, Intervals, PARAM_NAMES, ParamErrorKind, Params, STATE_NAMES, State};

use super::check::Checker;
use super::ranges::MAX_STEPS;
use super::spec::{
    ContactSpec, EstimatorSpec, FreeFlightSpec, ImpactSpec, InitialSpec, LimitsSpec, RunSpec,
    UncertaintySpec,
};
use crate::error::ScenarioError;
use dfmav_log::LogSettings;
use dfmav_sim::plant::ZenoSettings;
use dfmav_sim::sensing::{
    ActuatorSettings, PerState, SensorKind, SensorSettings, WindSettings, fix_schedule,
};

/// The timing of a run, in nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// Integration step.
    pub step_nanos: i64,
    /// Controller period.
    pub tick_nanos: i64,
    /// Run length.
    pub duration_nanos: i64,
}

impl RunSpec {
    pub(crate) fn convert(&self, c: &Checker<'_>) -> Result<(Timing, LogSettings), ScenarioError> {
        let step_nanos = c.nanos("run.step", self.step)?;
        let tick_nanos = c.nanos("run.tick", self.tick)?;
        let duration_nanos = c.nanos("run.duration", self.duration)?;
        let whole = |v: f64, n: i64| (v * 1e9 - n as f64).abs() < 1e-3;
        if !whole(self.step, step_nanos) {
            return Err(c.error("run.step", "expected a whole number of nanoseconds"));
        }
        if !whole(self.tick, tick_nanos) || tick_nanos % step_nanos != 0 {
            return Err(c.blame(
                &["run.tick", "run.step"],
                format!(
                    "the controller tick must be a whole multiple of the step `run.step` = {} s, found {} s",
                    self.step, self.tick
                ),
            ));
        }
        let steps = self.duration / self.step;
        if steps > MAX_STEPS {
            return Err(c.blame(
                &["run.duration", "run.step"],
                format!(
                    "{} s at a step of {} s is {steps:.3e} integration steps, more than the {MAX_STEPS:e} one run may take (about 30 s of wall time): shorten the run or lengthen the step",
                    self.duration, self.step
                ),
            ));
        }
        for (key, value) in [
            ("run.log_every", self.log_every),
            ("run.view_every", self.view_every),
            ("run.status_every", self.status_every),
            ("run.scene_every", self.scene_every),
        ] {
            c.count(key, u64::from(value))?;
        }
        Ok((
            Timing {
                step_nanos,
                tick_nanos,
                duration_nanos,
            },
            LogSettings {
                every: self.log_every,
                view_every: self.view_every,
                status_every: self.status_every,
                scene_every: self.scene_every,
                compression: self.log_compression,
                estimate: false,
            },
        ))
    }
}

/// The fields of a parameter set, by name.
fn fields(p: &Params<f64>) -> impl Iterator<Item = (&'static str, f64)> {
    PARAM_NAMES.into_iter().zip(p.to_array())
}

/// What each derived parameter is computed from (most specific first).
const DERIVED: [(&str, &[&str]); 3] = [
    ("thrust_max", &["mass", "gravity"]),
    (
        "flap_torque_gain",
        &[
            "flap_lift_gain",
            "arm_length",
            "arm_angle",
            "flap_arm_length",
            "flap_arm_angle",
        ],
    ),
    ("impact_window", &["impact_stiffness", "impact_damping"]),
];

/// One of a scenario's two parameter sets (SPEC 13).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ParamSet {
    /// `[vehicle]`, the plant's.
    Truth,
    /// `[nominal]`, the controller's: a value it leaves out is `[vehicle]`'s.
    Nominal,
}

impl ParamSet {
    /// The key a field's value comes from: for the nominal set, `nominal.<field>` when the
    /// user wrote it, else `vehicle.<field>`.
    fn key(self, c: &Checker<'_>, field: &str) -> String {
        let nominal = format!("nominal.{field}");
        match self {
            Self::Nominal if c.written(&nominal) => nominal,
            _ => format!("vehicle.{field}"),
        }
    }

    /// `true` when the user gave the field's value (for the nominal set, in either table).
    fn written(self, c: &Checker<'_>, field: &str) -> bool {
        c.written(&self.key(c, field))
    }

    /// The keys to blame for a field: the field itself, then what it is derived from when the
    /// user does not give it.
    fn blame(self, c: &Checker<'_>, field: &str) -> Vec<String> {
        let mut keys = vec![self.key(c, field)];
        if !self.written(c, field)
            && let Some((_, sources)) = DERIVED.iter().find(|(f, _)| *f == field)
        {
            keys.extend(sources.iter().map(|s| self.key(c, s)));
        }
        keys
    }
}

/// Converts `[vehicle]` (the true set) and `[nominal]` over it (the controller's), each
/// checked, derived and validated on its own.
pub(crate) fn convert_params(
    vehicle: &Params<f64>,
    nominal: &Params<Option<f64>>,
    c: &Checker<'_>,
) -> Result<(Params<f64>, Params<f64>), ScenarioError> {
    let truth = convert_set(ParamSet::Truth, *vehicle, c)?;
    let mut given = vehicle.to_array();
    for (value, nominal) in given.iter_mut().zip(nominal.to_array()) {
        if let Some(nominal) = nominal {
            *value = nominal;
        }
    }
    let nominal = convert_set(ParamSet::Nominal, Params::from_array(given), c)?;
    Ok((truth, nominal))
}

fn convert_set(
    set: ParamSet,
    mut params: Params<f64>,
    c: &Checker<'_>,
) -> Result<Params<f64>, ScenarioError> {
    // The inputs of the derived values first, so a bad mass is named as the mass.
    for (field, value) in fields(&params) {
        c.number(&set.key(c, field), value)?;
    }
    if !set.written(c, "thrust_max") {
        // The paper's limit is twice the weight: follow the mass and gravity the file sets.
        params.thrust_max = 2.0 * params.mass * params.gravity;
    }
    if !set.written(c, "flap_torque_gain") {
        params.flap_torque_gain = params.derived_flap_torque_gain();
    }
    if !set.written(c, "impact_window") {
        match params.derived_impact_window() {
            Some(window) => params.impact_window = window,
            None => {
                let keys = set.blame(c, "impact_window");
                let keys: Vec<&str> = keys.iter().skip(1).map(String::as_str).collect();
                return Err(c.blame(
                    &keys,
                    format!(
                        "the impact window cannot be derived from these impact dynamics: set `{}`",
                        set.key(c, "impact_window")
                    ),
                ));
            }
        }
    }
    for (field, value) in fields(&params) {
        if set.written(c, field) {
            continue;
        }
        let key = set.key(c, field);
        if let Err(e) = c.number(&key, value) {
            let keys = set.blame(c, field);
            let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
            return Err(c.blame(
                &keys,
                format!("the derived `{key}` = {value:.6}: {}", e.message),
            ));
        }
    }
    params.validate().map_err(|e| {
        // Point at a key the file sets: `thrust_min = 40` breaks the default `thrust_max`, and a
        // tiny `mass` breaks the derived one.
        let mut keys = set.blame(c, e.field);
        if let ParamErrorKind::NotAbove(other)
        | ParamErrorKind::NotBelow(other)
        | ParamErrorKind::Exceeds(other) = e.kind
        {
            keys.push(set.key(c, other));
        }
        let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
        let mut message = match set {
            ParamSet::Truth => e.to_string(),
            ParamSet::Nominal => format!("the controller's nominal value: {e}"),
        };
        if let Some((_, sources)) = DERIVED.iter().find(|(f, _)| *f == e.field)
            && !set.written(c, e.field)
        {
            let value = fields(&params)
                .find(|(f, _)| *f == e.field)
                .map_or(f64::NAN, |(_, v)| v);
            message.push_str(&format!(
                " (`{}` = {value:.4} is derived from {}: set it, or change them)",
                e.field,
                sources
                    .iter()
                    .map(|s| format!("`{}`", set.key(c, s)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        c.blame(&keys, message)
    })?;
    Ok(params)
}

impl UncertaintySpec {
    /// The controller's intervals around `nominal`.
    pub(crate) fn convert(
        &self,
        nominal: &Params<f64>,
        c: &Checker<'_>,
    ) -> Result<Intervals<f64>, ScenarioError> {
        let key = |field: &str| format!("uncertainty.{field}");
        let defaults = Intervals::around(nominal);
        let lower = c.optional(&key("wall_lower"), self.wall_lower)?;
        let upper = c.optional(&key("wall_upper"), self.wall_upper)?;
        let spread = |field: &str, value: f64| c.number(&key(field), value);
        let intervals = Intervals {
            wall_position: Interval::new(
                lower.unwrap_or(defaults.wall_position.lower),
                upper.unwrap_or(defaults.wall_position.upper),
            ),
            impact_stiffness: Interval::relative(
                nominal.impact_stiffness,
                spread("impact_stiffness_spread", self.impact_stiffness_spread)?,
            ),
            impact_damping: Interval::relative(
                nominal.impact_damping,
                spread("impact_damping_spread", self.impact_damping_spread)?,
            ),
            mass: Interval::relative(nominal.mass, spread("mass_spread", self.mass_spread)?),
        };
        // The spreads are in [0, 0.95]: only the wall's ends can be wrong.
        intervals.validate(nominal).map_err(|e| {
            let wall = intervals.wall_position;
            let position = ParamSet::Nominal.key(c, "wall_position");
            c.blame(
                &[
                    "uncertainty.wall_upper",
                    "uncertainty.wall_lower",
                    &position,
                ],
                format!(
                    "{e}: [{}, {}] m against `{position}` = {} m",
                    wall.lower, wall.upper, nominal.wall_position
                ),
            )
        })?;
        Ok(intervals)
    }
}

impl InitialSpec {
    pub(crate) fn convert(
        &self,
        params: &Params<f64>,
        c: &Checker<'_>,
    ) -> Result<State<f64>, ScenarioError> {
        let state = self.0;
        for (name, value) in STATE_NAMES.into_iter().zip(state.to_array()) {
            c.number(&format!("initial.{name}"), value)?;
        }
        let alpha = state.contact_point_x(params);
        if alpha >= params.wall_position {
            return Err(c.blame(
                &[
                    "initial.x",
                    "vehicle.wall_position",
                    "initial.theta",
                    "vehicle.arm_length",
                    "vehicle.arm_angle",
                ],
                format!(
                    "the contact point starts at or beyond the wall (alpha_V = {alpha:.4} m >= wall_position = {} m); start in free flight",
                    params.wall_position
                ),
            ));
        }
        Ok(state)
    }
}

impl FreeFlightSpec {
    pub(crate) fn convert(&self, c: &Checker<'_>) -> Result<FreeFlightGains<f64>, ScenarioError> {
        let key = |field: &str| format!("controller.free_flight.{field}");
        let recipe = FreeFlightRecipe {
            eps: c.number(&key("eps"), self.eps)?,
            attitude_gain: c.number(&key("attitude_gain"), self.attitude_gain)?,
            attitude_rate_weight: c
                .number(&key("attitude_rate_weight"), self.attitude_rate_weight)?,
            l: c.number(&key("l"), self.l)?,
            position_level: c.number(&key("position_level"), self.position_level)?,
            vertical_gain: c.number(&key("vertical_gain"), self.vertical_gain)?,
        };
        let mut gains = recipe.gains();
        if let Some(v) = c.optional(&key("velocity_level"), self.velocity_level)? {
            gains.velocity_level = v;
        }
        if let Some(v) = c.optional(&key("position_gain"), self.position_gain)? {
            gains.position_gain = v;
        }
        if let Some(v) = c.optional(&key("velocity_gain"), self.velocity_gain)? {
            gains.velocity_gain = v;
        }
        if !gains.is_valid() {
            return Err(c.blame(
                &[&key("eps"), &key("l"), &key("position_level")],
                "the recipe gives a gain that is not finite and positive",
            ));
        }
        Ok(gains)
    }
}

impl ContactSpec {
    pub(crate) fn convert(
        &self,
        params: &Params<f64>,
        c: &Checker<'_>,
    ) -> Result<ContactGains<f64>, ScenarioError> {
        let gains = ContactGains {
            stiffness: c.number("controller.contact.stiffness", self.stiffness)?,
            rate_weight: c.number("controller.contact.rate_weight", self.rate_weight)?,
            pitch_margin: c.number("controller.contact.pitch_margin", self.pitch_margin)?,
        };
        if gains.pitch_margin >= params.arm_angle.min(params.flap_arm_angle) {
            return Err(c.blame(
                &[
                    "controller.contact.pitch_margin",
                    "vehicle.arm_angle",
                    "vehicle.flap_arm_angle",
                ],
                format!(
                    "expected a pitch margin smaller than the arm angles ({:.4} rad), found {}",
                    params.arm_angle.min(params.flap_arm_angle),
                    gains.pitch_margin
                ),
            ));
        }
        Ok(gains)
    }
}

impl LimitsSpec {
    pub(crate) fn convert(&self, c: &Checker<'_>) -> Result<MeasurementLimits<f64>, ScenarioError> {
        Ok(MeasurementLimits {
            position: c.number("controller.limits.position", self.position)?,
            speed: c.number("controller.limits.speed", self.speed)?,
            pitch: c.number("controller.limits.pitch", self.pitch)?,
            pitch_rate: c.number("controller.limits.pitch_rate", self.pitch_rate)?,
        })
    }
}

fn check_per_state(c: &Checker<'_>, group: &str, values: &PerState) -> Result<(), ScenarioError> {
    for (name, value) in STATE_NAMES.into_iter().zip(values.to_array()) {
        c.number(&format!("sensors.{group}.{name}"), value)?;
    }
    Ok(())
}

pub(crate) fn check_sensors(s: &SensorSettings, c: &Checker<'_>) -> Result<(), ScenarioError> {
    check_per_state(c, "noise", &s.noise)?;
    check_per_state(c, "bias", &s.bias)?;
    check_per_state(c, "quantization", &s.quantization)?;
    c.count("sensors.latency_ticks", u64::from(s.latency_ticks))?;
    for (name, axis) in [
        ("gyro", &s.imu.gyro),
        ("accel_x", &s.imu.accel_x),
        ("accel_z", &s.imu.accel_z),
    ] {
        let key = |field: &str| format!("sensors.imu.{name}.{field}");
        c.number(&key("noise_density"), axis.noise_density)?;
        c.number(&key("bias"), axis.bias)?;
        c.number(&key("bias_walk"), axis.bias_walk)?;
        c.number(&key("scale"), axis.scale)?;
        c.number(&key("range"), axis.range)?;
        c.number(&key("quantization"), axis.quantization)?;
    }
    let f = &s.fix;
    c.number("sensors.fix.rate", f.rate)?;
    c.number("sensors.fix.latency", f.latency)?;
    c.number("sensors.fix.noise.x", f.noise.x)?;
    c.number("sensors.fix.noise.z", f.noise.z)?;
    c.number("sensors.fix.noise.theta", f.noise.theta)?;
    c.number("sensors.fix.dropout", f.dropout)?;
    c.number("sensors.fix.dropout_burst", f.dropout_burst)?;
    c.number("sensors.fix.outlier", f.outlier)?;
    c.number("sensors.fix.outlier_position", f.outlier_position)?;
    c.number("sensors.fix.outlier_theta", f.outlier_theta)?;
    Ok(())
}

impl EstimatorSpec {
    /// The estimator of a fix schedule `(every, latency)` with this table's overrides.
    pub(crate) fn convert(
        &self,
        (every, latency): (u64, u64),
        c: &Checker<'_>,
    ) -> Result<EstimatorConfig<f64>, ScenarioError> {
        let mut e = EstimatorConfig::standard(
            u32::try_from(every).unwrap_or(u32::MAX),
            u32::try_from(latency).unwrap_or(u32::MAX),
        );
        let number = |key: &str, value: Option<f64>, default: f64| match value {
            Some(v) => c.number(&format!("controller.estimator.{key}"), v),
            None => Ok(default),
        };
        e.gyro_noise = number("gyro_noise", self.gyro_noise, e.gyro_noise)?;
        e.accel_noise = number("accel_noise", self.accel_noise, e.accel_noise)?;
        e.gyro_bias_walk = number("gyro_bias_walk", self.gyro_bias_walk, e.gyro_bias_walk)?;
        e.accel_bias_walk = number("accel_bias_walk", self.accel_bias_walk, e.accel_bias_walk)?;
        e.accel_range = number("accel_range", self.accel_range, e.accel_range)?;
        e.fix_position_noise = number(
            "fix_position_noise",
            self.fix_position_noise,
            e.fix_position_noise,
        )?;
        e.fix_pitch_noise = number("fix_pitch_noise", self.fix_pitch_noise, e.fix_pitch_noise)?;
        e.gate = number("gate", self.gate, e.gate)?;
        if let Some(n) = self.max_rejections {
            c.count("controller.estimator.max_rejections", u64::from(n))?;
            e.max_rejections = n;
        }
        Ok(e)
    }
}

/// `kind = "imu"`: at most one fix per tick, and the estimator's horizon must hold the fixes'
/// latency. Returns the schedule the estimator is told ([`fix_schedule`]).
pub(crate) fn check_fix_schedule(
    s: &SensorSettings,
    tick_nanos: i64,
    c: &Checker<'_>,
) -> Result<Option<(u64, u64)>, ScenarioError> {
    if s.kind != SensorKind::Imu {
        return Ok(None);
    }
    let tick = tick_nanos as f64 * 1e-9;
    let Some((every, latency)) = fix_schedule(&s.fix, tick_nanos) else {
        return Err(c.blame(
            &["sensors.fix.rate", "run.tick"],
            format!(
                "at most one fix per tick: the fix rate must not exceed the tick rate ({} Hz), \
                 found {} Hz",
                1.0 / tick,
                s.fix.rate
            ),
        ));
    };
    if latency > u64::from(MAX_FIX_LATENCY_TICKS) {
        return Err(c.blame(
            &["sensors.fix.latency", "run.tick"],
            format!(
                "the estimator holds at most {MAX_FIX_LATENCY_TICKS} ticks of fix latency, \
                 found {latency} ({} s at {tick} s per tick)",
                s.fix.latency
            ),
        ));
    }
    Ok(Some((every, latency)))
}

/// The latency the flight computer compensates: `controller.latency_ticks`, or the sensors'
/// own when that is absent (then blamed on `sensors.latency_ticks` if it is too long).
pub(crate) fn compensated_latency(
    controller: Option<u32>,
    sensors: &SensorSettings,
    c: &Checker<'_>,
) -> Result<u32, ScenarioError> {
    if let Some(ticks) = controller {
        c.count("controller.latency_ticks", u64::from(ticks))?;
        return Ok(ticks);
    }
    let ticks = sensors.latency_ticks;
    if ticks > MAX_LATENCY_TICKS {
        return Err(c.error(
            "sensors.latency_ticks",
            format!(
                "the flight computer compensates at most {MAX_LATENCY_TICKS} ticks of latency, \
                 found {ticks}: set controller.latency_ticks (0 flies without compensation)"
            ),
        ));
    }
    Ok(ticks)
}

pub(crate) fn check_actuators(a: &ActuatorSettings, c: &Checker<'_>) -> Result<(), ScenarioError> {
    c.number("actuators.thrust_time_constant", a.thrust_time_constant)?;
    c.number("actuators.flap_rate_limit", a.flap_rate_limit)?;
    Ok(())
}

pub(crate) fn check_wind(w: &WindSettings, c: &Checker<'_>) -> Result<(), ScenarioError> {
    c.number("wind.x", w.x)?;
    c.number("wind.z", w.z)?;
    c.length("wind.steps", w.steps.len())?;
    let mut previous = f64::NEG_INFINITY;
    for (k, step) in w.steps.iter().enumerate() {
        let t = c.number(&format!("wind.steps[{k}].t"), step.t)?;
        if t < previous {
            return Err(c.error(
                &format!("wind.steps[{k}].t"),
                format!("steps must be in time order: {t} s comes after {previous} s"),
            ));
        }
        previous = t;
        c.number(&format!("wind.steps[{k}].x"), step.x)?;
        c.number(&format!("wind.steps[{k}].z"), step.z)?;
    }
    c.length("wind.gusts", w.gusts.len())?;
    for (k, gust) in w.gusts.iter().enumerate() {
        c.number(&format!("wind.gusts[{k}].start"), gust.start)?;
        c.number(&format!("wind.gusts[{k}].duration"), gust.duration)?;
        c.number(&format!("wind.gusts[{k}].x"), gust.x)?;
        c.number(&format!("wind.gusts[{k}].z"), gust.z)?;
    }
    c.number("wind.turbulence", w.turbulence)?;
    let time = c.number("wind.turbulence_time", w.turbulence_time)?;
    if w.turbulence > 0.0 && time <= 0.0 {
        return Err(c.blame(
            &["wind.turbulence_time", "wind.turbulence"],
            "turbulence needs a correlation time greater than 0",
        ));
    }
    Ok(())
}

impl ImpactSpec {
    pub(crate) fn convert(&self, c: &Checker<'_>) -> Result<ZenoSettings, ScenarioError> {
        let impacts = c.count("impact.zeno_impacts", u64::from(self.zeno_impacts))?;
        Ok(ZenoSettings {
            impacts: usize::try_from(impacts).unwrap_or(usize::MAX),
            window: c.number("impact.zeno_window", self.zeno_window)?,
            rest_speed: c.number("impact.rest_speed", self.rest_speed)?,
        })
    }
}
