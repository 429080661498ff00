//! MCAP logs for Foxglove: chunked, zstd-compressed, with summary and indexes, JSON messages
//! with `jsonschema` schemas, `/tf` and `/scene/*` in Foxglove's well-known schemas.
//!
//! Log time is simulation time in nanoseconds. The scenario text and the program version are
//! stored in a metadata record named `dfmav`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use dfmav_model::{ArmAngle, ImpactKind, Params};
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::Serialize;
use serde_json::json;

use crate::SimError;
use crate::plant::PlantEvent;
use crate::sim::{Recorder, SimEvent, TickSample};

/// Topic names.
pub mod topic {
    /// True and measured state.
    pub const STATE: &str = "/dfmav/state";
    /// References `xi*`, `u*` and the time law.
    pub const REFERENCE: &str = "/dfmav/reference";
    /// The command and the applied input.
    pub const COMMAND: &str = "/dfmav/command";
    /// Mode, `alpha_V`, `F_X`, `N`.
    pub const CONTACT: &str = "/dfmav/contact";
    /// Phase, time law, faults.
    pub const SUPERVISOR: &str = "/dfmav/supervisor";
    /// Impacts, rests, releases, mode switches, phase changes, faults, termination.
    pub const EVENTS: &str = "/dfmav/events";
    /// `foxglove.FrameTransform` world -> body.
    pub const TF: &str = "/tf";
    /// `foxglove.SceneUpdate` of the vehicle.
    pub const SCENE_VEHICLE: &str = "/scene/vehicle";
    /// `foxglove.SceneUpdate` of the wall.
    pub const SCENE_WALL: &str = "/scene/wall";
}

/// Every topic, in channel order.
pub const TOPICS: [&str; 9] = [
    topic::STATE,
    topic::REFERENCE,
    topic::COMMAND,
    topic::CONTACT,
    topic::SUPERVISOR,
    topic::EVENTS,
    topic::TF,
    topic::SCENE_VEHICLE,
    topic::SCENE_WALL,
];

fn number_object(fields: &[&str]) -> serde_json::Value {
    let properties: serde_json::Map<String, serde_json::Value> = fields
        .iter()
        .map(|f| ((*f).to_owned(), json!({"type": "number"})))
        .collect();
    json!({"type": "object", "properties": properties})
}

fn schema(title: &str, properties: serde_json::Value) -> Vec<u8> {
    let value = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": properties,
    });
    serde_json::to_vec(&value).unwrap_or_default()
}

const STATE_FIELDS: [&str; 6] = ["x", "xdot", "z", "zdot", "theta", "thetadot"];

fn time_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}})
}

fn vector3_schema() -> serde_json::Value {
    number_object(&["x", "y", "z"])
}

fn quaternion_schema() -> serde_json::Value {
    number_object(&["x", "y", "z", "w"])
}

fn pose_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"position": vector3_schema(), "orientation": quaternion_schema()}})
}

fn color_schema() -> serde_json::Value {
    number_object(&["r", "g", "b", "a"])
}

