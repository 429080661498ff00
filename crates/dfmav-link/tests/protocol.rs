//! The wire protocol: round trips, rejection reasons, and the firmware-side server.

use dfmav_control::{
    Config, EstimateReport, EstimateStatus, EstimatorTelemetry, FaultFlags, FaultKind,
    FlightComputer, ImuSample, Mode, PAPER_PLAN_F32, PAPER_PLAN_F64, PositionFix, SensorFrame,
    Telemetry,
};
use dfmav_link::{
    ActuatorMessage, DecodeError, Frame, FrameReader, Hello, HelloReply, Kind, MAX_FRAME_LEN,
    MAX_WIRE_LEN, Poll, Precision, Refusal, SensorMessage, Server, VERSION, WireReal, decode,
    encode, frame_size, parameter_hash, plan_hash,
};
use dfmav_model::{ContactState, Input, State, TimeLawSample};
use proptest::prelude::*;

fn wire<T: WireReal>(frame: &Frame<T>) -> Vec<u8> {
    let mut out = [0_u8; MAX_WIRE_LEN];
    let len = encode(frame, &mut out).unwrap();
    out[..len].to_vec()
}

fn raw<T: WireReal>(frame: &Frame<T>) -> Vec<u8> {
    let mut out = [0_u8; MAX_FRAME_LEN];
    let len = frame.write_raw(&mut out).unwrap();
    out[..len].to_vec()
}

fn state<T: WireReal>(v: &[f64]) -> State<T> {
    State {
        x: T::lit(v[0]),
        xdot: T::lit(v[1]),
        z: T::lit(v[2]),
        zdot: T::lit(v[3]),
        theta: T::lit(v[4]),
        thetadot: T::lit(v[5]),
    }
}

fn sensor_strategy() -> impl Strategy<Value = SensorMessage<f64>> {
    (
        any::<(u32, u32)>(),
        any::<bool>(),
        any::<i64>(),
        prop::collection::vec(any::<f64>(), 6),
        any::<bool>(),
        any::<u32>(),
        prop::option::of(any::<(f64, f64, f64)>()),
        prop::option::of(any::<(i64, f64, f64, f64)>()),
    )
        .prop_map(
            |((session, counter), interrupt, time_nanos, s, contact, impact_count, imu, fix)| {
                SensorMessage {
                    session,
                    counter,
                    interrupt,
                    frame: SensorFrame {
                        time_nanos,
                        state: state(&s),
                        contact,
                        impact_count,
                        imu: imu.map(|(gyro, accel_x, accel_z)| ImuSample {
                            gyro,
                            accel_x,
                            accel_z,
                        }),
                        fix: fix.map(|(taken_nanos, x, z, theta)| PositionFix {
                            taken_nanos,
                            x,
                            z,
                            theta,
                        }),
                    },
                }
            },
        )
}

fn estimate_strategy() -> impl Strategy<Value = Option<EstimateReport<f64>>> {
    prop::option::of(
        (
            prop::collection::vec(any::<f64>(), 22),
            0_u8..3,
            any::<(bool, u32, u32, u32)>(),
        )
            .prop_map(|(r, status, (rejected, fused, rejections, skipped))| {
                let mut estimator = EstimatorTelemetry {
                    rejected,
                    fused,
                    rejections,
                    skipped,
                    ..EstimatorTelemetry::default()
                };
                estimator.biases.copy_from_slice(&r[7..10]);
                estimator.variances.copy_from_slice(&r[10..19]);
                estimator.innovations.copy_from_slice(&r[19..22]);
                EstimateReport {
                    state: state(&r[..6]),
                    status: [
                        EstimateStatus::Initialising,
                        EstimateStatus::Valid,
                        EstimateStatus::Diverged,
                    ][usize::from(status)],
                    wall: r[6],
                    estimator,
                }
            }),
    )
}

