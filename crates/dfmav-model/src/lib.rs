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

mod contact;
mod free_flight;
mod impact;
mod mat2;
pub mod math32;
mod params;
mod real;
mod reference;
mod state;

pub use contact::{
    ActuatorArms, ContactFault, ContactFlow, ContactPlant, Fidelity, actuator_matrix,
    contact_design, contact_plant, coulomb_direction, design_drift, inertia_matrix,
    inputs_from_virtual, inputs_from_virtual_at, thrust_and_lift_from_virtual,
    thrust_and_lift_from_virtual_at, virtual_inputs,
};
pub use free_flight::{
    free_flight_design, free_flight_plant, free_flight_plant_at, lateral_force, lateral_force_at,
};
pub use impact::{
    ImpactKind, ReboundMap, ReboundModel, Restitution, deformation, dock_reset, impact_guard,
    impact_guard_at, inelastic_threshold, min_deformation, pendulum_rate, rebound_reset,
    restitution,
};
pub use mat2::{Mat2, Vec2};
pub use params::{
    PARAM_COUNT, PARAM_NAMES, ParamError, ParamErrorKind, Params, SETTLING_BAND, settling_time,
};
pub use real::Real;
pub use reference::{
    ContactReference, ContactShape, FreeFlightReference, TimeLawSample, contact_reference,
    contact_reference_at, free_flight_reference,
};
pub use state::{ArmAngle, ContactState, Disturbance, Input, Pitch, STATE_NAMES, State};