/// The schemas: `(topic, schema name, JSON schema)`.
fn schemas() -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let state = number_object(&STATE_FIELDS);
    let law = number_object(&["value", "rate", "accel"]);
    let primitive = |extra: serde_json::Value| {
        let mut base = json!({"pose": pose_schema(), "color": color_schema()});
        if let (Some(b), Some(e)) = (base.as_object_mut(), extra.as_object()) {
            b.extend(e.clone());
        }
        json!({"type": "array", "items": {"type": "object", "properties": base}})
    };
    let scene_update = schema(
        "foxglove.SceneUpdate",
        json!({
            "deletions": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time_schema(), "type": {"type": "integer"}, "id": {"type": "string"}}}},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time_schema(),
                "frame_id": {"type": "string"},
                "id": {"type": "string"},
                "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
                "frame_locked": {"type": "boolean"},
                "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
                "arrows": {"type": "array"},
                "cubes": primitive(json!({"size": vector3_schema()})),
                "spheres": primitive(json!({"size": vector3_schema()})),
                "cylinders": primitive(json!({"size": vector3_schema(), "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}})),
                "lines": {"type": "array"},
                "triangles": {"type": "array"},
                "texts": {"type": "array"},
                "models": {"type": "array"}
            }}}
        }),
    );
    vec![
        (
            topic::STATE,
            "dfmav.State",
            schema(
                "dfmav.State",
                json!({"mode": {"type": "string"}, "truth": state.clone(),
                       "measured": state.clone(), "alpha_v": {"type": "number"}, "beta": {"type": "number"}}),
            ),
        ),
        (
            topic::REFERENCE,
            "dfmav.Reference",
            schema(
                "dfmav.Reference",
                json!({"x": {"type": "number"}, "xdot": {"type": "number"},
                       "z": {"type": "number"}, "zdot": {"type": "number"}, "theta": {"type": "number"},
                       "thetadot": {"type": "number"}, "beta": {"type": "number"}, "betadot": {"type": "number"},
                       "thrust": {"type": "number"}, "flap": {"type": "number"}, "law": law.clone()}),
            ),
        ),
        (
            topic::COMMAND,
            "dfmav.Command",
            schema(
                "dfmav.Command",
                json!({"thrust": {"type": "number"}, "flap": {"type": "number"},
                       "applied_thrust": {"type": "number"}, "applied_flap": {"type": "number"},
                       "safe": {"type": "boolean"}}),
            ),
        ),
        (
            topic::CONTACT,
            "dfmav.Contact",
            schema(
                "dfmav.Contact",
                json!({"mode": {"type": "string", "enum": ["FF", "VI"]},
                       "alpha_v": {"type": "number"}, "f_x": {"type": "number"},
                       "normal_force": {"type": ["number", "null"]}}),
            ),
        ),
        (
            topic::SUPERVISOR,
            "dfmav.Supervisor",
            schema(
                "dfmav.Supervisor",
                json!({"phase": {"type": "integer"}, "phase_name": {"type": "string"},
                       "phase_entered": {"type": "number"}, "law": law,
                       "faults": {"type": "array", "items": {"type": "string"}},
                       "safe_command": {"type": "boolean"},
                       "error": state, "contact_error": number_object(&["theta", "thetadot", "beta", "betadot"])}),
            ),
        ),
        (
            topic::EVENTS,
            "dfmav.Event",
            schema(
                "dfmav.Event",
                json!({"t": {"type": "number"}, "kind": {"type": "string", "enum": [
                    "impact", "rest", "release", "mode_switch", "phase_change", "fault", "energy_gain", "termination"]},
                       "detail": {"type": "object"}}),
            ),
        ),
        (
            topic::TF,
            "foxglove.FrameTransform",
            schema(
                "foxglove.FrameTransform",
                json!({"timestamp": time_schema(), "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": vector3_schema(),
                       "rotation": quaternion_schema()}),
            ),
        ),
        (
            topic::SCENE_VEHICLE,
            "foxglove.SceneUpdate",
            scene_update.clone(),
        ),
        (topic::SCENE_WALL, "foxglove.SceneUpdate", scene_update),
    ]
}

/// Where a log is being written and where it goes when the run ends.
#[derive(Clone, Debug)]
pub struct LogTarget {
    /// The requested output file.
    pub output: PathBuf,
    /// The temporary file being written.
    pub partial: PathBuf,
}

impl LogTarget {
    /// A temporary name beside `output`.
    #[must_use]
    pub fn new(output: &Path) -> Self {
        let name = output
            .file_name()
            .map_or_else(|| "run.mcap".into(), |n| n.to_string_lossy().into_owned());
        let partial = output.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        Self {
            output: output.to_path_buf(),
            partial,
        }
    }

    /// The name a failed run's log gets: `<stem>.failed.mcap`, or `<stem>.failed.<n>.mcap` if
    /// that exists (an existing file is never overwritten).
    #[must_use]
    pub fn failed_path(&self) -> PathBuf {
        let stem = self
            .output
            .file_stem()
            .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
        let mut candidate = self.output.with_file_name(format!("{stem}.failed.mcap"));
        let mut n = 1;
        while candidate.exists() {
            candidate = self
                .output
                .with_file_name(format!("{stem}.failed.{n}.mcap"));
            n += 1;
        }
        candidate
    }
}

struct Channels {
    ids: [u16; 9],
}

/// An MCAP recorder.
pub struct McapLog<W: Write + Seek> {
    writer: Writer<W>,
    channels: Channels,
    sequence: u32,
    buffer: Vec<u8>,
    params: Params<f64>,
    phase_names: Vec<String>,
    log_every: u32,
    scene_every: u32,
    ticks: u64,
    vehicle_scene: [(Vec<u8>, Vec<u8>); 2],
    scene_mode: Option<bool>,
}

