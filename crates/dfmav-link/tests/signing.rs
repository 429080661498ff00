//! Signed links (`docs/hil.md`, "Authentication"): every frame signed and checked, played-back
//! frames refused, and a side without the key heard only as far as "link key".

use dfmav_control::{Config, FlightComputer, PAPER_PHASES, PAPER_PLAN_F64};
use dfmav_link::{
    DecodeError, Frame, Hello, HelloReply, LinkKey, MAX_FRAME_LEN, MAX_WIRE_LEN, Poll, Precision,
    Refusal, SIGNATURE_LEN, SIGNED, Server, Signature, decode, decode_with, encode, encode_signed,
    frame_size, parameter_hash, plan_hash,
};
use proptest::prelude::*;

const KEY: LinkKey = LinkKey::new([
    0x3c, 0x91, 0x07, 0xe2, 0x5a, 0x18, 0xc4, 0x6f, 0xd0, 0x2b, 0x77, 0x43, 0x9e, 0x05, 0xba, 0x61,
]);
const OTHER: LinkKey = LinkKey::new([0x11; 16]);

mod common;
use common::{Loop, sensor_of};

fn config() -> Config<f64, PAPER_PHASES> {
    Config::standard(PAPER_PLAN_F64, 1_000_000)
}

fn hello(session: u32) -> Frame<f64> {
    let config = config();
    Frame::Hello(Hello {
        precision: Precision::F64,
        session,
        period_nanos: config.period_nanos,
        plan_hash: plan_hash(&config.plan),
        parameter_hash: parameter_hash(&config),
        telemetry: false,
    })
}

fn sensor(session: u32, counter: u32) -> Frame<f64> {
    sensor_of(session, counter, i64::from(counter) * 1_000_000)
}

fn signed(frame: &Frame<f64>, key: &LinkKey, timestamp: u64) -> Vec<u8> {
    let mut out = [0_u8; MAX_WIRE_LEN];
    let len = encode_signed(frame, key, timestamp, &mut out).unwrap();
    out[..len].to_vec()
}

fn unsigned(frame: &Frame<f64>) -> Vec<u8> {
    let mut out = [0_u8; MAX_WIRE_LEN];
    let len = encode(frame, &mut out).unwrap();
    out[..len].to_vec()
}

/// The last frame the server sent, checked with `key`.
fn answer(io: &mut Loop, key: Option<&LinkKey>) -> (Frame<f64>, Signature) {
    let received = decode_with::<f64>(&io.output.pop().expect("an answer"), key).unwrap();
    (received.frame, received.signature)
}

fn verified(signature: Signature) -> u64 {
    match signature {
        Signature::Verified(timestamp) => timestamp,
        other => panic!("not verified: {other:?}"),
    }
}

