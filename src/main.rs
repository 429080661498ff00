//! The `dfmav` command-line interface.
fn main() {}