fn io(context: &str) -> impl Fn(mcap::McapError) -> SimError + '_ {
    move |e| SimError::Log(format!("{context}: {e}"))
}

impl McapLog<BufWriter<File>> {
    /// Creates the temporary file of `target` and writes the header, channels and metadata.
    ///
    /// # Errors
    /// I/O or MCAP errors.
    pub fn create(
        target: &LogTarget,
        params: Params<f64>,
        phase_names: Vec<String>,
        scenario_text: &str,
        log_every: u32,
        scene_every: u32,
    ) -> Result<Self, SimError> {
        let file = File::create(&target.partial).map_err(|e| {
            SimError::Log(format!("cannot create {}: {e}", target.partial.display()))
        })?;
        Self::new(
            BufWriter::with_capacity(1 << 20, file),
            params,
            phase_names,
            scenario_text,
            log_every,
            scene_every,
        )
    }
}

impl<W: Write + Seek> McapLog<W> {
    /// A log writing to `w`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn new(
        w: W,
        params: Params<f64>,
        phase_names: Vec<String>,
        scenario_text: &str,
        log_every: u32,
        scene_every: u32,
    ) -> Result<Self, SimError> {
        let options = WriteOptions::new()
            .profile("")
            .library(format!("dfmav {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            // One compression thread: the output is then a function of the input alone.
            .compression_threads(0)
            .chunk_size(Some(4 << 20));
        let mut writer = options
            .create(w)
            .map_err(io("cannot start the MCAP file"))?;
        let mut ids = [0u16; 9];
        for (slot, (topic, name, data)) in ids.iter_mut().zip(schemas()) {
            let schema = writer
                .add_schema(name, "jsonschema", &data)
                .map_err(io("cannot add a schema"))?;
            *slot = writer
                .add_channel(schema, topic, "json", &BTreeMap::new())
                .map_err(io("cannot add a channel"))?;
        }
        let mut metadata = BTreeMap::new();
        metadata.insert("program".to_owned(), "dfmav".to_owned());
        metadata.insert("version".to_owned(), env!("CARGO_PKG_VERSION").to_owned());
        metadata.insert("scenario".to_owned(), scenario_text.to_owned());
        writer
            .write_metadata(&Metadata {
                name: "dfmav".to_owned(),
                metadata,
            })
            .map_err(io("cannot write the metadata"))?;
        let mut log = Self {
            writer,
            channels: Channels { ids },
            sequence: 0,
            buffer: Vec::with_capacity(4096),
            params,
            phase_names,
            log_every,
            scene_every,
            ticks: 0,
            vehicle_scene: vehicle_scenes(&params),
            scene_mode: None,
        };
        log.wall(0)?;
        Ok(log)
    }

    fn write(
        &mut self,
        channel: usize,
        nanos: u64,
        value: &impl Serialize,
    ) -> Result<(), SimError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, value)
            .map_err(|e| SimError::Log(format!("cannot encode a message: {e}")))?;
        self.write_buffer(channel, nanos)
    }

    fn write_buffer(&mut self, channel: usize, nanos: u64) -> Result<(), SimError> {
        self.sequence = self.sequence.wrapping_add(1);
        let channel_id = self.channels.ids.get(channel).copied().unwrap_or(0);
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: nanos,
                    publish_time: nanos,
                },
                &self.buffer,
            )
            .map_err(io("cannot write a message"))
    }

    fn wall(&mut self, nanos: u64) -> Result<(), SimError> {
        let thickness = 0.1;
        let update = json!({
            "deletions": [],
            "entities": [{
                "timestamp": Stamp::of(nanos),
                "frame_id": "world",
                "id": "wall",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [],
                "arrows": [],
                "cubes": [{
                    "pose": {"position": {"x": self.params.wall_position + thickness / 2.0, "y": 0.0, "z": 2.5},
                             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "size": {"x": thickness, "y": 3.0, "z": 5.0},
                    "color": {"r": 0.6, "g": 0.6, "b": 0.65, "a": 0.8}
                }],
                "spheres": [], "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []
            }]
        });
        self.write(8, nanos, &update)
    }

    /// Writes the summary and indexes and flushes. Call it: the writer's `Drop` would discard
    /// its error.
    ///
    /// # Errors
    /// I/O or MCAP errors.
    pub fn finish(mut self) -> Result<W, SimError> {
        self.writer
            .finish()
            .map_err(io("cannot finish the MCAP file"))?;
        let mut inner = self.writer.into_inner();
        inner
            .flush()
            .map_err(|e| SimError::Log(format!("cannot flush the MCAP file: {e}")))?;
        Ok(inner)
    }
}