#[test]
fn a_signed_frame_carries_its_timestamp_and_tag_after_the_crc() {
    let frame = sensor(9, 3);
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = frame
        .write_signed(&mut raw, &KEY, 0x0102_0304_0506_0708)
        .unwrap();
    let plain = frame_size(dfmav_link::Kind::Sensor, Precision::F64, false);
    assert_eq!(len, plain + SIGNATURE_LEN);
    assert_eq!(raw[2], dfmav_link::Kind::Sensor as u8 | SIGNED);
    assert_eq!(
        raw[plain..plain + 8],
        0x0102_0304_0506_0708_u64.to_le_bytes()
    );
    assert_eq!(
        raw[plain + 8..len],
        KEY.tag(&raw[..plain + 8]).to_le_bytes(),
        "the tag is SipHash-2-4 of everything before it"
    );
    // The unsigned frame's bytes are unchanged: the payload is the same, only the kind byte's
    // flag and so the CRC differ.
    let mut plain_raw = [0_u8; MAX_FRAME_LEN];
    assert_eq!(frame.write_raw(&mut plain_raw), Some(plain));
    assert_eq!(raw[3..plain - 4], plain_raw[3..plain - 4]);
    // Decoded with the key: the frame and its timestamp; without: unchecked, and the unsigned
    // decoders refuse it.
    let wire = signed(&frame, &KEY, 77);
    let received = decode_with::<f64>(&wire, Some(&KEY)).unwrap();
    assert_eq!(received.frame, frame);
    assert_eq!(received.signature, Signature::Verified(77));
    assert_eq!(
        decode_with::<f64>(&wire, None).unwrap().signature,
        Signature::Unchecked
    );
    assert_eq!(decode::<f64>(&wire), Err(DecodeError::Signed));
    assert_eq!(
        decode_with::<f64>(&wire, Some(&OTHER)),
        Err(DecodeError::Signature)
    );
    assert_eq!(
        decode_with::<f64>(&unsigned(&frame), Some(&KEY))
            .unwrap()
            .signature,
        Signature::Unsigned
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A forger who flips any bit and mends the CRC still fails the tag.
    #[test]
    fn any_altered_bit_fails_the_signature(
        counter in any::<u32>(),
        timestamp in 1_u64..,
        bit in 0_usize..(8 * (frame_size(dfmav_link::Kind::Sensor, Precision::F64, false) + SIGNATURE_LEN)),
    ) {
        let frame = sensor(5, counter);
        let mut raw = [0_u8; MAX_FRAME_LEN];
        let len = frame.write_signed(&mut raw, &KEY, timestamp).unwrap();
        raw[bit / 8] ^= 1 << (bit % 8);
        // Mend the CRC over the altered bytes, as a forger would.
        let crc_at = len - SIGNATURE_LEN - 4;
        if bit / 8 < crc_at {
            let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&raw[..crc_at]);
            raw[crc_at..crc_at + 4].copy_from_slice(&crc.to_le_bytes());
        }
        let result = Frame::<f64>::open(&raw[..len], Some(&KEY));
        prop_assert!(
            !matches!(result, Ok(r) if matches!(r.signature, Signature::Verified(_))),
            "bit {bit}: {result:?}"
        );
    }

    #[test]
    fn random_bytes_never_panic_a_keyed_decoder(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_with::<f64>(&bytes, Some(&KEY));
        let _ = decode_with::<f32>(&bytes, Some(&KEY));
        let _ = Frame::<f64>::open(&bytes, Some(&KEY));
    }
}

#[test]
fn a_keyed_session_evaluates_like_the_flight_computer_and_refuses_played_back_frames() {
    let config = config();
    let mut server = Server::keyed(&config, KEY).unwrap();
    let mut reference = FlightComputer::new(&config).unwrap();
    let mut io = Loop::default();
    io.input.extend(signed(&hello(41), &KEY, 1_000));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    let (reply, signature) = answer(&mut io, Some(&KEY));
    assert!(matches!(
        reply,
        Frame::HelloReply(HelloReply {
            refusal: None,
            session: 41,
            ..
        })
    ));
    let mut last_answer = verified(signature);

    let mut captured = Vec::new();
    for counter in 0..50 {
        let wire = signed(&sensor(41, counter), &KEY, 2_000 + u64::from(counter));
        captured.push(wire.clone());
        io.input.extend(wire);
        assert_eq!(server.poll(&mut io), Ok(Poll::Evaluated(counter)));
        let (frame, signature) = answer(&mut io, Some(&KEY));
        let Frame::Sensor(m) = sensor(41, counter) else {
            unreachable!()
        };
        let expected = reference.tick(&m.frame);
        let Frame::Actuator(a) = frame else {
            panic!("{frame:?}")
        };
        assert_eq!(a.telemetry.command, expected);
        // Every answer is signed later than the one before.
        let t = verified(signature);
        assert!(t > last_answer, "{t} after {last_answer}");
        last_answer = t;
    }
    // A retry is signed afresh by the simulator and answered from the cache, signed afresh.
    io.input.extend(signed(&sensor(41, 49), &KEY, 3_000));
    assert_eq!(server.poll(&mut io), Ok(Poll::Repeated(49)));
    let (frame, signature) = answer(&mut io, Some(&KEY));
    assert!(matches!(frame, Frame::Actuator(a) if a.counter == 49));
    assert!(verified(signature) > last_answer);

    // Played back: any recorded frame, the last one included, and the Hello.
    for wire in captured.iter().chain([&signed(&hello(41), &KEY, 1_000)]) {
        let before = server.stats().evaluated;
        io.input.extend(wire.iter().copied());
        assert_eq!(server.poll(&mut io), Ok(Poll::Replayed));
        assert_eq!(server.stats().evaluated, before);
    }
    assert!(io.output.is_empty(), "a replay is not answered");
    assert_eq!(server.stats().replayed, 51);

    // Unsigned frames, frames of another key, and a forged Bye do nothing.
    io.input.extend(unsigned(&sensor(41, 50)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Unauthenticated));
    io.input.extend(signed(&sensor(41, 50), &OTHER, 9_000));
    assert_eq!(server.poll(&mut io), Ok(Poll::Unauthenticated));
    io.input
        .extend(unsigned(&Frame::<f64>::Bye { session: 41 }));
    assert_eq!(server.poll(&mut io), Ok(Poll::Unauthenticated));
    io.input.extend(unsigned(&hello(7)));
    assert_eq!(
        server.poll(&mut io),
        Ok(Poll::Unauthenticated),
        "a session is open"
    );
    assert!(io.output.is_empty());
    assert_eq!(server.stats().unauthenticated, 4);
    assert!(server.in_session());
    // The session goes on where it was.
    io.input.extend(signed(&sensor(41, 50), &KEY, 9_001));
    assert_eq!(server.poll(&mut io), Ok(Poll::Evaluated(50)));
    // Only its own signed Bye ends it.
    io.input
        .extend(signed(&Frame::<f64>::Bye { session: 41 }, &KEY, 9_002));
    assert_eq!(server.poll(&mut io), Ok(Poll::Ended));
}

