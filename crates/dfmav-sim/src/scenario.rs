//! Scenario files: TOML, parsed with serde into typed structs (`deny_unknown_fields`), then
//! validated. Every error names the file, line, column and key path of the problem.
//! `docs/scenario.md` documents every key.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use dfmav_control::{
    ContactGains, FaultKind, FreeFlightGains, MeasurementLimits, Next, PAPER_PLAN_F64, Phase, Plan,
    Primitive, Shape, Source, Trigger,
};
use dfmav_model::{Fidelity, ParamErrorKind, Params, ReboundModel, State};
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::hil::{ActuatorSettings, SensorSettings, WindSettings};
use crate::plant::ZenoSettings;
use crate::sim::{MAX_PHASES, SimConfig};

/// A scenario that could not be used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0 when the problem has no place in the file).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The key path, e.g. `vehicle.mass` or `plan.phase[2].law.accel` (empty for syntax errors).
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: ", self.file.display(), self.line, self.column)?;
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ScenarioError {}

/// The `[run]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated time, s. Default 45 (SPEC 10).
    pub duration: f64,
    /// Integration step `h`, s. Default 0.001 (SPEC 7).
    pub step: f64,
    /// Controller period, s, a multiple of `step`. Default 0.001.
    pub tick: f64,
    /// VI plant fidelity: `"paper"` (default) or `"rigid"`.
    pub fidelity: Fidelity,
    /// Rebound reset: `"translational"` (default) or `"paper"`.
    pub rebound: ReboundModel,
    /// Seed of the sensor noise and turbulence. Default 0.
    pub seed: u64,
    /// Log every this many ticks (state, reference, command, contact, supervisor, /tf).
    /// Default 20 (50 Hz at a 1 ms tick), which keeps logging within 2x the cost of the
    /// simulation (BENCHMARKS.md); 10 gives 100 Hz. Events are always logged, exactly.
    pub log_every: u32,
    /// The vehicle's scene (3D) is re-sent every this many ticks, and at every mode change
    /// (it follows `/tf` in between). Default 1000 (1 Hz).
    pub scene_every: u32,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            duration: 45.0,
            step: 0.001,
            tick: 0.001,
            fidelity: Fidelity::Paper,
            rebound: ReboundModel::Translational,
            seed: 0,
            log_every: 20,
            scene_every: 1000,
        }
    }
}

/// The `[initial]` table: the initial free-flight state. Defaults: the paper's
/// `(0.1, 0, 2.8, 0, 0, 0)` (SPEC 10).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSpec {
    /// m.
    pub x: f64,
    /// m/s.
    pub xdot: f64,
    /// m.
    pub z: f64,
    /// m/s.
    pub zdot: f64,
    /// rad.
    pub theta: f64,
    /// rad/s.
    pub thetadot: f64,
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self {
            x: 0.1,
            xdot: 0.0,
            z: 2.8,
            zdot: 0.0,
            theta: 0.0,
            thetadot: 0.0,
        }
    }
}

/// `[controller.free_flight]`: the recipe of SPEC 8, with optional explicit overrides.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FreeFlightSpec {
    /// `eps` of the recipe. Default 0.05.
    pub eps: f64,
    /// `K_P`. Default 10.
    pub attitude_gain: f64,
    /// `K_D`, s. Default 0.2.
    pub attitude_rate_weight: f64,
    /// `l` of the recipe. Default 5.
    pub l: f64,
    /// `lambda_1*`, m/s. Default 1.
    pub position_level: f64,
    /// `k_1 = k_2`. Default 10.
    pub vertical_gain: f64,
    /// Overrides `lambda_2`.
    pub velocity_level: Option<f64>,
    /// Overrides `K_1`.
    pub position_gain: Option<f64>,
    /// Overrides `K_2`.
    pub velocity_gain: Option<f64>,
}

impl Default for FreeFlightSpec {
    fn default() -> Self {
        Self {
            eps: 0.05,
            attitude_gain: 10.0,
            attitude_rate_weight: 0.2,
            l: 5.0,
            position_level: 1.0,
            vertical_gain: 10.0,
            velocity_level: None,
            position_gain: None,
            velocity_gain: None,
        }
    }
}

/// `[controller.contact]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactSpec {
    /// `K_P`, 1/s^2. Default 100.
    pub stiffness: f64,
    /// `K_D`, s. Default 0.2.
    pub rate_weight: f64,
    /// Geometry margin, rad. Default 0.05.
    pub pitch_margin: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        Self {
            stiffness: 100.0,
            rate_weight: 0.2,
            pitch_margin: 0.05,
        }
    }
}

/// `[controller.limits]`: measurement plausibility.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsSpec {
    /// m. Default 1000.
    pub position: f64,
    /// m/s. Default 50.
    pub speed: f64,
    /// rad. Default pi/2.
    pub pitch: f64,
    /// rad/s. Default 50.
    pub pitch_rate: f64,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        let l = MeasurementLimits::<f64>::default();
        Self {
            position: l.position,
            speed: l.speed,
            pitch: l.pitch,
            pitch_rate: l.pitch_rate,
        }
    }
}

/// `[controller]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSpec {
    /// FF gains.
    pub free_flight: FreeFlightSpec,
    /// VI gains.
    pub contact: ContactSpec,
    /// Measurement limits.
    pub limits: LimitsSpec,
}