/// The vehicle's `SceneUpdate` for free flight and contact, encoded once, split around the
/// timestamp.
fn vehicle_scenes(p: &Params<f64>) -> [(Vec<u8>, Vec<u8>); 2] {
    // P_V1 in the body frame: l_V at gamma_M below the body x axis (SPEC 1).
    let arm = ArmAngle::at(p, 0.0);
    let scene = |in_contact: bool| {
        let contact = json!({"x": p.arm_length * arm.cos, "y": 0.0, "z": -p.arm_length * arm.sin});
        let identity = json!({"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0});
        let duct_color = if in_contact {
            json!({"r": 0.9, "g": 0.45, "b": 0.1, "a": 0.9})
        } else {
            json!({"r": 0.2, "g": 0.5, "b": 0.9, "a": 0.9})
        };
        let update = json!({
            "deletions": [],
            "entities": [{
                "timestamp": "@STAMP@",
                "frame_id": "body",
                "id": "vehicle",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": true,
                "metadata": [{"key": "mode", "value": if in_contact { "VI" } else { "FF" }}],
                "arrows": [],
                "cubes": [],
                "spheres": [{"pose": {"position": contact, "orientation": identity.clone()},
                             "size": {"x": 0.06, "y": 0.06, "z": 0.06},
                             "color": {"r": 1.0, "g": 0.1, "b": 0.1, "a": 1.0}}],
                "cylinders": [{"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": identity},
                               "size": {"x": 2.0 * p.arm_length * arm.cos, "y": 2.0 * p.arm_length * arm.cos, "z": 2.0 * p.arm_length * arm.sin},
                               "bottom_scale": 1.0, "top_scale": 1.0,
                               "color": duct_color}],
                "lines": [], "triangles": [], "texts": [], "models": []
            }]
        });
        let text = update.to_string();
        let (head, tail) = text.split_once("\"@STAMP@\"").unwrap_or((&text, ""));
        (head.as_bytes().to_vec(), tail.as_bytes().to_vec())
    };
    [scene(false), scene(true)]
}

#[derive(Serialize)]
struct Six {
    x: f32,
    xdot: f32,
    z: f32,
    zdot: f32,
    theta: f32,
    thetadot: f32,
}

impl From<dfmav_model::State<f64>> for Six {
    fn from(s: dfmav_model::State<f64>) -> Self {
        Self {
            x: s.x as f32,
            xdot: s.xdot as f32,
            z: s.z as f32,
            zdot: s.zdot as f32,
            theta: s.theta as f32,
            thetadot: s.thetadot as f32,
        }
    }
}

#[derive(Serialize)]
struct Law {
    value: f32,
    rate: f32,
    accel: f32,
}

#[derive(Serialize)]
struct StateMessage {
    mode: &'static str,
    truth: Six,
    measured: Six,
    alpha_v: f32,
    beta: f32,
}

#[derive(Serialize)]
struct ReferenceMessage {
    x: f32,
    xdot: f32,
    z: f32,
    zdot: f32,
    theta: f32,
    thetadot: f32,
    beta: f32,
    betadot: f32,
    thrust: f32,
    flap: f32,
    law: Law,
}

#[derive(Serialize)]
struct CommandMessage {
    thrust: f32,
    flap: f32,
    applied_thrust: f32,
    applied_flap: f32,
    safe: bool,
}

#[derive(Serialize)]
struct ContactMessage {
    mode: &'static str,
    alpha_v: f32,
    f_x: f32,
    normal_force: Option<f32>,
}

#[derive(Serialize)]
struct ContactError {
    theta: f32,
    thetadot: f32,
    beta: f32,
    betadot: f32,
}

#[derive(Serialize)]
struct SupervisorMessage<'a> {
    phase: u8,
    phase_name: &'a str,
    phase_entered: f64,
    law: Law,
    faults: Faults,
    safe_command: bool,
    error: Six,
    contact_error: ContactError,
}

