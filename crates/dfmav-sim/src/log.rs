//! MCAP logs for Foxglove: chunked, zstd-compressed, with summary and indexes, JSON messages
//! with `jsonschema` schemas, `/tf` and `/scene/*` in Foxglove's well-known schemas.
//!
//! Log time is simulation time in nanoseconds. The scenario text and the program version are
//! stored in a metadata record named `dfmav`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use dfmav_control::Mode;
use dfmav_model::{ArmAngle, ImpactKind, Params};
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::Serialize;
use serde_json::json;

use crate::SimError;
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
                json!({"t": {"type": "number"}, "mode": {"type": "string"}, "truth": state.clone(),
                       "measured": state.clone(), "alpha_v": {"type": "number"}, "beta": {"type": "number"}}),
            ),
        ),
        (
            topic::REFERENCE,
            "dfmav.Reference",
            schema(
                "dfmav.Reference",
                json!({"t": {"type": "number"}, "x": {"type": "number"}, "xdot": {"type": "number"},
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
                json!({"t": {"type": "number"}, "thrust": {"type": "number"}, "flap": {"type": "number"},
                       "applied_thrust": {"type": "number"}, "applied_flap": {"type": "number"},
                       "safe": {"type": "boolean"}}),
            ),
        ),
        (
            topic::CONTACT,
            "dfmav.Contact",
            schema(
                "dfmav.Contact",
                json!({"t": {"type": "number"}, "mode": {"type": "string", "enum": ["FF", "VI"]},
                       "alpha_v": {"type": "number"}, "f_x": {"type": "number"},
                       "normal_force": {"type": ["number", "null"]}}),
            ),
        ),
        (
            topic::SUPERVISOR,
            "dfmav.Supervisor",
            schema(
                "dfmav.Supervisor",
                json!({"t": {"type": "number"}, "phase": {"type": "integer"}, "phase_name": {"type": "string"},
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
                "timestamp": stamp(nanos),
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

fn stamp(nanos: u64) -> serde_json::Value {
    json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000})
}

#[derive(Serialize)]
struct Six {
    x: f64,
    xdot: f64,
    z: f64,
    zdot: f64,
    theta: f64,
    thetadot: f64,
}

impl From<dfmav_model::State<f64>> for Six {
    fn from(s: dfmav_model::State<f64>) -> Self {
        Self {
            x: s.x,
            xdot: s.xdot,
            z: s.z,
            zdot: s.zdot,
            theta: s.theta,
            thetadot: s.thetadot,
        }
    }
}

#[derive(Serialize)]
struct Law {
    value: f64,
    rate: f64,
    accel: f64,
}

impl<W: Write + Seek> Recorder for McapLog<W> {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), SimError> {
        let ticks = self.ticks;
        self.ticks += 1;
        let nanos = u64::try_from(sample.time_nanos).unwrap_or(0);
        if ticks % u64::from(self.scene_every) == 0 {
            self.vehicle(nanos, sample.in_contact)?;
        }
        if ticks % u64::from(self.log_every) != 0 {
            return Ok(());
        }
        let t = sample.time_nanos as f64 * 1e-9;
        let tel = sample.telemetry;
        let mode = if sample.in_contact { "VI" } else { "FF" };
        let beta = sample.truth.contact_point_z(&self.params);
        self.write(0, nanos, &json!({
            "t": t, "mode": mode, "truth": Six::from(sample.truth), "measured": Six::from(sample.measured),
            "alpha_v": sample.contact_point_x, "beta": beta,
        }))?;
        let law = Law {
            value: tel.law.value,
            rate: tel.law.rate,
            accel: tel.law.accel,
        };
        self.write(1, nanos, &json!({
            "t": t, "x": tel.reference.x, "xdot": tel.reference.xdot, "z": tel.reference.z,
            "zdot": tel.reference.zdot, "theta": tel.reference.theta, "thetadot": tel.reference.thetadot,
            "beta": tel.contact_reference.beta, "betadot": tel.contact_reference.betadot,
            "thrust": tel.reference_input.thrust, "flap": tel.reference_input.flap, "law": law,
        }))?;
        self.write(
            2,
            nanos,
            &json!({
                "t": t, "thrust": tel.command.thrust, "flap": tel.command.flap,
                "applied_thrust": sample.applied.thrust, "applied_flap": sample.applied.flap,
                "safe": tel.safe_command,
            }),
        )?;
        self.write(3, nanos, &json!({
            "t": t, "mode": mode, "alpha_v": sample.contact_point_x, "f_x": sample.lateral_force,
            "normal_force": sample.normal_force,
        }))?;
        let faults: Vec<&str> = tel
            .faults
            .iter()
            .map(dfmav_control::FaultKind::name)
            .collect();
        let phase_name = self
            .phase_names
            .get(usize::from(tel.phase))
            .cloned()
            .unwrap_or_default();
        self.write(4, nanos, &json!({
            "t": t, "phase": tel.phase, "phase_name": phase_name,
            "phase_entered": tel.phase_entered_nanos as f64 * 1e-9,
            "law": Law { value: tel.law.value, rate: tel.law.rate, accel: tel.law.accel },
            "faults": faults, "safe_command": tel.safe_command,
            "error": Six::from(tel.error),
            "contact_error": {"theta": tel.contact_error.theta, "thetadot": tel.contact_error.thetadot,
                              "beta": tel.contact_error.beta, "betadot": tel.contact_error.betadot},
        }))?;
        let half = 0.5 * sample.truth.theta;
        self.write(
            6,
            nanos,
            &json!({
                "timestamp": stamp(nanos), "parent_frame_id": "world", "child_frame_id": "body",
                "translation": {"x": sample.truth.x, "y": 0.0, "z": sample.truth.z},
                "rotation": {"x": 0.0, "y": half.sin(), "z": 0.0, "w": half.cos()},
            }),
        )?;
        Ok(())
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        let (t, kind, detail) = match *event {
            SimEvent::Impact(i) => (
                i.t,
                "impact",
                json!({"f_x": i.lateral_force, "contact_speed": i.contact_speed, "restitution": i.restitution,
                       "kind": match i.kind { ImpactKind::Elastic => "elastic", ImpactKind::Inelastic => "inelastic" },
                       "map": i.map, "energy_before": i.energy_before, "energy_after": i.energy_after,
                       "before": Six::from(i.before), "after": Six::from(i.after)}),
            ),
            SimEvent::Rest {
                t,
                cause,
                lateral_force,
                contact_speed,
            } => (
                t,
                "rest",
                json!({"cause": cause, "f_x": lateral_force, "contact_speed": contact_speed}),
            ),
            SimEvent::Release {
                t,
                theta,
                normal_force,
            } => (
                t,
                "release",
                json!({"theta": theta, "normal_force": normal_force}),
            ),
            SimEvent::ModeSwitch { t, from, to } => (
                t,
                "mode_switch",
                json!({"from": mode_name(from), "to": mode_name(to)}),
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

fn mode_name(mode: Mode) -> &'static str {
    mode.name()
}

impl<W: Write + Seek> McapLog<W> {
    fn vehicle(&mut self, nanos: u64, in_contact: bool) -> Result<(), SimError> {
        let p = &self.params;
        // P_V1 in the body frame: l_V at gamma_M below the body x axis (SPEC 1).
        let arm = ArmAngle::at(p, 0.0);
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
                "timestamp": stamp(nanos),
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
        self.write(7, nanos, &update)
    }
}
