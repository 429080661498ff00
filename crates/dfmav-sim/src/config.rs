//! What a run needs, already validated: the bottom floor every other crate builds on (the
//! scenario files convert into it, the loop runs it).

use dfmav_control::{
    Config, ContactGains, EstimatorConfig, FreeFlightGains, MeasurementLimits, Plan,
};
use dfmav_link::Precision;
use dfmav_model::{Fidelity, Intervals, Params, ReboundModel, State};

use crate::plant::ZenoSettings;
use crate::sensing::{ActuatorSettings, SensorSettings, WindSettings};

/// Capacity of plans built from scenario files.
pub const MAX_PHASES: usize = 32;

/// Everything a run needs, already validated (`dfmav-scenario` converts scenario files into it).
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// The true vehicle, wall and impact parameters: the plant's, never the controller's
    /// (SPEC 13).
    pub truth: Params<f64>,
    /// The nominal parameters: what the controller assumes.
    pub nominal: Params<f64>,
    /// Where the controller is told the true wall, compliance and mass may lie.
    pub intervals: Intervals<f64>,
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
    /// The sensor latency the flight computer compensates, ticks
    /// ([`dfmav_control::Config::latency_ticks`]).
    pub latency_ticks: u32,
    /// The flight computer's state estimator (`[sensors] kind = "imu"`).
    pub estimator: Option<EstimatorConfig<f64>>,
    /// The plan.
    pub plan: Plan<f64, MAX_PHASES>,
    /// The flight computer's float precision (`run.controller_precision`). `F32` runs the
    /// flight computer on the configuration rounded to `f32` ([`dfmav_control::Config::cast`]),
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
    /// `f64`; [`dfmav_control::Config::cast`] rounds it to the controller's precision.
    #[must_use]
    pub fn controller_config(&self) -> Config<f64, MAX_PHASES> {
        Config {
            params: self.nominal,
            intervals: self.intervals,
            free_flight: self.free_flight,
            contact: self.contact,
            plan: self.plan,
            period_nanos: self.tick_nanos,
            limits: self.limits,
            latency_ticks: self.latency_ticks,
            estimator: self.estimator,
        }
    }
}