/// The fault flags as a list of names, serialised without collecting.
struct Faults(dfmav_control::FaultFlags);

impl Serialize for Faults {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(dfmav_control::FaultKind::name))
    }
}

#[derive(Serialize)]
struct Stamp {
    sec: u64,
    nsec: u64,
}

impl Stamp {
    fn of(nanos: u64) -> Self {
        Self {
            sec: nanos / 1_000_000_000,
            nsec: nanos % 1_000_000_000,
        }
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f32,
    y: f32,
    z: f32,
}

#[derive(Serialize)]
struct Quaternion {
    x: f32,
    y: f32,
    z: f32,
    w: f32,
}

#[derive(Serialize)]
struct FrameTransform {
    timestamp: Stamp,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Vector3,
    rotation: Quaternion,
}

impl<W: Write + Seek> Recorder for McapLog<W> {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), SimError> {
        let index = self.ticks;
        self.ticks += 1;
        self.tick_at(index, sample)
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        self.event_message(event)
    }
}

impl<W: Write + Seek> McapLog<W> {
    /// Logs the controller tick number `ticks` (counted from 0).
    fn tick_at(&mut self, ticks: u64, sample: &TickSample<'_>) -> Result<(), SimError> {
        let nanos = u64::try_from(sample.time_nanos).unwrap_or(0);
        // The vehicle entity is frame-locked to `body`, so /tf moves it; the scene itself is
        // re-sent when the mode (its colour) changes and every `scene_every` ticks for players
        // that seek.
        if ticks % u64::from(self.scene_every) == 0 || self.scene_mode != Some(sample.in_contact) {
            self.vehicle(nanos, sample.in_contact)?;
            self.scene_mode = Some(sample.in_contact);
        }
        if ticks % u64::from(self.log_every) != 0 {
            return Ok(());
        }
        let tel = sample.telemetry;
        let mode = if sample.in_contact { "VI" } else { "FF" };
        // Logs are for plots: single precision (7 digits) halves the encoding and compression
        // work. Times stay f64; the summary and the events keep full precision.
        let law = || Law {
            value: tel.law.value as f32,
            rate: tel.law.rate as f32,
            accel: tel.law.accel as f32,
        };
        self.write(
            0,
            nanos,
            &StateMessage {
                mode,
                truth: sample.truth.into(),
                measured: sample.measured.into(),
                alpha_v: sample.contact_point_x as f32,
                beta: sample.truth.contact_point_z(&self.params) as f32,
            },
        )?;
        let r = &tel.reference;
        self.write(
            1,
            nanos,
            &ReferenceMessage {
                x: r.x as f32,
                xdot: r.xdot as f32,
                z: r.z as f32,
                zdot: r.zdot as f32,
                theta: r.theta as f32,
                thetadot: r.thetadot as f32,
                beta: tel.contact_reference.beta as f32,
                betadot: tel.contact_reference.betadot as f32,
                thrust: tel.reference_input.thrust as f32,
                flap: tel.reference_input.flap as f32,
                law: law(),
            },
        )?;
        self.write(
            2,
            nanos,
            &CommandMessage {
                thrust: tel.command.thrust as f32,
                flap: tel.command.flap as f32,
                applied_thrust: sample.applied.thrust as f32,
                applied_flap: sample.applied.flap as f32,
                safe: tel.safe_command,
            },
        )?;
        self.write(
            3,
            nanos,
            &ContactMessage {
                mode,
                alpha_v: sample.contact_point_x as f32,
                f_x: sample.lateral_force as f32,
                normal_force: sample.normal_force.map(|n| n as f32),
            },
        )?;
        let names = std::mem::take(&mut self.phase_names);
        let phase_name = names.get(usize::from(tel.phase)).map_or("", String::as_str);
        let supervisor = SupervisorMessage {
            phase: tel.phase,
            phase_name,
            phase_entered: tel.phase_entered_nanos as f64 * 1e-9,
            law: law(),
            faults: Faults(tel.faults),
            safe_command: tel.safe_command,
            error: tel.error.into(),
            contact_error: ContactError {
                theta: tel.contact_error.theta as f32,
                thetadot: tel.contact_error.thetadot as f32,
                beta: tel.contact_error.beta as f32,
                betadot: tel.contact_error.betadot as f32,
            },
        };
        let written = self.write(4, nanos, &supervisor);
        self.phase_names = names;
        written?;
        let (sin, cos) = (0.5 * sample.truth.theta).sin_cos();
        self.write(
            6,
            nanos,
            &FrameTransform {
                timestamp: Stamp::of(nanos),
                parent_frame_id: "world",
                child_frame_id: "body",
                translation: Vector3 {
                    x: sample.truth.x as f32,
                    y: 0.0,
                    z: sample.truth.z as f32,
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: sin as f32,
                    z: 0.0,
                    w: cos as f32,
                },
            },
        )?;
        Ok(())
    }