fn actuator_strategy() -> impl Strategy<Value = ActuatorMessage<f64>> {
    (
        any::<u32>(),
        any::<bool>(),
        prop::collection::vec(any::<f64>(), 31),
        any::<(u8, u8, u16, bool, bool, bool)>(),
        (any::<i64>(), any::<u64>(), any::<i64>(), any::<u32>()),
        (0_usize..=FaultKind::ALL.len(), any::<[u8; 4]>()),
        estimate_strategy(),
    )
        .prop_map(
            |(
                counter,
                full,
                r,
                (phase, transitions, faults, a, b, c),
                ints,
                (fault, entered),
                estimate,
            )| {
                let mut flags = FaultFlags::NONE;
                for (i, kind) in FaultKind::ALL.iter().enumerate() {
                    if faults & (1 << i) != 0 {
                        flags.insert(*kind);
                    }
                }
                let mut t = Telemetry {
                    command: Input {
                        thrust: r[0],
                        flap: r[1],
                    },
                    mode: if a { Mode::Contact } else { Mode::FreeFlight },
                    phase,
                    transitions: transitions % 5,
                    entered,
                    faults: flags,
                    new_fault: fault.checked_sub(1).map(|i| FaultKind::ALL[i]),
                    interrupt: b,
                    safe_command: c,
                    rebound: a ^ b,
                    ..Telemetry::default()
                };
                if full {
                    (t.time_nanos, t.ticks, t.phase_entered_nanos, t.impacts) = ints;
                    t.law = TimeLawSample {
                        value: r[2],
                        rate: r[3],
                        accel: r[4],
                        jerk: r[5],
                        snap: r[6],
                    };
                    t.reference = state(&r[7..13]);
                    t.contact_reference = ContactState {
                        theta: r[13],
                        thetadot: r[14],
                        beta: r[15],
                        betadot: r[16],
                    };
                    t.reference_input = Input {
                        thrust: r[17],
                        flap: r[18],
                    };
                    t.error = state(&r[19..25]);
                    t.contact_error = ContactState {
                        theta: r[25],
                        thetadot: r[26],
                        beta: r[27],
                        betadot: r[28],
                    };
                    t.lateral_force = r[29];
                }
                ActuatorMessage {
                    session: counter.rotate_left(7),
                    counter,
                    full,
                    telemetry: t,
                    // Carried in full frames only.
                    estimate: estimate.filter(|_| full),
                }
            },
        )
}

fn frame_strategy() -> impl Strategy<Value = Frame<f64>> {
    prop_oneof![
        sensor_strategy().prop_map(Frame::Sensor),
        actuator_strategy().prop_map(Frame::Actuator),
        any::<(u32, i64, u64, u64, bool, bool)>().prop_map(|(session, p, a, b, t, f32)| {
            Frame::Hello(Hello {
                precision: if f32 { Precision::F32 } else { Precision::F64 },
                session,
                period_nanos: p,
                plan_hash: a,
                parameter_hash: b,
                telemetry: t,
            })
        }),
        any::<u32>().prop_map(|session| Frame::Bye { session }),
    ]
}

/// The frame in `f32`, as an `f32` side would send it.
fn narrowed(frame: &Frame<f64>) -> Frame<f32> {
    match *frame {
        Frame::Sensor(m) => Frame::Sensor(SensorMessage {
            session: m.session,
            counter: m.counter,
            interrupt: m.interrupt,
            frame: dfmav_link::narrow_frame(&m.frame),
        }),
        Frame::Actuator(m) => Frame::Actuator(ActuatorMessage {
            session: m.session,
            counter: m.counter,
            full: m.full,
            telemetry: telemetry_f32(&m.telemetry),
            estimate: m.estimate.map(|e| EstimateReport {
                state: e.state.map(|v| v as f32),
                status: e.status,
                wall: e.wall as f32,
                estimator: EstimatorTelemetry {
                    biases: e.estimator.biases.map(|v| v as f32),
                    variances: e.estimator.variances.map(|v| v as f32),
                    innovations: e.estimator.innovations.map(|v| v as f32),
                    rejected: e.estimator.rejected,
                    fused: e.estimator.fused,
                    rejections: e.estimator.rejections,
                    skipped: e.estimator.skipped,
                },
            }),
        }),
        Frame::Hello(h) => Frame::Hello(h),
        Frame::HelloReply(r) => Frame::HelloReply(r),
        Frame::Bye { session } => Frame::Bye { session },
        Frame::Upload(m) => Frame::Upload(m),
        Frame::UploadAck(a) => Frame::UploadAck(a),
        Frame::Param(m) => Frame::Param(dfmav_link::ParamRequest {
            session: m.session,
            op: m.op,
            index: m.index,
            value: m.value as f32,
            name: m.name,
        }),
        Frame::ParamReply(r) => Frame::ParamReply(dfmav_link::ParamReply {
            session: r.session,
            status: r.status,
            index: r.index,
            count: r.count,
            value: r.value as f32,
            parameter_hash: r.parameter_hash,
            text: r.text,
        }),
    }
}

