//! The dfmav simulator.
