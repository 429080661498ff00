//! The serde types of a scenario file, one per table, with `deny_unknown_fields`. Their
//! defaults come from the crates that own them: the vehicle from [`Params::paper`], the gains
//! from [`FreeFlightRecipe::standard`] and [`ContactGains::standard`], the limits from
//! [`MeasurementLimits::default`], the initial state from [`State::paper_initial`], the Zeno
//! guard from [`ZenoSettings::default`]. The ranges every number must lie in are in
//! [`super::ranges`].

use std::fmt;

use dfmav_control::{ContactGains, FreeFlightRecipe, MeasurementLimits};
use dfmav_link::Precision;
use dfmav_model::{
    DEFAULT_COMPLIANCE_SPREAD, DEFAULT_MASS_SPREAD, Fidelity, Params, ReboundModel, State,
};
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize};

pub use dfmav_log::LogCompression;
use dfmav_log::LogSettings;
use dfmav_sim::plant::ZenoSettings;
use dfmav_sim::sensing::{ActuatorSettings, SensorSettings, WindSettings};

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
    /// `/dfmav/state` (state, reference, command, contact) every this many ticks. Default 1:
    /// every tick. Events are always logged, exactly.
    pub log_every: u32,
    /// The 3D view (`/tf`) every this many ticks. Default 20 (50 Hz at a 1 ms tick): it is
    /// for display.
    pub view_every: u32,
    /// The supervisor status (`/dfmav/supervisor`) every this many ticks, and at every phase
    /// change. Default 20: it is for display (phase changes and faults are events).
    pub status_every: u32,
    /// The vehicle's scene (3D) is re-sent every this many ticks, and at every mode change
    /// (it follows `/tf` in between). Default 1000 (1 Hz).
    pub scene_every: u32,
    /// Compression of the log's chunks: `"none"` (default), `"lz4"` or `"zstd"`.
    pub log_compression: LogCompression,
    /// The flight computer's float precision: `"f64"` (default) or `"f32"` (what firmware on a
    /// single-precision FPU runs; see `docs/hil.md`).
    pub controller_precision: Precision,
}

impl Default for RunSpec {
    fn default() -> Self {
        let log = LogSettings::default();
        Self {
            duration: 45.0,
            step: 0.001,
            tick: 0.001,
            fidelity: Fidelity::Paper,
            rebound: ReboundModel::Translational,
            seed: 0,
            log_every: log.every,
            view_every: log.view_every,
            status_every: log.status_every,
            scene_every: log.scene_every,
            log_compression: log.compression,
            controller_precision: Precision::F64,
        }
    }
}

/// The `[initial]` table: the initial free-flight state, its keys the state's own
/// ([`dfmav_model::STATE_NAMES`]). A key left out keeps its value of [`State::paper_initial`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "State<Option<f64>>", into = "State<f64>")]
pub struct InitialSpec(pub State<f64>);

impl From<State<Option<f64>>> for InitialSpec {
    fn from(given: State<Option<f64>>) -> Self {
        let mut values = State::paper_initial().to_array();
        for (value, given) in values.iter_mut().zip(given.to_array()) {
            if let Some(given) = given {
                *value = given;
            }
        }
        Self(State::from_array(values))
    }
}

impl From<InitialSpec> for State<f64> {
    fn from(spec: InitialSpec) -> Self {
        spec.0
    }
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self(State::paper_initial())
    }
}

/// `[controller.free_flight]`: the recipe of SPEC 8 ([`FreeFlightRecipe`]), with optional
/// explicit overrides of the derived gains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FreeFlightSpec {
    /// `eps` of the recipe.
    pub eps: f64,
    /// `K_P`.
    pub attitude_gain: f64,
    /// `K_D`, s.
    pub attitude_rate_weight: f64,
    /// `l` of the recipe.
    pub l: f64,
    /// `lambda_1*`, m/s.
    pub position_level: f64,
    /// `k_1 = k_2`.
    pub vertical_gain: f64,
    /// Overrides `lambda_2`.
    pub velocity_level: Option<f64>,
    /// Overrides `K_1`.
    pub position_gain: Option<f64>,
    /// Overrides `K_2`.
    pub velocity_gain: Option<f64>,
}

impl From<FreeFlightRecipe<f64>> for FreeFlightSpec {
    fn from(r: FreeFlightRecipe<f64>) -> Self {
        let FreeFlightRecipe {
            eps,
            attitude_gain,
            attitude_rate_weight,
            l,
            position_level,
            vertical_gain,
        } = r;
        Self {
            eps,
            attitude_gain,
            attitude_rate_weight,
            l,
            position_level,
            vertical_gain,
            velocity_level: None,
            position_gain: None,
            velocity_gain: None,
        }
    }
}

impl Default for FreeFlightSpec {
    fn default() -> Self {
        FreeFlightRecipe::standard().into()
    }
}

/// `[controller.contact]`: [`ContactGains`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactSpec {
    /// `K_P`, 1/s^2.
    pub stiffness: f64,
    /// `K_D`, s.
    pub rate_weight: f64,
    /// Geometry margin, rad.
    pub pitch_margin: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        let ContactGains {
            stiffness,
            rate_weight,
            pitch_margin,
        } = ContactGains::standard();
        Self {
            stiffness,
            rate_weight,
            pitch_margin,
        }
    }
}

