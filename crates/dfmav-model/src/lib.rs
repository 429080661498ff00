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

mod attitude;
mod contact;
mod free_flight;
mod impact;
mod intervals;
mod mat2;
pub mod math32;
mod params;
mod real;
mod reference;
mod state;

pub use attitude::{Attitude, Vehicle};
pub use contact::{
    ActuatorArms, ContactFault, ContactFlow, ContactPlant, Fidelity, actuator_matrix,
    contact_design, contact_plant, coulomb_direction, design_drift, inertia_matrix,
    inputs_from_virtual, thrust_and_lift_from_virtual, virtual_inputs,
};
pub use free_flight::{free_flight_design, free_flight_plant, lateral_force};
pub use impact::{
    ImpactKind, ReboundMap, ReboundModel, Restitution, deformation, dock_reset, impact_guard,
    inelastic_threshold, min_deformation, pendulum_rate, rebound_reset, restitution,
};
pub use intervals::{
    DEFAULT_COMPLIANCE_SPREAD, DEFAULT_MASS_SPREAD, DEFAULT_WALL_HALF_WIDTH, INTERVAL_NAMES,
    INTERVAL_VALUES, Interval, IntervalError, IntervalErrorKind, Intervals,
};
pub use mat2::{Mat2, Vec2};
pub use params::{
    PARAM_COUNT, PARAM_NAMES, ParamError, ParamErrorKind, Params, SETTLING_BAND, settling_time,
};
pub use real::Real;
pub use reference::{
    ContactReference, ContactShape, FreeFlightReference, TimeLawSample, contact_reference,
    free_flight_reference,
};
pub use state::{ArmAngle, ContactState, Disturbance, Input, Pitch, STATE_NAMES, State};
