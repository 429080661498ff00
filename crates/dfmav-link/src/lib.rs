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

mod canonical;
mod error;
mod frame;
mod framing;
mod hash;
pub mod param;
mod precision;
mod server;
mod sign;
pub mod upload;
mod wire;

/// The precision is the controller's ([`dfmav_control::Precision`]); re-exported for the
/// wire's users.
pub use dfmav_control::Precision;
pub use error::{DecodeError, EncodeError};
pub use frame::{
    ActuatorMessage, ENTERED_LEN, Frame, Hello, HelloReply, Kind, MAGIC, MAX_FRAME_LEN,
    MAX_WIRE_LEN, ParamOp, ParamReply, ParamRequest, ParamStatus, Received, Refusal, SensorMessage,
    UploadAck, UploadMessage, UploadStatus, VERSION, estimate_frame_size, frame_size,
    sensor_frame_size,
};
pub use framing::{FrameReader, decode, decode_with, encode, encode_signed};
pub use hash::{Fnv1a, parameter_hash, plan_hash};
pub use precision::{WireReal, narrow_frame, widen_command, widen_estimate, widen_telemetry};
pub use server::{ByteIo, Poll, Server, ServerStats};
pub use sign::{KEY_LEN, LinkKey, SIGNATURE_LEN, SIGNED, Signature, Signer};
pub use upload::{Text, UploadError};