/// `[controller.estimator]`: what the flight computer's estimator is told of its sensors and
/// its tuning (`kind = "imu"`); each key absent keeps the default parts' figure
/// ([`dfmav_control::EstimatorConfig::standard`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorSpec {
    /// Gyro white noise density, rad/s/sqrt(Hz).
    pub gyro_noise: Option<f64>,
    /// Accelerometer white noise density, m/s^2/sqrt(Hz).
    pub accel_noise: Option<f64>,
    /// Gyro bias random walk, rad/s/sqrt(s).
    pub gyro_bias_walk: Option<f64>,
    /// Accelerometer bias random walk, m/s^2/sqrt(s).
    pub accel_bias_walk: Option<f64>,
    /// Accelerometer saturation, m/s^2.
    pub accel_range: Option<f64>,
    /// A fix's `x` and `z` standard deviation, m.
    pub fix_position_noise: Option<f64>,
    /// A fix's `theta` standard deviation, rad.
    pub fix_pitch_noise: Option<f64>,
    /// Innovation gate, standard deviations.
    pub gate: Option<f64>,
    /// Fixes rejected in a row that mean divergence.
    pub max_rejections: Option<u32>,
}

/// `[controller.limits]`: measurement plausibility ([`MeasurementLimits`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsSpec {
    /// m.
    pub position: f64,
    /// m/s.
    pub speed: f64,
    /// rad.
    pub pitch: f64,
    /// rad/s.
    pub pitch_rate: f64,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        let MeasurementLimits {
            position,
            speed,
            pitch,
            pitch_rate,
        } = MeasurementLimits::default();
        Self {
            position,
            speed,
            pitch,
            pitch_rate,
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
    /// The sensor latency the flight computer compensates by prediction, ticks. Absent: the
    /// sensors' own `sensors.latency_ticks` (the computer knows its sensors); 0: none.
    pub latency_ticks: Option<u32>,
    /// The estimator (`[sensors] kind = "imu"`).
    pub estimator: EstimatorSpec,
}

/// `[impact]`: the Zeno guard ([`ZenoSettings`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImpactSpec {
    /// `zeno_n`.
    pub zeno_impacts: u32,
    /// `zeno_window`, s.
    pub zeno_window: f64,
    /// `v_rest`, m/s.
    pub rest_speed: f64,
}

impl Default for ImpactSpec {
    fn default() -> Self {
        let z = ZenoSettings::default();
        Self {
            zeno_impacts: u32::try_from(z.impacts).unwrap_or(u32::MAX),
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

impl LawKind {
    /// The name used in files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Coast => "coast",
            Self::Accelerate => "accelerate",
            Self::Trapezoid => "trapezoid",
            Self::Exponential => "exponential",
        }
    }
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
    /// The goal phase (SPEC 13): the run reaches its goal when it first enters it. Default:
    /// none, the goal is to fly the duration without a fault. The built-in plans have theirs
    /// (a release, then `depart`).
    pub goal: Option<String>,
    /// `builtin = "robust"` only: the designed approach's requirements.
    pub approach: Option<ApproachKeys>,
    /// Minimum dwell before an `at` trigger, s. Default 2 (SPEC 9).
    pub min_dwell: f64,
    /// Rebounds in a row that raise a fault. Default: a built-in plan's own (8: a first attempt,
    /// a re-hit before the recovery is clear and the redock's contacts), 3 for a custom plan.
    pub max_rebounds: Option<u8>,
    /// The time laws' jerk limit outside `rotate` phases, m/s^3 (SPEC 13: bumpless laws).
    /// Default 10; 0 gives the paper's laws, whose acceleration steps.
    pub max_jerk: f64,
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
            goal: None,
            approach: None,
            min_dwell: 2.0,
            max_rebounds: None,
            max_jerk: dfmav_control::DEFAULT_MAX_JERK,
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
    /// The redock's push towards the wall after a rebound, m/s^2. Default 0.5.
    pub redock_accel: Option<f64>,
    /// The redock's creep rate, its first contact's speed, m/s. Default 0.05.
    pub redock_rate: Option<f64>,
    /// The largest restitution the redock is designed for, in (0, 1). Default 0.7.
    pub redock_restitution: Option<f64>,
}

/// `[uncertainty]`: where the controller is told the true wall, compliance and mass may lie
/// (SPEC 13, `dfmav_model::Intervals`). The wall's ends are positions; the others are relative
/// half-widths around the nominal value (`0.5` is `nominal * [0.5, 1.5]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UncertaintySpec {
    /// `alpha_L`, m. Default: `nominal.wall_position - 0.1`.
    pub wall_lower: Option<f64>,
    /// `alpha_U`, m. Default: `nominal.wall_position + 0.1`.
    pub wall_upper: Option<f64>,
    /// Relative half-width of the impact stiffness `k_e`. Default 0.5.
    pub impact_stiffness_spread: f64,
    /// Relative half-width of the impact damping `k_d`. Default 0.5.
    pub impact_damping_spread: f64,
    /// Relative half-width of the mass. Default 0.1.
    pub mass_spread: f64,
}

impl Default for UncertaintySpec {
    fn default() -> Self {
        Self {
            wall_lower: None,
            wall_upper: None,
            impact_stiffness_spread: DEFAULT_COMPLIANCE_SPREAD,
            impact_damping_spread: DEFAULT_COMPLIANCE_SPREAD,
            mass_spread: DEFAULT_MASS_SPREAD,
        }
    }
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
    /// The true vehicle, wall and impact parameters, the plant's (`dfmav_model::Params` field
    /// names). Defaults: [`Params::paper`].
    pub vehicle: Params<f64>,
    /// `[nominal]`: the values the controller assumes, the keys of `[vehicle]`. A key left out
    /// takes the true value (a derived one is derived again from the nominal values).
    pub nominal: Params<Option<f64>>,
    /// `[uncertainty]`: the controller's intervals around its nominal values.
    pub uncertainty: UncertaintySpec,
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