/// `[impact]`: the Zeno guard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImpactSpec {
    /// `zeno_n`. Default 5.
    pub zeno_impacts: usize,
    /// `zeno_window`, s. Default 0.5.
    pub zeno_window: f64,
    /// `v_rest`, m/s. Default 1e-3.
    pub rest_speed: f64,
}

impl Default for ImpactSpec {
    fn default() -> Self {
        let z = ZenoSettings::default();
        Self {
            zeno_impacts: z.impacts,
            zeno_window: z.window,
            rest_speed: z.rest_speed,
        }
    }
}

/// A number, `"keep"` or `"measured"`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SourceSpec {
    /// A given value.
    Value(f64),
    /// `"keep"`.
    Keep,
    /// `"measured"`.
    Measured,
}

impl Serialize for SourceSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Value(v) => s.serialize_f64(*v),
            Self::Keep => s.serialize_str("keep"),
            Self::Measured => s.serialize_str("measured"),
        }
    }
}

impl<'de> Deserialize<'de> for SourceSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = SourceSpec;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number, \"keep\" or \"measured\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<SourceSpec, E> {
                Ok(SourceSpec::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<SourceSpec, E> {
                Ok(SourceSpec::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<SourceSpec, E> {
                Ok(SourceSpec::Value(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<SourceSpec, E> {
                match v {
                    "keep" => Ok(SourceSpec::Keep),
                    "measured" => Ok(SourceSpec::Measured),
                    other => Err(E::invalid_value(de::Unexpected::Str(other), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl SourceSpec {
    fn to_source(self) -> Source<f64> {
        match self {
            Self::Value(v) => Source::Given(v),
            Self::Keep => Source::Keep,
            Self::Measured => Source::Measured,
        }
    }
}

/// The reference shape of a phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeSpec {
    /// FF: `x* = rho`, `z* = constant`.
    Lateral,
    /// VI: `beta* = rho`, `theta* = constant`.
    Slide,
    /// VI: `theta* = rho`, `beta* = constant`.
    Rotate,
}

/// The kind of a time law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LawKind {
    /// `rho'' = 0`.
    #[default]
    Coast,
    /// `rho'' = accel`, optionally until `rho' = until_rate`.
    Accelerate,
    /// Trapezoidal rate profile.
    Trapezoid,
    /// `rho'' = gain rho'` until `rho' = until_rate` (the designed approach's law).
    Exponential,
}

/// A phase's time law.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LawSpec {
    /// `coast`, `accelerate`, `trapezoid` or `exponential`.
    pub kind: LawKind,
    /// `accelerate`: `rho''`; `trapezoid`: the ramp acceleration magnitude.
    pub accel: Option<f64>,
    /// `accelerate`, `exponential`: the rate at which the acceleration stops.
    pub until_rate: Option<f64>,
    /// `trapezoid`: the coasting rate.
    pub peak_rate: Option<f64>,
    /// `trapezoid`: total duration, s.
    pub duration: Option<f64>,
    /// `exponential`: `rho'' / rho'`, 1/s.
    pub gain: Option<f64>,
}

/// A contact event a trigger can wait for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventSpec {
    /// Contact sensor on.
    ContactMade,
    /// Contact sensor switched on (inelastic docking).
    Docked,
    /// Impact counted without contact.
    Rebound,
    /// Contact sensor off.
    ContactLost,
}

/// Faults a trigger can raise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultSpec {
    /// Contact lost while sliding or holding.
    ContactLost,
    /// Undocking rotation at its limit.
    UndockFailed,
    /// Contact where the plan did not expect it.
    UnplannedContact,
    /// Repeated rebounds.
    RepeatedRebounds,
}

/// An exit trigger: exactly one condition and exactly one of `next` and `fault`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriggerSpec {
    /// Seconds in the phase.
    pub elapsed: Option<f64>,
    /// Absolute time, s (after the plan's minimum dwell).
    pub at: Option<f64>,
    /// A contact event.
    pub on: Option<EventSpec>,
    /// `alpha_nom - rho <= value`, m.
    pub wall_distance_below: Option<f64>,
    /// `rho <= value`.
    pub value_below: Option<f64>,
    /// `rho >= value`.
    pub value_above: Option<f64>,
    /// The phase to go to (by name).
    pub next: Option<String>,
    /// Or the fault to raise.
    pub fault: Option<FaultSpec>,
}

/// One `[[plan.phase]]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// A unique name.
    pub name: String,
    /// `lateral`, `slide` or `rotate`.
    pub shape: ShapeSpec,
    /// The shape's constant (`z*`, `theta_c` or `beta_c`). Default `"keep"`.
    #[serde(default = "keep")]
    pub constant: SourceSpec,
    /// Where `rho` starts. Default `"keep"`.
    #[serde(default = "keep")]
    pub value: SourceSpec,
    /// Where `rho'` starts. Default `"keep"`.
    #[serde(default = "keep")]
    pub rate: SourceSpec,
    /// The time law. Default coast.
    #[serde(default)]
    pub law: LawSpec,
    /// Exit triggers (at most 4).
    #[serde(default)]
    pub triggers: Vec<TriggerSpec>,
}

fn keep() -> SourceSpec {
    SourceSpec::Keep
}

/// `[plan]`: either `builtin = "paper"` or phases. A file without `[plan]` flies the paper plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanSpec {
    /// `"paper"`: the plan of SPEC 10; `"robust"`: the plan with the approach designed for the
    /// wall interval (`dfmav_control::robust_plan`). Then no phases may be given.
    pub builtin: Option<String>,
    /// Start phase name (default: the first phase).
    pub start: Option<String>,
    /// Phase after a rebound when the phase has no rebound trigger.
    pub recovery: Option<String>,
    /// Safe phase in free flight.
    pub safe_free_flight: Option<String>,
    /// Safe phase in contact.
    pub safe_contact: Option<String>,
    /// Where an inelastic docking goes in a free-flight phase without its own `docked` trigger
    /// (a `slide` or `rotate` phase). Default: none, such a docking is `unplanned_contact`.
    pub docked: Option<String>,
    /// `builtin = "robust"` only: the designed approach's requirements.
    pub approach: Option<ApproachKeys>,
    /// Minimum dwell before an `at` trigger, s. Default 2.
    pub min_dwell: f64,
    /// Rebounds in a row that raise a fault. Default 3.
    pub max_rebounds: u8,
    /// The phases.
    pub phase: Vec<PhaseSpec>,
}

impl Default for PlanSpec {
    fn default() -> Self {
        Self {
            builtin: None,
            start: None,
            recovery: None,
            safe_free_flight: None,
            safe_contact: None,
            docked: None,
            approach: None,
            min_dwell: 2.0,
            max_rebounds: 3,
            phase: Vec::new(),
        }
    }
}

/// `[plan.approach]`: the requirements of the `robust` plan's designed approach
/// (`dfmav_control::ApproachSpec`); a missing key keeps its default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ApproachKeys {
    /// Ratio over the inelastic threshold at the first impact, >= 1. Default 1.25.
    pub margin: Option<f64>,
    /// Largest predicted speed at contact in the wall interval, m/s. Default 0.47.
    pub max_contact_speed: Option<f64>,
    /// Predicted speed at contact at `wall_lower`, m/s. Default 0.16.
    pub near_contact_speed: Option<f64>,
}

/// A whole scenario file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A title.
    pub name: Option<String>,
    /// Free text.
    pub description: Option<String>,
    /// Run settings.
    pub run: RunSpec,
    /// Vehicle, wall and impact parameters (`dfmav_model::Params` field names).
    pub vehicle: Params<f64>,
    /// Initial state.
    pub initial: InitialSpec,
    /// Controller gains and limits.
    pub controller: ControllerSpec,
    /// Sensors.
    pub sensors: SensorSettings,
    /// Actuators.
    pub actuators: ActuatorSettings,
    /// Wind.
    pub wind: WindSettings,
    /// Zeno guard.
    pub impact: ImpactSpec,
    /// The plan.
    pub plan: PlanSpec,
}