    fn event_message(&mut self, event: &SimEvent) -> Result<(), SimError> {
        let (t, kind, detail) = match *event {
            SimEvent::Plant(PlantEvent::Impact(i)) => (
                i.t,
                "impact",
                json!({"f_x": i.lateral_force, "contact_speed": i.contact_speed, "restitution": i.restitution,
                       "kind": match i.kind { ImpactKind::Elastic => "elastic", ImpactKind::Inelastic => "inelastic" },
                       "map": i.map, "energy_before": i.energy_before, "energy_after": i.energy_after,
                       "before": Six::from(i.before), "after": Six::from(i.after)}),
            ),
            SimEvent::Plant(PlantEvent::Rest {
                t,
                cause,
                lateral_force,
                contact_speed,
                energy_before,
                energy_after,
            }) => (
                t,
                "rest",
                json!({"cause": cause, "f_x": lateral_force, "contact_speed": contact_speed,
                       "energy_before": energy_before, "energy_after": energy_after}),
            ),
            SimEvent::Plant(PlantEvent::Release {
                t,
                theta,
                normal_force,
            }) => (
                t,
                "release",
                json!({"theta": theta, "normal_force": normal_force}),
            ),
            SimEvent::ModeSwitch { t, from, to } => (
                t,
                "mode_switch",
                json!({"from": from.name(), "to": to.name()}),
            ),
            SimEvent::PhaseChange { t, from, to } => {
                let name = |p: u8| {
                    self.phase_names
                        .get(usize::from(p))
                        .cloned()
                        .unwrap_or_default()
                };
                (
                    t,
                    "phase_change",
                    json!({"from": name(from), "to": name(to), "from_index": from, "to_index": to}),
                )
            }
            SimEvent::Fault { t, kind } => (
                t,
                "fault",
                json!({"fault": kind.name(), "description": kind.to_string()}),
            ),
            SimEvent::EnergyGain { t, before, after } => {
                (t, "energy_gain", json!({"before": before, "after": after}))
            }
            SimEvent::Termination { t, cause } => (
                t,
                "termination",
                json!({"cause": cause.name(), "description": cause.describe()}),
            ),
        };
        let nanos = (t * 1e9).round().max(0.0) as u64;
        self.write(5, nanos, &json!({"t": t, "kind": kind, "detail": detail}))
    }
}

impl<W: Write + Seek> McapLog<W> {
    fn vehicle(&mut self, nanos: u64, in_contact: bool) -> Result<(), SimError> {
        // The scene only moves with /tf; only the timestamp and the mode colour change.
        let [free, contact] = &self.vehicle_scene;
        let (head, tail) = if in_contact { contact } else { free };
        self.buffer.clear();
        self.buffer.extend_from_slice(head);
        serde_json::to_writer(&mut self.buffer, &Stamp::of(nanos))
            .map_err(|e| SimError::Log(format!("cannot encode a message: {e}")))?;
        self.buffer.extend_from_slice(tail);
        self.write_buffer(7, nanos)
    }
}

/// A tick copied out of the simulation loop for the logging thread.
#[derive(Clone, Copy, Debug)]
struct OwnedTick {
    time_nanos: i64,
    truth: dfmav_model::State<f64>,
    measured: dfmav_model::State<f64>,
    in_contact: bool,
    impact_count: u32,
    applied: dfmav_model::Input<f64>,
    contact_point_x: f64,
    lateral_force: f64,
    normal_force: Option<f64>,
    telemetry: dfmav_control::Telemetry<f64>,
}

enum Record {
    Tick(u64, Box<OwnedTick>),
    Event(SimEvent),
}

/// Records cross the queue in batches: one wake-up of the logging thread per batch.
const BATCH: usize = 128;

