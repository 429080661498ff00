//! The dfmav simulator: the hybrid plant of a ducted-fan MAV docking with a wall, integrated by
//! fixed-step RK4 with impacts located inside the step, run around the real `dfmav-control`
//! flight computer through sensor and actuator models, configured by scenario files and logged
//! to MCAP for Foxglove.
//!
//! ```no_run
//! let scenario = dfmav_sim::scenario::load("scenarios/paper_dock_undock.toml".as_ref()).unwrap();
//! let report = dfmav_sim::run(&scenario, None).unwrap();
//! print!("{}", report.summary.timeline());
//! ```

pub mod error;
pub mod hil;
pub mod integrator;
pub mod link;
pub mod log;
pub mod output;
pub mod plant;
pub mod precision;
pub mod recover;
pub mod review;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod summary;
pub mod sweep;

pub use error::{ScenarioError, SimError};
pub use run::{RunOptions, RunReport, run, run_recorded, run_with};
pub use scenario::Scenario;
pub use sim::{
    Controller, Outcome, Recorder, Signal, SimConfig, SimEvent, Simulation, Termination,
};
pub use summary::{Summary, SummaryBuilder};