/// A parsed, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    /// Its text (stored in the log's metadata).
    pub text: String,
    /// The typed contents after defaults.
    pub spec: ScenarioSpec,
    /// The phase names, by index.
    pub phase_names: Vec<String>,
    /// The run configuration.
    pub config: SimConfig,
    /// Log decimation: every `log_every` ticks.
    pub log_every: u32,
    /// Scene decimation.
    pub scene_every: u32,
}

/// Reads and parses a scenario file.
///
/// # Errors
/// The file cannot be read, or the contents are invalid ([`parse`]).
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        key: String::new(),
        message: format!("cannot read the file: {e}"),
    })?;
    parse(&text, path)
}

/// Parses and validates scenario text; `file` is used in messages.
///
/// # Errors
/// The first problem, with its line, column and key path.
pub fn parse(text: &str, file: &Path) -> Result<Scenario, ScenarioError> {
    let locate = Locator { text, file };
    let document = DeTable::parse(text).map_err(|e| locate.toml_error(&e, None))?;
    let spec: ScenarioSpec =
        toml::from_str(text).map_err(|e| locate.toml_error(&e, Some(document.get_ref())))?;
    let table = document.get_ref();
    let invalid = |key: &str, message: String| locate.at_key(table, key, message);
    build(text, file, spec, table, &invalid)
}

