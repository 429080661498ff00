//! [`McapLog`]: the MCAP file, written with the `mcap` crate (chunked, lz4, with summary and
//! indexes) from messages already encoded with the Foxglove SDK's encoders.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use dfmav_model::{ArmAngle, Params};
use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, KeyValuePair, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use super::channels::{Channel, SCENE_WALL, Typed};
use dfmav_sim::SimError;

/// What a log records about its run, in the `dfmav` metadata record.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LogInfo {
    /// The scenario's name.
    pub name: String,
    /// The scenario file.
    pub file: String,
    /// Its text.
    pub scenario: String,
    /// The `--set` arguments, one per line.
    pub overrides: String,
    /// `dfmav_scenario::Scenario::hash`.
    pub hash: String,
    /// `paper` or `rigid`.
    pub fidelity: String,
    /// `translational` or `paper`.
    pub rebound: String,
    /// Run length, s.
    pub duration: String,
}

/// The MCAP chunk size, bytes (uncompressed): a killed run loses at most the last chunk's
/// messages unless `dfmav log recover` salvages them.
pub const CHUNK_SIZE: u64 = 1 << 20;

/// An MCAP log.
pub struct McapLog<W: Write + Seek> {
    writer: Writer<W>,
    ids: [u16; Channel::ALL.len()],
    sequence: [u32; Channel::ALL.len()],
    buffer: Vec<u8>,
}

fn mcap_error(context: &str) -> impl Fn(mcap::McapError) -> SimError + '_ {
    move |e| SimError::Log(format!("{context}: {e}"))
}

/// A timestamp from simulation nanoseconds.
#[must_use]
pub fn stamp(nanos: u64) -> Timestamp {
    let sec = u32::try_from(nanos / 1_000_000_000).unwrap_or(u32::MAX);
    // `nanos % 1e9` is below 1e9 and fits.
    Timestamp::new(sec, u32::try_from(nanos % 1_000_000_000).unwrap_or(0))
}

fn vector(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

fn identity() -> Option<Quaternion> {
    Some(Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// The vehicle's scene, frame-locked to `body`: the duct, and `P_V1` in red. The duct is blue
/// in free flight and orange in contact.
#[must_use]
pub fn vehicle_scene(params: &Params<f64>, nanos: u64, in_contact: bool) -> SceneUpdate {
    // P_V1 in the body frame: l_V at gamma_M below the body x axis (SPEC 1).
    let arm = ArmAngle::at(params, 0.0);
    let (half_width, depth) = (params.arm_length * arm.cos, params.arm_length * arm.sin);
    let duct = if in_contact {
        color(0.9, 0.45, 0.1, 0.9)
    } else {
        color(0.2, 0.5, 0.9, 0.9)
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(stamp(nanos)),
            frame_id: "body".to_owned(),
            id: "vehicle".to_owned(),
            frame_locked: true,
            metadata: vec![KeyValuePair {
                key: "mode".to_owned(),
                value: if in_contact { "VI" } else { "FF" }.to_owned(),
            }],
            spheres: vec![SpherePrimitive {
                pose: Some(Pose {
                    position: vector(half_width, 0.0, -depth),
                    orientation: identity(),
                }),
                size: vector(0.06, 0.06, 0.06),
                color: color(1.0, 0.1, 0.1, 1.0),
            }],
            cylinders: vec![CylinderPrimitive {
                pose: Some(Pose {
                    position: vector(0.0, 0.0, 0.0),
                    orientation: identity(),
                }),
                size: vector(2.0 * half_width, 2.0 * half_width, depth),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: duct,
            }],
            ..SceneEntity::default()
        }],
    }
}

/// The wall: a grey slab whose face is at `alpha_bar`.
#[must_use]
pub fn wall_scene(params: &Params<f64>) -> SceneUpdate {
    let thickness = 0.1;
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(stamp(0)),
            frame_id: "world".to_owned(),
            id: "wall".to_owned(),
            cubes: vec![CubePrimitive {
                pose: Some(Pose {
                    position: vector(params.wall_position + thickness / 2.0, 0.0, 2.5),
                    orientation: identity(),
                }),
                size: vector(thickness, 3.0, 5.0),
                color: color(0.6, 0.6, 0.65, 0.8),
            }],
            ..SceneEntity::default()
        }],
    }
}

