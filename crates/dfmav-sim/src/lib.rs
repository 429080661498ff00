#![doc = include_str!("../README.md")]

pub mod config;
pub mod error;
pub mod inertial;
pub mod integrator;
pub mod onboard;
pub mod plant;
pub mod record;
pub mod remote;
pub mod rng;
pub mod sensing;
pub mod sim;
pub mod summary;

pub use config::{MAX_PHASES, SimConfig};
pub use error::SimError;
pub use record::{Both, NoRecorder, Outcome, Recorder, Signal, SimEvent, Termination, TickSample};
pub use remote::{
    LinkEvent, LinkEventKind, LinkFailure, LinkStats, MAX_LINK_EVENTS_PER_SECOND, RemoteComputer,
    UploadStats,
};
pub use sim::{Controller, Progress, Simulation};
pub use summary::{Summary, SummaryBuilder};