/// Some real fields rounded to `f32` (the rest default), every integer field kept.
fn telemetry_f32(t: &Telemetry<f64>) -> Telemetry<f32> {
    Telemetry {
        command: Input {
            thrust: t.command.thrust as f32,
            flap: t.command.flap as f32,
        },
        law: TimeLawSample::constant(t.law.value as f32),
        lateral_force: t.lateral_force as f32,
        mode: t.mode,
        phase: t.phase,
        transitions: t.transitions,
        entered: t.entered,
        faults: t.faults,
        new_fault: t.new_fault,
        interrupt: t.interrupt,
        safe_command: t.safe_command,
        rebound: t.rebound,
        time_nanos: t.time_nanos,
        ticks: t.ticks,
        phase_entered_nanos: t.phase_entered_nanos,
        impacts: t.impacts,
        ..Telemetry::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..700)) {
        let _ = decode::<f64>(&bytes);
        let _ = decode::<f32>(&bytes);
        let _ = Frame::<f64>::decode(&bytes);
        let _ = Frame::<f32>::decode(&bytes);
        let mut reader = FrameReader::new();
        for &b in &bytes {
            let _ = reader.push::<f64>(b);
        }
    }

    #[test]
    fn arbitrary_frames_with_a_valid_crc_never_panic(
        mut bytes in prop::collection::vec(any::<u8>(), 4..MAX_FRAME_LEN - 4),
        kind in 1_u8..=5,
        precision in 0_u8..=1,
    ) {
        // Past the CRC, into the field checks.
        bytes[0] = dfmav_link::MAGIC;
        bytes[1] = VERSION;
        bytes[2] = kind;
        bytes[3] = precision;
        let crc = crc32(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        let _ = Frame::<f64>::decode(&bytes);
        let _ = Frame::<f32>::decode(&bytes);
    }

    #[test]
    fn frames_round_trip_bit_exact(frame in frame_strategy()) {
        let bytes = wire(&frame);
        prop_assert_eq!(bytes.iter().filter(|&&b| b == 0).count(), 1, "one delimiter");
        prop_assert_eq!(*bytes.last().unwrap(), 0);
        let back = decode::<f64>(&bytes).unwrap();
        // Bit-exact, NaN payloads included: the same bytes again.
        prop_assert_eq!(wire(&back), bytes);
        let single = narrowed(&frame);
        let bytes = wire(&single);
        let back = decode::<f32>(&bytes).unwrap();
        prop_assert_eq!(wire(&back), bytes);
    }

    #[test]
    fn a_stream_of_frames_resynchronises_after_noise(
        frames in prop::collection::vec(frame_strategy(), 1..6),
        noise in prop::collection::vec(1_u8..=255, 0..40),
    ) {
        let mut stream = noise.clone();
        stream.push(0);
        for frame in &frames {
            stream.extend(wire(frame));
        }
        let mut reader = FrameReader::new();
        let results: Vec<_> = stream.iter().filter_map(|&b| reader.push::<f64>(b)).collect();
        // The noise is one rejected frame (or an empty one), then every frame exactly.
        prop_assert_eq!(results.len(), frames.len() + 1);
        prop_assert!(results[0].is_err());
        for (result, frame) in results[1..].iter().zip(&frames) {
            prop_assert_eq!(wire(result.as_ref().unwrap()), wire(frame));
        }
    }

    #[test]
    fn a_flipped_bit_is_rejected(frame in frame_strategy(), position in any::<prop::sample::Index>(), bit in 0_u8..8) {
        let mut bytes = raw(&frame);
        let i = position.index(bytes.len());
        bytes[i] ^= 1 << bit;
        let result = Frame::<f64>::decode(&bytes);
        prop_assert!(result.is_err(), "{:?}", result);
        // A sensor's or an actuator's flags byte also says the frame's length: flipped, the
        // frame is refused as of the wrong length first.
        let flags = matches!(frame, Frame::Actuator(_) | Frame::Sensor(_)) && i == 12;
        if i >= 4 && !flags {
            // Payload and CRC are covered by the CRC alone.
            prop_assert!(matches!(result, Err(DecodeError::Crc { .. })), "{:?}", result);
        }
    }

    #[test]
    fn a_truncated_frame_is_rejected_as_truncated(frame in frame_strategy(), cut in any::<prop::sample::Index>()) {
        let bytes = raw(&frame);
        let keep = cut.index(bytes.len());
        let result = Frame::<f64>::decode(&bytes[..keep]);
        prop_assert!(matches!(result, Err(DecodeError::Truncated { .. })), "{} of {}: {:?}", keep, bytes.len(), result);
        // And over the wire: the stuffed prefix, then the delimiter.
        let stuffed = wire(&frame);
        let keep = cut.index(stuffed.len() - 1);
        let mut cut_wire = stuffed[..keep].to_vec();
        cut_wire.push(0);
        prop_assert!(decode::<f64>(&cut_wire).is_err());
    }
}