/// An [`McapLog`] on its own thread: the simulation loop only copies each tick into a bounded
/// queue, and the JSON encoding and zstd compression run on the other core. Messages are
/// written in the order they were sent, so the file is the same as with [`McapLog`] alone.
pub struct BackgroundLog<W: Write + Seek + Send + 'static> {
    sender: Option<std::sync::mpsc::SyncSender<Vec<Record>>>,
    worker: Option<std::thread::JoinHandle<Result<McapLog<W>, SimError>>>,
    batch: Vec<Record>,
    contact: Option<bool>,
    ticks: u64,
    log_every: u64,
    scene_every: u64,
}

impl<W: Write + Seek + Send + 'static> BackgroundLog<W> {
    /// Starts the logging thread.
    ///
    /// # Errors
    /// The thread cannot be started.
    pub fn spawn(log: McapLog<W>) -> Result<Self, SimError> {
        let (log_every, scene_every) = (u64::from(log.log_every), u64::from(log.scene_every));
        let (sender, receiver) = std::sync::mpsc::sync_channel::<Vec<Record>>(16);
        let worker = std::thread::Builder::new()
            .name("dfmav-log".into())
            .spawn(move || {
                let mut log = log;
                for record in receiver.into_iter().flatten() {
                    match record {
                        Record::Tick(index, t) => {
                            log.tick_at(
                                index,
                                &TickSample {
                                    time_nanos: t.time_nanos,
                                    truth: t.truth,
                                    measured: t.measured,
                                    in_contact: t.in_contact,
                                    impact_count: t.impact_count,
                                    applied: t.applied,
                                    contact_point_x: t.contact_point_x,
                                    lateral_force: t.lateral_force,
                                    normal_force: t.normal_force,
                                    telemetry: &t.telemetry,
                                },
                            )?;
                        }
                        Record::Event(event) => log.event_message(&event)?,
                    }
                }
                Ok(log)
            })
            .map_err(|e| SimError::Log(format!("cannot start the logging thread: {e}")))?;
        Ok(Self {
            sender: Some(sender),
            worker: Some(worker),
            batch: Vec::with_capacity(BATCH),
            contact: None,
            ticks: 0,
            log_every,
            scene_every,
        })
    }

    fn send(&mut self, record: Record) -> Result<(), SimError> {
        self.batch.push(record);
        if self.batch.len() < BATCH {
            return Ok(());
        }
        self.flush()
    }

    fn flush(&mut self) -> Result<(), SimError> {
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        let sent = self.sender.as_ref().is_some_and(|s| s.send(batch).is_ok());
        if sent {
            Ok(())
        } else {
            // The thread stopped on an error; `finish` reports it.
            Err(SimError::Log("the logging thread stopped".into()))
        }
    }

    /// Waits for the thread, then finishes the file ([`McapLog::finish`]).
    ///
    /// # Errors
    /// The first error of the logging thread, or of finishing the file.
    pub fn finish(mut self) -> Result<W, SimError> {
        // A failed send means the thread stopped on an error, which the join below reports.
        let _ = self.flush();
        drop(self.sender.take());
        let worker = self
            .worker
            .take()
            .ok_or_else(|| SimError::Log("the logging thread is gone".into()))?;
        let log = worker
            .join()
            .map_err(|_| SimError::Log("the logging thread panicked".into()))??;
        log.finish()
    }
}

impl<W: Write + Seek + Send + 'static> Recorder for BackgroundLog<W> {
    fn tick(&mut self, s: &TickSample<'_>) -> Result<(), SimError> {
        let index = self.ticks;
        self.ticks += 1;
        // Only the ticks the log keeps cross the queue (logged, scene, or mode change).
        let mode_change = self.contact != Some(s.in_contact);
        self.contact = Some(s.in_contact);
        if index % self.log_every != 0 && index % self.scene_every != 0 && !mode_change {
            return Ok(());
        }
        self.send(Record::Tick(
            index,
            Box::new(OwnedTick {
                time_nanos: s.time_nanos,
                truth: s.truth,
                measured: s.measured,
                in_contact: s.in_contact,
                impact_count: s.impact_count,
                applied: s.applied,
                contact_point_x: s.contact_point_x,
                lateral_force: s.lateral_force,
                normal_force: s.normal_force,
                telemetry: *s.telemetry,
            }),
        ))
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        self.send(Record::Event(*event))
    }
}