#[test]
fn a_side_without_the_key_hears_only_that_the_link_key_differs() {
    let config = config();
    // A keyed flight computer, an unkeyed simulator: refused, nothing of the configuration.
    let mut keyed = Server::keyed(&config, KEY).unwrap();
    let mut io = Loop::default();
    io.input.extend(unsigned(&hello(3)));
    assert_eq!(
        keyed.poll(&mut io),
        Ok(Poll::Handshake(Some(Refusal::Authentication)))
    );
    let (reply, signature) = answer(&mut io, None);
    assert_eq!(signature, Signature::Unsigned);
    assert_eq!(
        reply,
        Frame::HelloReply(HelloReply {
            precision: Precision::F64,
            refusal: Some(Refusal::Authentication),
            session: 3,
            period_nanos: 0,
            plan_hash: 0,
            parameter_hash: 0,
        })
    );
    assert!(!keyed.in_session());
    // A Hello of another version: refused in this side's version, and blind.
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = hello(3).write_raw(&mut raw).unwrap();
    raw[1] = 1;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&raw[..len - 4]);
    raw[len - 4..len].copy_from_slice(&crc.to_le_bytes());
    let mut stuffed = vec![0_u8; MAX_WIRE_LEN];
    let n = cobs::encode(&raw[..len], &mut stuffed);
    io.input.extend(&stuffed[..n]);
    io.input.push_back(0);
    assert_eq!(
        keyed.poll(&mut io),
        Ok(Poll::Handshake(Some(Refusal::Version)))
    );
    let (reply, _) = answer(&mut io, None);
    assert!(matches!(
        reply,
        Frame::HelloReply(HelloReply {
            plan_hash: 0,
            parameter_hash: 0,
            period_nanos: 0,
            ..
        })
    ));

    // An unkeyed flight computer, a keyed simulator: refused the same way.
    let mut plain = Server::new(&config).unwrap();
    io.input.extend(signed(&hello(4), &KEY, 10));
    assert_eq!(
        plain.poll(&mut io),
        Ok(Poll::Handshake(Some(Refusal::Authentication)))
    );
    let (reply, _) = answer(&mut io, Some(&KEY));
    assert!(matches!(
        reply,
        Frame::HelloReply(HelloReply {
            refusal: Some(Refusal::Authentication),
            session: 4,
            plan_hash: 0,
            ..
        })
    ));
    // Its session then refuses signed frames it cannot check.
    io.input.extend(unsigned(&hello(5)));
    assert_eq!(plain.poll(&mut io), Ok(Poll::Handshake(None)));
    io.input.extend(signed(&sensor(5, 0), &KEY, 11));
    assert_eq!(plain.poll(&mut io), Ok(Poll::Unauthenticated));
}

#[test]
fn a_keyed_server_refuses_frames_recorded_before_its_floor() {
    let mut server = Server::keyed(&config(), KEY).unwrap();
    server.refuse_until(5_000);
    let mut io = Loop::default();
    io.input.extend(signed(&hello(8), &KEY, 5_000));
    assert_eq!(server.poll(&mut io), Ok(Poll::Replayed));
    io.input.extend(signed(&hello(8), &KEY, 5_001));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    // The next session's frames must be later than this one's.
    io.input
        .extend(signed(&Frame::<f64>::Bye { session: 8 }, &KEY, 6_000));
    assert_eq!(server.poll(&mut io), Ok(Poll::Ended));
    io.input.extend(signed(&hello(9), &KEY, 5_500));
    assert_eq!(server.poll(&mut io), Ok(Poll::Replayed));
}
