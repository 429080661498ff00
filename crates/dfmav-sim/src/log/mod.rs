//! MCAP logs for Foxglove, and the live view.
//!
//! Every message is protobuf, encoded by the Foxglove SDK: the well-known schemas
//! (`foxglove.FrameTransform`, `foxglove.SceneUpdate`) and their encoders come from the SDK,
//! and the log's own messages ([`messages`]) derive theirs. The file is written with the
//! `mcap` crate (chunked, lz4, summary and indexes) on its own thread. The channels are a
//! table ([`channels`]).
//!
//! Log time is simulation time in nanoseconds. The scenario text, its overrides and hash, the
//! fidelity and the program version are stored in a metadata record named `dfmav`.

mod background;
pub mod channels;
pub mod live;
pub mod messages;
mod writer;

pub use background::LogRecorder;
pub use channels::Channel;
pub use live::{DEFAULT_ADDRESS, LiveServer};
pub use writer::{CHUNK_SIZE, LogInfo, McapLog, frame_transform, stamp, vehicle_scene, wall_scene};