fn build(
    text: &str,
    file: &Path,
    spec: ScenarioSpec,
    table: &DeTable<'_>,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
) -> Result<Scenario, ScenarioError> {
    // Run settings.
    let run = &spec.run;
    let seconds = |key: &str, value: f64, min: f64, max: f64| {
        if !value.is_finite() || value < min || value > max {
            Err(invalid(
                key,
                format!("expected a time in [{min}, {max}] s, found {value}"),
            ))
        } else {
            Ok(value)
        }
    };
    seconds("run.step", run.step, 1e-6, 0.1)?;
    seconds("run.tick", run.tick, 1e-6, 1.0)?;
    seconds("run.duration", run.duration, 1e-3, 1e5)?;
    let step_nanos = (run.step * 1e9).round() as i64;
    let tick_nanos = (run.tick * 1e9).round() as i64;
    let whole = |v: f64, n: i64| (v * 1e9 - n as f64).abs() < 1e-3;
    if !whole(run.step, step_nanos) {
        return Err(invalid(
            "run.step",
            "expected a whole number of nanoseconds".into(),
        ));
    }
    if !whole(run.tick, tick_nanos) || tick_nanos % step_nanos != 0 {
        return Err(invalid(
            "run.tick",
            format!(
                "the controller tick must be a whole multiple of the step `run.step` = {} s, found {} s",
                run.step, run.tick
            ),
        ));
    }
    if run.log_every == 0 {
        return Err(invalid("run.log_every", "expected at least 1".into()));
    }
    if run.scene_every == 0 {
        return Err(invalid("run.scene_every", "expected at least 1".into()));
    }
    let duration_nanos = (run.duration * 1e9).round() as i64;

    // Vehicle: recompute the derived values unless the file sets them.
    let vehicle_has = |key: &str| {
        table
            .get("vehicle")
            .and_then(|v| match v.get_ref() {
                DeValue::Table(t) => Some(t.contains_key(key)),
                _ => None,
            })
            .unwrap_or(false)
    };
    let mut params = spec.vehicle;
    if !vehicle_has("thrust_max") {
        // The paper's limit is twice the weight: follow the mass and gravity the file sets.
        params.thrust_max = 2.0 * params.mass * params.gravity;
    }
    if !vehicle_has("flap_torque_gain") {
        params.flap_torque_gain = params.derived_flap_torque_gain();
    }
    if !vehicle_has("impact_window") {
        match params.derived_impact_window() {
            Some(window) => params.impact_window = window,
            None => {
                let key = if params.impact_stiffness <= 0.0 || !params.impact_stiffness.is_finite()
                {
                    "vehicle.impact_stiffness"
                } else {
                    "vehicle.impact_damping"
                };
                return Err(invalid(
                    key,
                    "expected a positive, finite value (the impact window is derived from it)"
                        .into(),
                ));
            }
        }
    }
    params.validate().map_err(|e| {
        // Point at the key the file sets: `thrust_min = 40` breaks the default `thrust_max`.
        let field = match e.kind {
            ParamErrorKind::NotAbove(other)
            | ParamErrorKind::NotBelow(other)
            | ParamErrorKind::Exceeds(other)
                if !vehicle_has(e.field) && vehicle_has(other) =>
            {
                other
            }
            _ => e.field,
        };
        invalid(&format!("vehicle.{field}"), e.to_string())
    })?;

    // Initial state.
    let i = spec.initial;
    let initial = State {
        x: i.x,
        xdot: i.xdot,
        z: i.z,
        zdot: i.zdot,
        theta: i.theta,
        thetadot: i.thetadot,
    };
    for (key, value) in [
        ("initial.x", i.x),
        ("initial.xdot", i.xdot),
        ("initial.z", i.z),
        ("initial.zdot", i.zdot),
        ("initial.theta", i.theta),
        ("initial.thetadot", i.thetadot),
    ] {
        if !value.is_finite() {
            return Err(invalid(
                key,
                format!("expected a finite number, found {value}"),
            ));
        }
    }
    if i.theta.abs() >= std::f64::consts::FRAC_PI_2 {
        return Err(invalid("initial.theta", "expected |theta| < pi/2".into()));
    }
    if initial.contact_point_x(&params) >= params.wall_position {
        return Err(invalid(
            "initial.x",
            format!(
                "the contact point starts at or beyond the wall (alpha_V = {:.4} m >= wall_position = {} m); start in free flight",
                initial.contact_point_x(&params),
                params.wall_position
            ),
        ));
    }

    // Controller.
    let ff = &spec.controller.free_flight;
    for (key, value) in [
        ("controller.free_flight.eps", ff.eps),
        ("controller.free_flight.attitude_gain", ff.attitude_gain),
        (
            "controller.free_flight.attitude_rate_weight",
            ff.attitude_rate_weight,
        ),
        ("controller.free_flight.l", ff.l),
        ("controller.free_flight.position_level", ff.position_level),
        ("controller.free_flight.vertical_gain", ff.vertical_gain),
    ] {
        positive(invalid, key, value)?;
    }
    let mut free_flight = FreeFlightGains::from_recipe(
        ff.eps,
        ff.attitude_gain,
        ff.attitude_rate_weight,
        ff.l,
        ff.position_level,
        ff.vertical_gain,
    );
    for (key, value, slot) in [
        (
            "controller.free_flight.velocity_level",
            ff.velocity_level,
            &mut free_flight.velocity_level,
        ),
        (
            "controller.free_flight.position_gain",
            ff.position_gain,
            &mut free_flight.position_gain,
        ),
        (
            "controller.free_flight.velocity_gain",
            ff.velocity_gain,
            &mut free_flight.velocity_gain,
        ),
    ] {
        if let Some(value) = value {
            positive(invalid, key, value)?;
            *slot = value;
        }
    }
    let c = &spec.controller.contact;
    positive(invalid, "controller.contact.stiffness", c.stiffness)?;
    positive(invalid, "controller.contact.rate_weight", c.rate_weight)?;
    positive(invalid, "controller.contact.pitch_margin", c.pitch_margin)?;
    if c.pitch_margin >= params.arm_angle.min(params.flap_arm_angle) {
        return Err(invalid(
            "controller.contact.pitch_margin",
            "expected a margin smaller than the arm angles".into(),
        ));
    }
    let contact = ContactGains {
        stiffness: c.stiffness,
        rate_weight: c.rate_weight,
        pitch_margin: c.pitch_margin,
    };
    let l = &spec.controller.limits;
    positive(invalid, "controller.limits.position", l.position)?;
    positive(invalid, "controller.limits.speed", l.speed)?;
    positive(invalid, "controller.limits.pitch", l.pitch)?;
    positive(invalid, "controller.limits.pitch_rate", l.pitch_rate)?;
    let limits = MeasurementLimits {
        position: l.position,
        speed: l.speed,
        pitch: l.pitch,
        pitch_rate: l.pitch_rate,
    };

    // Sensors, actuators, wind, impact guard.
    let s = &spec.sensors;
    for (group, values) in [
        ("noise", s.noise),
        ("bias", s.bias),
        ("quantization", s.quantization),
    ] {
        for (name, value) in [
            ("x", values.x),
            ("xdot", values.xdot),
            ("z", values.z),
            ("zdot", values.zdot),
            ("theta", values.theta),
            ("thetadot", values.thetadot),
        ] {
            let key = format!("sensors.{group}.{name}");
            if !value.is_finite() || (group != "bias" && value < 0.0) {
                return Err(invalid(
                    &key,
                    format!("expected a finite, non-negative number, found {value}"),
                ));
            }
        }
    }
    if s.latency_ticks > 1000 {
        return Err(invalid(
            "sensors.latency_ticks",
            "expected at most 1000 ticks".into(),
        ));
    }
    non_negative(
        invalid,
        "actuators.thrust_time_constant",
        spec.actuators.thrust_time_constant,
    )?;
    non_negative(
        invalid,
        "actuators.flap_rate_limit",
        spec.actuators.flap_rate_limit,
    )?;
    let w = &spec.wind;
    finite(invalid, "wind.x", w.x)?;
    finite(invalid, "wind.z", w.z)?;
    for (k, step) in w.steps.iter().enumerate() {
        finite(invalid, &format!("wind.steps[{k}].t"), step.t)?;
        finite(invalid, &format!("wind.steps[{k}].x"), step.x)?;
        finite(invalid, &format!("wind.steps[{k}].z"), step.z)?;
    }
    for (k, gust) in w.gusts.iter().enumerate() {
        finite(invalid, &format!("wind.gusts[{k}].start"), gust.start)?;
        positive(invalid, &format!("wind.gusts[{k}].duration"), gust.duration)?;
        finite(invalid, &format!("wind.gusts[{k}].x"), gust.x)?;
        finite(invalid, &format!("wind.gusts[{k}].z"), gust.z)?;
    }
    non_negative(invalid, "wind.turbulence", w.turbulence)?;
    if w.turbulence > 0.0 {
        positive(invalid, "wind.turbulence_time", w.turbulence_time)?;
    }
    let im = &spec.impact;
    if im.zeno_impacts == 0 {
        return Err(invalid("impact.zeno_impacts", "expected at least 1".into()));
    }
    positive(invalid, "impact.zeno_window", im.zeno_window)?;
    non_negative(invalid, "impact.rest_speed", im.rest_speed)?;

    // A file without a `[plan]` table flies the paper's plan.
    let plan_spec = if table.contains_key("plan") {
        spec.plan.clone()
    } else {
        PlanSpec {
            builtin: Some("paper".to_owned()),
            ..PlanSpec::default()
        }
    };
    let (plan, phase_names) = build_plan(&plan_spec, &params, invalid)?;

    let config = SimConfig {
        params,
        fidelity: run.fidelity,
        rebound: run.rebound,
        zeno: ZenoSettings {
            impacts: im.zeno_impacts,
            window: im.zeno_window,
            rest_speed: im.rest_speed,
        },
        step_nanos,
        tick_nanos,
        duration_nanos,
        initial,
        seed: run.seed,
        free_flight,
        contact,
        limits,
        plan,
        sensors: spec.sensors,
        actuators: spec.actuators,
        wind: spec.wind.clone(),
    };
    Ok(Scenario {
        file: file.to_path_buf(),
        text: text.to_owned(),
        log_every: run.log_every,
        scene_every: run.scene_every,
        spec,
        phase_names,
        config,
    })
}

