//! Helpers of the workspace integration tests.

#![allow(dead_code, unreachable_pub)]

use std::path::PathBuf;

use dfmav_scenario::{RunReport, Scenario};

/// A file of the repository.
pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Loads a scenario of `scenarios/`.
pub fn scenario(name: &str) -> Scenario {
    dfmav_scenario::load(&repo(&format!("scenarios/{name}"))).expect("scenario parses")
}

/// Loads a scenario of `scenarios/` with `--set` overrides.
pub fn scenario_with(name: &str, settings: &[&str]) -> Scenario {
    let overrides: Vec<dfmav_scenario::Override> = settings
        .iter()
        .map(|s| dfmav_scenario::Override::parse(s).expect("override parses"))
        .collect();
    dfmav_scenario::load_with(&repo(&format!("scenarios/{name}")), &overrides)
        .expect("scenario loads")
}

/// Parses scenario text (errors report `test.toml`).
pub fn parse(text: &str) -> Result<Scenario, dfmav_scenario::ScenarioError> {
    dfmav_scenario::parse(text, "test.toml".as_ref())
}

/// Runs without a log.
pub fn run(scenario: &Scenario) -> RunReport {
    dfmav_scenario::run(scenario, None).expect("run")
}

/// The paper scenario's text with `[run]` settings replaced.
pub fn paper_with_run(run: &str) -> String {
    let text = std::fs::read_to_string(repo("scenarios/paper_dock_undock.toml")).unwrap();
    let start = text.find("[run]").unwrap();
    let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
    format!("{}[run]\n{run}\n{}", &text[..start], &text[end..])
}

/// A protobuf field value, as the wire format has it.
#[derive(Clone, Debug, PartialEq)]
pub enum Field {
    /// A varint (integers, enums, bools).
    Varint(u64),
    /// 8 bytes (double).
    Fixed64(u64),
    /// Length-delimited (strings, messages).
    Bytes(Vec<u8>),
    /// 4 bytes (float).
    Fixed32(u32),
}

impl Field {
    /// As a double.
    pub fn f64(&self) -> f64 {
        match self {
            Self::Fixed64(bits) => f64::from_bits(*bits),
            Self::Fixed32(bits) => f64::from(f32::from_bits(*bits)),
            _ => f64::NAN,
        }
    }

    /// As text.
    pub fn text(&self) -> String {
        match self {
            Self::Bytes(b) => String::from_utf8_lossy(b).into_owned(),
            _ => String::new(),
        }
    }
}

/// Decodes the top-level fields of a protobuf message (enough to check the log's messages
/// without a schema compiler; the Python tests decode them with the official decoder).
pub fn protobuf_fields(mut data: &[u8]) -> Vec<(u32, Field)> {
    fn varint(data: &mut &[u8]) -> u64 {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let (&byte, rest) = data.split_first().expect("a complete varint");
            *data = rest;
            value |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                break;
            }
        }
        value
    }
    let mut fields = Vec::new();
    while !data.is_empty() {
        let key = varint(&mut data);
        let number = u32::try_from(key >> 3).unwrap();
        let field = match key & 7 {
            0 => Field::Varint(varint(&mut data)),
            1 => {
                let (bytes, rest) = data.split_at(8);
                data = rest;
                Field::Fixed64(u64::from_le_bytes(bytes.try_into().unwrap()))
            }
            2 => {
                let length = usize::try_from(varint(&mut data)).unwrap();
                let (bytes, rest) = data.split_at(length);
                data = rest;
                Field::Bytes(bytes.to_vec())
            }
            5 => {
                let (bytes, rest) = data.split_at(4);
                data = rest;
                Field::Fixed32(u32::from_le_bytes(bytes.try_into().unwrap()))
            }
            other => panic!("wire type {other}"),
        };
        fields.push((number, field));
    }
    fields
}

/// The field `number` of a message, if present.
pub fn field(fields: &[(u32, Field)], number: u32) -> Option<&Field> {
    fields.iter().find(|(n, _)| *n == number).map(|(_, f)| f)
}
