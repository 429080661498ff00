#![doc = include_str!("../README.md")]

mod background;
pub mod channels;
pub mod live;
pub mod mcap_read;
pub mod messages;
pub mod output;
pub mod recover;
mod resync;
pub mod review;
pub mod settings;
mod writer;

pub use background::LogRecorder;
pub use channels::Channel;
pub use live::{DEFAULT_ADDRESS, LiveServer};
pub use settings::{LogCompression, LogSettings};
pub use writer::{CHUNK_SIZE, LogInfo, McapLog, frame_transform, stamp, vehicle_scene, wall_scene};