fn finite(
    invalid: &dyn Fn(&str, String) -> ScenarioError,
    key: &str,
    v: f64,
) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, format!("expected a finite number, found {v}")))
    }
}

fn positive(
    invalid: &dyn Fn(&str, String) -> ScenarioError,
    key: &str,
    v: f64,
) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("expected a finite number greater than 0, found {v}"),
        ))
    }
}

fn non_negative(
    invalid: &dyn Fn(&str, String) -> ScenarioError,
    key: &str,
    v: f64,
) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("expected a finite, non-negative number, found {v}"),
        ))
    }
}

/// Copies a plan into the scenario capacity.
fn widen<const N: usize>(plan: &Plan<f64, N>) -> Plan<f64, MAX_PHASES> {
    let mut wide = Plan::new();
    for phase in plan.phases() {
        // The paper plan has fewer phases than the capacity.
        let _ = wide.try_push(*phase);
    }
    wide.start = plan.start;
    wide.recovery = plan.recovery;
    wide.safe_free_flight = plan.safe_free_flight;
    wide.safe_contact = plan.safe_contact;
    wide.docked = plan.docked;
    wide.min_dwell_nanos = plan.min_dwell_nanos;
    wide.max_rebounds = plan.max_rebounds;
    wide
}

fn build_plan(
    spec: &PlanSpec,
    params: &dfmav_model::Params<f64>,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
) -> Result<(Plan<f64, MAX_PHASES>, Vec<String>), ScenarioError> {
    let dwell = spec.min_dwell;
    if !dwell.is_finite() || dwell < 0.0 {
        return Err(invalid(
            "plan.min_dwell",
            format!("expected a non-negative time, found {dwell}"),
        ));
    }
    if spec.max_rebounds == 0 {
        return Err(invalid("plan.max_rebounds", "expected at least 1".into()));
    }
    if let Some(builtin) = &spec.builtin {
        if !spec.phase.is_empty() {
            return Err(invalid(
                "plan.phase",
                "give either `builtin` or phases, not both".into(),
            ));
        }
        if spec.approach.is_some() && builtin != "robust" {
            return Err(invalid(
                "plan.approach",
                "only `builtin = \"robust\"` has a designed approach".into(),
            ));
        }
        let mut plan = match builtin.as_str() {
            "paper" => widen(&PAPER_PLAN_F64),
            // The approach is designed for this file's vehicle and wall interval.
            "robust" => {
                let keys = spec.approach.clone().unwrap_or_default();
                let standard = dfmav_control::ApproachSpec::standard();
                let approach = dfmav_control::ApproachSpec {
                    margin: keys.margin.unwrap_or(standard.margin),
                    max_contact_speed: keys.max_contact_speed.unwrap_or(standard.max_contact_speed),
                    near_contact_speed: keys
                        .near_contact_speed
                        .unwrap_or(standard.near_contact_speed),
                    ..standard
                };
                let key = if spec.approach.is_some() {
                    "plan.approach"
                } else {
                    "plan.builtin"
                };
                let (robust, _) = dfmav_control::robust_plan(params, &approach)
                    .map_err(|e| invalid(key, e.to_string()))?;
                widen(&robust)
            }
            _ => {
                return Err(invalid(
                    "plan.builtin",
                    format!("unknown plan `{builtin}`, expected `paper` or `robust`"),
                ));
            }
        };
        plan.min_dwell_nanos = (dwell * 1e9).round() as i64;
        plan.max_rebounds = spec.max_rebounds;
        let names = plan.phases().map(|p| p.name.to_owned()).collect();
        return Ok((plan, names));
    }
    if spec.phase.is_empty() {
        return Err(invalid(
            "plan",
            "the plan is empty: give `builtin = \"paper\"` or at least one `[[plan.phase]]`".into(),
        ));
    }
    if spec.approach.is_some() {
        return Err(invalid(
            "plan.approach",
            "only `builtin = \"robust\"` has a designed approach".into(),
        ));
    }
    if spec.phase.len() > MAX_PHASES {
        return Err(invalid(
            "plan.phase",
            format!("at most {MAX_PHASES} phases, found {}", spec.phase.len()),
        ));
    }
    let names: Vec<String> = spec.phase.iter().map(|p| p.name.clone()).collect();
    for (k, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(invalid(
                &format!("plan.phase[{k}].name"),
                "expected a non-empty name".into(),
            ));
        }
        if names[..k].contains(name) {
            return Err(invalid(
                &format!("plan.phase[{k}].name"),
                format!("the phase name `{name}` is used twice"),
            ));
        }
    }
    let find = |key: &str, name: &str| -> Result<u8, ScenarioError> {
        names
            .iter()
            .position(|n| n == name)
            .and_then(|p| u8::try_from(p).ok())
            .ok_or_else(|| {
                invalid(
                    key,
                    format!("no phase is named `{name}` (phases: {})", names.join(", ")),
                )
            })
    };
    let mut plan = Plan::<f64, MAX_PHASES>::new();
    for (k, phase) in spec.phase.iter().enumerate() {
        let base = format!("plan.phase[{k}]");
        let constant = phase.constant.to_source();
        let shape = match phase.shape {
            ShapeSpec::Lateral => Shape::Lateral { height: constant },
            ShapeSpec::Slide => Shape::Slide { pitch: constant },
            ShapeSpec::Rotate => Shape::Rotate { height: constant },
        };
        let law = build_law(&phase.law, &format!("{base}.law"), invalid)?;
        // `Phase::name` is a `&'static str` (firmware plans are consts); scenario phases keep
        // their names in `Scenario::phase_names`.
        let mut built = Phase::new(
            "scenario",
            shape,
            phase.value.to_source(),
            phase.rate.to_source(),
            law,
        );
        if phase.triggers.len() > dfmav_control::MAX_TRIGGERS {
            return Err(invalid(
                &format!("{base}.triggers"),
                format!(
                    "at most {} triggers per phase, found {}",
                    dfmav_control::MAX_TRIGGERS,
                    phase.triggers.len()
                ),
            ));
        }
        for (j, trigger) in phase.triggers.iter().enumerate() {
            let key = format!("{base}.triggers[{j}]");
            built = built.on(
                build_trigger(trigger, &key, invalid)?,
                build_next(trigger, &key, invalid, &find)?,
            );
        }
        let _ = plan.try_push(built);
    }
    let special = |field: &str, value: &Option<String>, default: u8| match value {
        Some(name) => find(&format!("plan.{field}"), name),
        None => Ok(default),
    };
    let first_of = |in_contact: bool| {
        spec.phase
            .iter()
            .position(|p| (p.shape != ShapeSpec::Lateral) == in_contact)
            .and_then(|p| u8::try_from(p).ok())
            .unwrap_or(0)
    };
    plan.start = special("start", &spec.start, 0)?;
    if spec
        .phase
        .get(usize::from(plan.start))
        .is_some_and(|p| p.shape != ShapeSpec::Lateral)
    {
        return Err(invalid(
            &format!("plan.phase[{}].shape", plan.start),
            "the start phase must be a free-flight (`lateral`) phase: every run starts in free flight".into(),
        ));
    }
    plan.recovery = special("recovery", &spec.recovery, first_of(false))?;
    plan.safe_free_flight = special("safe_free_flight", &spec.safe_free_flight, plan.recovery)?;
    plan.safe_contact = special("safe_contact", &spec.safe_contact, first_of(true))?;
    plan.docked = match &spec.docked {
        Some(name) => Some(find("plan.docked", name)?),
        None => None,
    };
    plan.min_dwell_nanos = (dwell * 1e9).round() as i64;
    plan.max_rebounds = spec.max_rebounds;
    plan.validate().map_err(|e| {
        let key = match e.phase {
            Some(p) => format!("plan.phase[{p}]"),
            None => "plan".to_owned(),
        };
        let mut message = e.to_string();
        if let dfmav_control::PlanErrorKind::SpecialShape(_) = e.kind {
            message.push_str(
                " (set `plan.recovery`, `plan.safe_free_flight`, `plan.safe_contact` and `plan.docked`)",
            );
        }
        invalid(&key, message)
    })?;
    Ok((plan, names))
}

