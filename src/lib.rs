//! The `dfmav` umbrella package: the CLI's commands ([`cli`]).

pub mod cli;

pub use cli::{RunArgs, check_command, recover_command, run_command};
