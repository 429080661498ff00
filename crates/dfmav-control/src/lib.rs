#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core
)]

#[macro_use]
mod fields;
pub mod approach;
mod cast;
mod computer;
mod estimator;
mod fault;
mod ff;
mod paper_plan;
mod plan;
mod predictor;
pub mod supervisor;
mod time_law;
mod vi;

pub use approach::{
    ApproachDesign, ApproachSpec, DesignError, MAX_REDOCK_CONTACTS, REDOCK_GRID,
    REDOCK_MAX_REBOUNDS, ROBUST_PHASES, RedockDesign, SLOW_ROTATION, TILT_BAND, creep,
    design_approach, design_redock, level, press, robust_phase, robust_plan, tilt,
};
pub use cast::Precision;
pub use computer::{
    ActuatorCommand, Config, ConfigError, EstimateReport, FlightComputer, ImuSample,
    MeasurementLimits, Mode, PositionFix, SensorFrame, Telemetry,
};
pub use estimator::{
    Ekf, Estimate, EstimateStatus, Estimator, EstimatorConfig, EstimatorTelemetry, FUSION_TICKS,
    MAX_FIX_LATENCY_TICKS,
};
pub use fault::{FaultFlags, FaultKind};
pub use ff::{
    FreeFlightGains, FreeFlightOutput, FreeFlightRecipe, free_flight_control, saturation,
};
pub use paper_plan::{PAPER_PHASES, PAPER_PLAN_F32, PAPER_PLAN_F64, PaperPlan, phase};
pub use plan::DEFAULT_MAX_JERK;
pub use plan::{
    Goal, MAX_TRIGGERS, Next, PHASE_NAMES, Phase, PhaseId, Plan, PlanError, PlanErrorKind, Shape,
    Source, Trigger, known_phase_name,
};
pub use predictor::{LatencyPredictor, MAX_LATENCY_TICKS};
pub use supervisor::{MAX_OVERRUN, MAX_TOWARDS_WALL_NANOS, Supervisor};
pub use time_law::{Primitive, TimeLaw};
pub use vi::{ContactGains, ContactOutput, contact_control};