fn build_law(
    law: &LawSpec,
    key: &str,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
) -> Result<Primitive<f64>, ScenarioError> {
    let need = |field: &str, value: Option<f64>| {
        value.ok_or_else(|| {
            invalid(
                key,
                format!("a `{:?}` law needs `{field}`", law.kind).to_lowercase(),
            )
        })
    };
    let unexpected = |field: &str, value: Option<f64>| match value {
        Some(_) => Err(invalid(
            &format!("{key}.{field}"),
            format!(
                "not used by a `{}` law",
                format!("{:?}", law.kind).to_lowercase()
            ),
        )),
        None => Ok(()),
    };
    let primitive = match law.kind {
        LawKind::Coast => {
            unexpected("gain", law.gain)?;
            unexpected("accel", law.accel)?;
            unexpected("until_rate", law.until_rate)?;
            unexpected("peak_rate", law.peak_rate)?;
            unexpected("duration", law.duration)?;
            Primitive::Coast
        }
        LawKind::Accelerate => {
            unexpected("gain", law.gain)?;
            unexpected("peak_rate", law.peak_rate)?;
            unexpected("duration", law.duration)?;
            let accel = need("accel", law.accel)?;
            finite(invalid, &format!("{key}.accel"), accel)?;
            if let Some(rate) = law.until_rate {
                finite(invalid, &format!("{key}.until_rate"), rate)?;
            }
            Primitive::Accelerate {
                accel,
                until_rate: law.until_rate,
            }
        }
        LawKind::Trapezoid => {
            unexpected("gain", law.gain)?;
            unexpected("until_rate", law.until_rate)?;
            let peak_rate = need("peak_rate", law.peak_rate)?;
            let accel = need("accel", law.accel)?;
            let duration = need("duration", law.duration)?;
            finite(invalid, &format!("{key}.peak_rate"), peak_rate)?;
            positive(invalid, &format!("{key}.accel"), accel)?;
            positive(invalid, &format!("{key}.duration"), duration)?;
            if 2.0 * peak_rate.abs() / accel > duration {
                return Err(invalid(
                    &format!("{key}.duration"),
                    format!(
                        "the ramps to {peak_rate} and back at {accel} take {:.3} s, longer than the duration {duration} s",
                        2.0 * peak_rate.abs() / accel
                    ),
                ));
            }
            Primitive::Trapezoid {
                peak_rate,
                accel,
                duration,
            }
        }
        LawKind::Exponential => {
            unexpected("accel", law.accel)?;
            unexpected("peak_rate", law.peak_rate)?;
            unexpected("duration", law.duration)?;
            let gain = need("gain", law.gain)?;
            let until_rate = need("until_rate", law.until_rate)?;
            positive(invalid, &format!("{key}.gain"), gain)?;
            if !until_rate.is_finite() || until_rate == 0.0 {
                return Err(invalid(
                    &format!("{key}.until_rate"),
                    format!("expected a finite, non-zero rate, found {until_rate}"),
                ));
            }
            Primitive::Exponential { gain, until_rate }
        }
    };
    Ok(primitive)
}