fn crc32(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

#[test]
fn frame_sizes_are_the_documented_ones() {
    use Precision::{F32, F64};
    assert_eq!(frame_size(Kind::Sensor, F64, false), 77);
    assert_eq!(frame_size(Kind::Sensor, F32, false), 53);
    assert_eq!(frame_size(Kind::Actuator, F64, false), 43);
    assert_eq!(frame_size(Kind::Actuator, F32, false), 35);
    assert_eq!(frame_size(Kind::Actuator, F64, true), 295);
    assert_eq!(frame_size(Kind::Actuator, F32, true), 175);
    assert_eq!(frame_size(Kind::Hello, F64, false), 37);
    assert_eq!(frame_size(Kind::HelloReply, F64, false), 37);
    assert_eq!(frame_size(Kind::Bye, F64, false), 12);
    // Protocol 3: an IMU sample (3 reals) and a fix (i64 + 3 reals) in a sensor frame, the
    // estimate report (14 bytes + 22 reals) in a full actuator frame.
    assert_eq!(dfmav_link::sensor_frame_size(F64, true, false), 101);
    assert_eq!(dfmav_link::sensor_frame_size(F32, true, false), 65);
    assert_eq!(dfmav_link::sensor_frame_size(F64, true, true), 133);
    assert_eq!(dfmav_link::sensor_frame_size(F32, true, true), 85);
    assert_eq!(dfmav_link::estimate_frame_size(F64), 485);
    assert_eq!(dfmav_link::estimate_frame_size(F32), 277);
    assert_eq!(MAX_FRAME_LEN, 485 + dfmav_link::SIGNATURE_LEN);
}

#[test]
fn frames_of_another_precision_or_version_are_refused_with_the_reason() {
    let message = SensorMessage {
        session: 1,
        counter: 7,
        interrupt: false,
        frame: SensorFrame::<f32>::default(),
    };
    let bytes = raw(&Frame::Sensor(message));
    assert_eq!(Frame::<f64>::decode(&bytes), Err(DecodeError::Precision(1)));
    let mut other = bytes.clone();
    other[1] = VERSION + 1;
    let len = other.len();
    let crc = crc32(&other[..len - 4]);
    other[len - 4..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        Frame::<f32>::decode(&other),
        Err(DecodeError::Version {
            version: VERSION + 1,
            kind: Kind::Sensor as u8
        })
    );
    // A corrupted version byte (CRC wrong) is corruption, not another version.
    let mut corrupted = bytes;
    corrupted[1] ^= 0x40;
    assert!(matches!(
        Frame::<f32>::decode(&corrupted),
        Err(DecodeError::Crc { .. })
    ));
    assert_eq!(decode::<f64>(&[0]), Err(DecodeError::Empty));
    assert_eq!(decode::<f64>(&[0x05, 1, 0]), Err(DecodeError::Cobs));
}

mod common;
use common::{Loop, sensor_of};

fn paper_config() -> Config<f64, { dfmav_control::PAPER_PHASES }> {
    Config::standard(PAPER_PLAN_F64, 1_000_000)
}

fn hello(config: &Config<f64, { dfmav_control::PAPER_PHASES }>, session: u32) -> Frame<f64> {
    Frame::Hello(Hello {
        precision: Precision::F64,
        session,
        period_nanos: config.period_nanos,
        plan_hash: plan_hash(&config.plan),
        parameter_hash: parameter_hash(config),
        telemetry: true,
    })
}

fn sensor(counter: u32, time_nanos: i64) -> Frame<f64> {
    sensor_of(1, counter, time_nanos)
}

fn answer(io: &mut Loop) -> Frame<f64> {
    decode(&io.output.pop().expect("an answer")).unwrap()
}

#[test]
fn the_server_evaluates_like_the_flight_computer_and_answers_retries_from_its_cache() {
    let config = paper_config();
    let mut server = Server::new(&config).unwrap();
    let mut reference = FlightComputer::new(&config).unwrap();
    let mut io = Loop::default();
    // Frames before the handshake are dropped.
    io.input.extend(wire(&sensor(0, 0)));
    assert_eq!(server.poll(&mut io), Ok(Poll::NoSession));
    io.input.extend(wire(&hello(&config, 1)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    assert!(matches!(
        answer(&mut io),
        Frame::HelloReply(HelloReply {
            refusal: None,
            session: 1,
            ..
        })
    ));
    for k in 0..3_u32 {
        io.input.extend(wire(&sensor(k, i64::from(k) * 1_000_000)));
        assert_eq!(server.poll(&mut io), Ok(Poll::Evaluated(k)));
        let Frame::Sensor(m) = sensor(k, i64::from(k) * 1_000_000) else {
            unreachable!()
        };
        let command = reference.tick(&m.frame);
        let Frame::Actuator(reply) = answer(&mut io) else {
            panic!("not an actuator frame")
        };
        assert_eq!(reply.counter, k);
        assert!(reply.full);
        assert_eq!(reply.telemetry.command, command);
        assert_eq!(reply.telemetry, *reference.telemetry());
    }
    // A retry of the last frame: the same bytes again, nothing evaluated.
    io.input.extend(wire(&sensor(2, 2_000_000)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Repeated(2)));
    assert_eq!(server.computer().telemetry().ticks, 3);
    // A replayed older frame and a frame from the future are dropped.
    io.input.extend(wire(&sensor(1, 1_000_000)));
    assert_eq!(server.poll(&mut io), Ok(Poll::OutOfSequence(1)));
    io.input.extend(wire(&sensor(9, 9_000_000)));
    assert_eq!(server.poll(&mut io), Ok(Poll::OutOfSequence(9)));
    // A corrupted frame is dropped with its reason.
    let mut bad = wire(&sensor(3, 3_000_000));
    // A flipped bit that leaves no delimiter inside the frame.
    bad[10] = if bad[10] == 0x01 {
        0x03
    } else {
        bad[10] ^ 0x01
    };
    io.input.extend(bad);
    assert!(matches!(server.poll(&mut io), Ok(Poll::Rejected(_))));
    let stats = server.stats();
    assert_eq!(
        (
            stats.evaluated,
            stats.repeated,
            stats.out_of_sequence,
            stats.rejected
        ),
        (3, 1, 3, 1)
    );
    // A repeated Hello of the same session keeps the state.
    io.input.extend(wire(&hello(&config, 1)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    assert_eq!(server.computer().telemetry().ticks, 3);
    io.output.clear();
    // A stranger's Hello, sensor frame or Bye (another session) is dropped unanswered, and
    // the session goes on.
    io.input.extend(wire(&hello(&config, 2)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Foreign));
    io.input.extend(wire(&sensor_of(2, 3, 3_000_000)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Foreign));
    io.input.extend(wire(&Frame::<f64>::Bye { session: 2 }));
    assert_eq!(server.poll(&mut io), Ok(Poll::Foreign));
    assert!(io.output.is_empty(), "a stranger was answered");
    assert_eq!(server.computer().telemetry().ticks, 3);
    assert_eq!(server.stats().foreign, 3);
    io.input.extend(wire(&sensor(3, 3_000_000)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Evaluated(3)));
    // The session's own Bye ends it; then a new session starts from a reset computer.
    io.input.extend(wire(&Frame::<f64>::Bye { session: 1 }));
    assert_eq!(server.poll(&mut io), Ok(Poll::Ended));
    assert_eq!(server.poll(&mut io), Ok(Poll::Idle));
    io.input.extend(wire(&hello(&config, 2)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    assert_eq!(server.computer().telemetry().ticks, 0);
}

#[test]
fn a_hello_of_another_version_during_a_session_is_not_answered() {
    let config = paper_config();
    let mut server = Server::new(&config).unwrap();
    let mut io = Loop::default();
    io.input.extend(wire(&hello(&config, 5)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    io.output.clear();
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = hello(&config, 6).write_raw(&mut raw).unwrap();
    raw[1] = VERSION + 1;
    let crc = crc32(&raw[..len - 4]);
    raw[len - 4..len].copy_from_slice(&crc.to_le_bytes());
    let mut stuffed = vec![0_u8; MAX_WIRE_LEN];
    let n = cobs::encode(&raw[..len], &mut stuffed);
    stuffed.truncate(n);
    stuffed.push(0);
    io.input.extend(stuffed);
    assert_eq!(server.poll(&mut io), Ok(Poll::Foreign));
    assert!(
        io.output.is_empty(),
        "the refusal told a stranger the hashes"
    );
    assert!(server.in_session());
}

#[test]
fn each_datagram_is_parsed_on_its_own() {
    let config = paper_config();
    let mut server = Server::new(&config).unwrap();
    let mut io = Loop::default();
    // A stray byte in one datagram does not spoil the frame of the next.
    assert!(matches!(
        server.receive(&[0x01], &mut io),
        Ok(Poll::Rejected(_))
    ));
    assert_eq!(
        server.receive(&wire(&hello(&config, 9)), &mut io),
        Ok(Poll::Handshake(None))
    );
    assert!(matches!(
        server.receive(&[0x01, 0x02], &mut io),
        Ok(Poll::Rejected(_))
    ));
    assert_eq!(
        server.receive(&wire(&sensor_of(9, 0, 0)), &mut io),
        Ok(Poll::Evaluated(0))
    );
}

#[test]
fn the_server_refuses_another_plan_precision_period_or_version() {
    let config = paper_config();
    let mut server = Server::new(&config).unwrap();
    let mut io = Loop::default();
    let Frame::Hello(good) = hello(&config, 5) else {
        unreachable!()
    };
    let f32_config = Config::standard(PAPER_PLAN_F32, 1_000_000);
    for (hello, refusal) in [
        (
            Hello {
                plan_hash: good.plan_hash ^ 1,
                ..good
            },
            Refusal::Plan,
        ),
        (
            Hello {
                parameter_hash: good.parameter_hash.wrapping_add(1),
                ..good
            },
            Refusal::Parameters,
        ),
        (
            Hello {
                period_nanos: 2_000_000,
                ..good
            },
            Refusal::Period,
        ),
        (
            Hello {
                precision: Precision::F32,
                plan_hash: plan_hash(&f32_config.plan),
                ..good
            },
            Refusal::Precision,
        ),
    ] {
        io.input.extend(wire(&Frame::<f64>::Hello(hello)));
        assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(Some(refusal))));
        let Frame::HelloReply(reply) = answer(&mut io) else {
            panic!("no reply")
        };
        assert_eq!(reply.refusal, Some(refusal));
        assert_eq!(reply.plan_hash, good.plan_hash);
        // No session: sensor frames are dropped.
        io.input.extend(wire(&sensor(0, 0)));
        assert_eq!(server.poll(&mut io), Ok(Poll::NoSession));
    }
    // A Hello of another version is refused in this side's version.
    let mut other = raw(&Frame::<f64>::Hello(good));
    other[1] = VERSION + 1;
    let len = other.len();
    let crc = crc32(&other[..len - 4]);
    other[len - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut stuffed = vec![0_u8; MAX_WIRE_LEN];
    let n = cobs::encode(&other, &mut stuffed);
    io.input.extend(&stuffed[..n]);
    io.input.push_back(0);
    assert_eq!(
        server.poll(&mut io),
        Ok(Poll::Handshake(Some(Refusal::Version)))
    );
    let Frame::HelloReply(reply) = answer(&mut io) else {
        panic!("no reply")
    };
    assert_eq!(reply.refusal, Some(Refusal::Version));
    // The f32 plan hashes differently from the f64 one: precision is part of the plan.
    assert_ne!(plan_hash(&f32_config.plan), good.plan_hash);
}

#[test]
fn noise_without_delimiters_does_not_hold_the_server() {
    let mut server = Server::new(&paper_config()).unwrap();
    let mut io = Loop::default();
    io.input
        .extend(std::iter::repeat_n(0x55_u8, 10 * MAX_WIRE_LEN));
    assert_eq!(server.poll(&mut io), Ok(Poll::Idle));
    assert!(io.input.len() < 10 * MAX_WIRE_LEN);
}

#[test]
fn a_firmware_configuration_rounded_from_f64_hashes_like_the_simulators() {
    // What the simulator sends for the paper scenario in f32 is `Config::cast::<f32>` of its f64
    // configuration; a firmware that rounds the same f64 values matches it bit for bit, one
    // that computes its parameters in f32 does not (`impact_window` is derived).
    let rounded: Config<f32, { dfmav_control::PAPER_PHASES }> = paper_config().cast();
    let computed = Config::standard(PAPER_PLAN_F32, 1_000_000);
    assert_eq!(plan_hash(&rounded.plan), plan_hash(&computed.plan));
    assert_ne!(parameter_hash(&rounded), parameter_hash(&computed));
    assert_ne!(rounded.params.impact_window, computed.params.impact_window);
    assert_eq!(
        dfmav_link::Server::new(&rounded).unwrap().parameter_hash(),
        parameter_hash(&rounded)
    );
}
