//! What the link's integration tests share.

use std::collections::VecDeque;

use dfmav_control::SensorFrame;
use dfmav_link::{ByteIo, Frame, SensorMessage};
use dfmav_model::State;

/// A loopback transport: bytes to read, frames written.
#[derive(Default)]
pub(crate) struct Loop {
    pub(crate) input: VecDeque<u8>,
    pub(crate) output: Vec<Vec<u8>>,
}

impl ByteIo for Loop {
    type Error = ();
    fn read_byte(&mut self) -> Result<Option<u8>, ()> {
        Ok(self.input.pop_front())
    }
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), ()> {
        self.output.push(bytes.to_vec());
        Ok(())
    }
}

/// A sensor frame of `session` at the paper scenario's start, hovering.
pub(crate) fn sensor_of(session: u32, counter: u32, time_nanos: i64) -> Frame<f64> {
    Frame::Sensor(SensorMessage {
        session,
        counter,
        interrupt: false,
        frame: SensorFrame {
            time_nanos,
            state: State {
                x: 0.1,
                z: 2.8,
                ..State::default()
            },
            contact: false,
            impact_count: 0,
            imu: None,
            fix: None,
        },
    })
}