fn build_trigger(
    t: &TriggerSpec,
    key: &str,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
) -> Result<Trigger<f64>, ScenarioError> {
    let conditions = [
        t.elapsed.is_some(),
        t.at.is_some(),
        t.on.is_some(),
        t.wall_distance_below.is_some(),
        t.value_below.is_some(),
        t.value_above.is_some(),
    ];
    if conditions.iter().filter(|c| **c).count() != 1 {
        return Err(invalid(
            key,
            "give exactly one condition: `elapsed`, `at`, `on`, `wall_distance_below`, `value_below` or `value_above`".into(),
        ));
    }
    let nanos = |field: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok((v * 1e9).round() as i64)
        } else {
            Err(invalid(
                &format!("{key}.{field}"),
                format!("expected a non-negative time, found {v}"),
            ))
        }
    };
    Ok(if let Some(v) = t.elapsed {
        Trigger::Elapsed(nanos("elapsed", v)?)
    } else if let Some(v) = t.at {
        Trigger::AtTime(nanos("at", v)?)
    } else if let Some(event) = t.on {
        match event {
            EventSpec::ContactMade => Trigger::ContactMade,
            EventSpec::Docked => Trigger::Docked,
            EventSpec::Rebound => Trigger::Rebound,
            EventSpec::ContactLost => Trigger::ContactLost,
        }
    } else if let Some(v) = t.wall_distance_below {
        finite(invalid, &format!("{key}.wall_distance_below"), v)?;
        Trigger::WallDistanceBelow(v)
    } else if let Some(v) = t.value_below {
        finite(invalid, &format!("{key}.value_below"), v)?;
        Trigger::ValueBelow(v)
    } else {
        let v = t.value_above.unwrap_or(f64::NAN);
        finite(invalid, &format!("{key}.value_above"), v)?;
        Trigger::ValueAbove(v)
    })
}

