//! What a log keeps: the decimation of each channel and the chunk compression (the scenario's
//! `run.log_*` keys convert into these; the defaults are this crate's).

use serde::{Deserialize, Serialize};

/// The compression of the log's chunks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogCompression {
    /// Uncompressed chunks (the default: the only choice that keeps a logged run within 2.2x
    /// the unlogged one, `BENCHMARKS.md`). 12.8 MB for the paper run.
    #[default]
    None,
    /// lz4 frames: 7.3 MB for the paper run, at about 2.8x the unlogged run's time.
    Lz4,
    /// zstd level 1: the smallest, and the slowest to write.
    Zstd,
}

impl LogCompression {
    /// The `mcap` crate's setting.
    #[must_use]
    pub fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::None => None,
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::Zstd => Some(mcap::Compression::Zstd),
        }
    }
}

/// What the log keeps, in controller ticks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogSettings {
    /// `/dfmav/state` every this many ticks (1: every tick).
    pub every: u32,
    /// `/tf` every this many ticks.
    pub view_every: u32,
    /// `/dfmav/supervisor` every this many ticks (and at phase changes).
    pub status_every: u32,
    /// The vehicle's scene every this many ticks (and at mode changes).
    pub scene_every: u32,
    /// Chunk compression.
    pub compression: LogCompression,
    /// `/dfmav/estimate` beside every `/dfmav/state` (a flight computer that estimates its
    /// state: `[sensors] kind = "imu"`).
    pub estimate: bool,
}

impl Default for LogSettings {
    /// Every state, the view and the supervisor at 50 Hz of a 1 kHz tick, the scene at 1 Hz,
    /// uncompressed.
    fn default() -> Self {
        Self {
            every: 1,
            view_every: 20,
            status_every: 20,
            scene_every: 1000,
            compression: LogCompression::None,
            estimate: false,
        }
    }
}