/// `/tf`: world -> body.
#[must_use]
pub fn frame_transform(nanos: u64, x: f64, z: f64, theta: f64) -> FrameTransform {
    // A positive pitch tilts the thrust (body up) towards +x: a rotation about +y.
    let (sin, cos) = (0.5 * theta).sin_cos();
    FrameTransform {
        timestamp: Some(stamp(nanos)),
        parent_frame_id: "world".to_owned(),
        child_frame_id: "body".to_owned(),
        translation: vector(x, 0.0, z),
        rotation: Some(Quaternion {
            x: 0.0,
            y: sin,
            z: 0.0,
            w: cos,
        }),
    }
}

impl<W: Write + Seek> McapLog<W> {
    /// A log writing to `w`: header, schemas, channels, the `dfmav` metadata and the wall.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn new(
        w: W,
        params: &Params<f64>,
        info: &LogInfo,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, SimError> {
        let options = WriteOptions::new()
            .profile("")
            .library(format!("dfmav {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(1)
            // One compression thread: the output is then a function of the input alone.
            .compression_threads(0)
            .chunk_size(Some(CHUNK_SIZE));
        let mut writer = options
            .create(w)
            .map_err(mcap_error("cannot start the MCAP file"))?;
        let mut ids = [0u16; Channel::ALL.len()];
        for (slot, channel) in ids.iter_mut().zip(Channel::ALL) {
            let schema = channel
                .schema()
                .ok_or_else(|| SimError::Log(format!("{} has no schema", channel.topic())))?;
            let schema_id = writer
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(mcap_error("cannot add a schema"))?;
            *slot = writer
                .add_channel(
                    schema_id,
                    channel.topic(),
                    &channel.message_encoding(),
                    &BTreeMap::new(),
                )
                .map_err(mcap_error("cannot add a channel"))?;
        }
        let mut metadata = BTreeMap::new();
        for (key, value) in [
            ("program", "dfmav"),
            ("version", env!("CARGO_PKG_VERSION")),
            ("name", &info.name),
            ("file", &info.file),
            ("scenario", &info.scenario),
            ("overrides", &info.overrides),
            ("hash", &info.hash),
            ("fidelity", &info.fidelity),
            ("rebound", &info.rebound),
            ("duration", &info.duration),
        ] {
            metadata.insert(key.to_owned(), value.to_owned());
        }
        writer
            .write_metadata(&Metadata {
                name: "dfmav".to_owned(),
                metadata,
            })
            .map_err(mcap_error("cannot write the metadata"))?;
        let mut log = Self {
            writer,
            ids,
            sequence: [0; Channel::ALL.len()],
            buffer: Vec::with_capacity(4096),
        };
        log.write(SCENE_WALL, 0, &wall_scene(params))?;
        Ok(log)
    }

    /// Encodes and writes one message.
    ///
    /// # Errors
    /// Encoding or MCAP errors.
    pub fn write<M: Encode>(
        &mut self,
        to: Typed<M>,
        nanos: u64,
        message: &M,
    ) -> Result<(), SimError> {
        let mut buffer = std::mem::take(&mut self.buffer);
        buffer.clear();
        message
            .encode(&mut buffer)
            .map_err(|e| SimError::Log(format!("cannot encode a message: {e}")))?;
        let written = self.write_encoded(to.channel, nanos, &buffer);
        self.buffer = buffer;
        written
    }

    /// Writes one message already encoded for `channel`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn write_encoded(
        &mut self,
        channel: Channel,
        nanos: u64,
        data: &[u8],
    ) -> Result<(), SimError> {
        let index = channel.index();
        let (Some(&channel_id), Some(sequence)) =
            (self.ids.get(index), self.sequence.get_mut(index))
        else {
            return Err(SimError::Log(format!("no channel {}", channel.topic())));
        };
        *sequence = sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: *sequence,
                    log_time: nanos,
                    publish_time: nanos,
                },
                data,
            )
            .map_err(mcap_error("cannot write a message"))
    }

    /// Writes the summary and indexes and flushes. Call it: the writer's `Drop` would discard
    /// its error.
    ///
    /// # Errors
    /// I/O or MCAP errors.
    pub fn finish(mut self) -> Result<W, SimError> {
        self.writer
            .finish()
            .map_err(mcap_error("cannot finish the MCAP file"))?;
        let mut inner = self.writer.into_inner();
        inner
            .flush()
            .map_err(|e| SimError::Log(format!("cannot flush the MCAP file: {e}")))?;
        Ok(inner)
    }
}