fn build_next(
    t: &TriggerSpec,
    key: &str,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
    find: &dyn Fn(&str, &str) -> Result<u8, ScenarioError>,
) -> Result<Next, ScenarioError> {
    match (&t.next, t.fault) {
        (Some(name), None) => Ok(Next::Phase(find(&format!("{key}.next"), name)?)),
        (None, Some(fault)) => Ok(Next::Fault(match fault {
            FaultSpec::ContactLost => FaultKind::ContactLost,
            FaultSpec::UndockFailed => FaultKind::UndockFailed,
            FaultSpec::UnplannedContact => FaultKind::UnplannedContact,
            FaultSpec::RepeatedRebounds => FaultKind::RepeatedRebounds,
        })),
        _ => Err(invalid(
            key,
            "give exactly one of `next` (a phase name) and `fault`".into(),
        )),
    }
}

/// Turns byte offsets and key paths into line, column and key for messages.
struct Locator<'a> {
    text: &'a str,
    file: &'a Path,
}

impl Locator<'_> {
    fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
        (line, column)
    }

    fn error(&self, span: Option<Range<usize>>, key: String, message: String) -> ScenarioError {
        let (line, column) = span.map_or((0, 0), |s| self.line_column(s.start));
        ScenarioError {
            file: self.file.to_path_buf(),
            line,
            column,
            key,
            message,
        }
    }

    fn toml_error(&self, error: &toml::de::Error, table: Option<&DeTable<'_>>) -> ScenarioError {
        let span = error.span();
        let key = match (table, &span) {
            (Some(table), Some(span)) => key_at(table, span.start, String::new()),
            _ => String::new(),
        };
        let message = error.message().trim().to_owned();
        self.error(span, key, message)
    }

    fn at_key(&self, table: &DeTable<'_>, key: &str, message: String) -> ScenarioError {
        self.error(span_of(table, key), key.to_owned(), message)
    }
}

/// The deepest key path whose key or value contains `offset`.
fn key_at(table: &DeTable<'_>, offset: usize, prefix: String) -> String {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        if key.span().contains(&offset) {
            return path;
        }
        let span = value.span();
        let within = span.contains(&offset) || (span.is_empty() && span.start == offset);
        match value.get_ref() {
            DeValue::Table(inner) => {
                let deeper = key_at(inner, offset, path.clone());
                if deeper != path || within {
                    return deeper;
                }
            }
            DeValue::Array(items) => {
                for (k, item) in items.iter().enumerate() {
                    let indexed = format!("{path}[{k}]");
                    if let DeValue::Table(inner) = item.get_ref() {
                        let deeper = key_at(inner, offset, indexed.clone());
                        if deeper != indexed || item.span().contains(&offset) {
                            return deeper;
                        }
                    } else if item.span().contains(&offset) {
                        return indexed;
                    }
                }
                if within {
                    return path;
                }
            }
            _ if within => return path,
            _ => {}
        }
    }
    prefix
}

/// The span of the value at a key path (`a.b[2].c`), or of its deepest existing ancestor.
fn span_of(table: &DeTable<'_>, key: &str) -> Option<Range<usize>> {
    let mut current: &DeTable<'_> = table;
    let mut best: Option<Range<usize>> = None;
    for part in key.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((name, rest)) => (name, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let Some((found_key, value)) = current.get_key_value(name) else {
            return best;
        };
        let value: &Spanned<DeValue<'_>> = value;
        best = Some(found_key.span());
        let value = match (value.get_ref(), index) {
            (DeValue::Array(items), Some(i)) => match items.get(i) {
                Some(item) => {
                    best = Some(item.span());
                    item
                }
                None => return best,
            },
            _ => value,
        };
        match value.get_ref() {
            DeValue::Table(inner) => current = inner,
            _ => return Some(value.span()),
        }
    }
    best
}
