//! The `dfmav` umbrella package: the CLI's commands ([`cli`]).

pub mod cli;
pub mod common;
pub mod hil_cli;
pub mod info_cli;
pub mod plot;
pub mod sweep_cli;

pub use cli::{RunArgs, check_command, recover_command, run_command};
pub use hil_cli::{FcArgs, HilArgs, ParamArgs, fc_command, param_command};
pub use info_cli::info_command;
pub use sweep_cli::{SweepArgs, merge_command, sweep_command};
