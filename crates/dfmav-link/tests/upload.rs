//! The configuration upload: a server built for one configuration flies another once its
//! records arrive in order and validate; anything else leaves the configuration it flies.

use dfmav_control::{
    ApproachSpec, Config, EstimatorConfig, PAPER_PHASES, PAPER_PLAN_F64, robust_plan,
};
use dfmav_link::upload::{RECORD_MAX, record_count, write_record};
use dfmav_link::{
    Frame, Hello, Poll, Precision, Refusal, Server, UploadMessage, UploadStatus, WireReal, decode,
    encode, parameter_hash, plan_hash,
};
use proptest::prelude::*;

mod common;
use common::{Loop, sensor_of};

fn wire<T: WireReal>(frame: &Frame<T>) -> Vec<u8> {
    let mut out = vec![0_u8; dfmav_link::MAX_WIRE_LEN];
    let len = encode(frame, &mut out).unwrap();
    out.truncate(len);
    out
}

fn paper() -> Config<f64, PAPER_PHASES> {
    Config::standard(PAPER_PLAN_F64, 1_000_000)
}

/// The robust plan with the IMU's estimator, a compensated latency and other gains: every
/// record differs from the paper configuration's.
fn robust() -> Config<f64, PAPER_PHASES> {
    let base = paper();
    let (plan, _) = robust_plan(&base.params, &base.intervals, &ApproachSpec::standard()).unwrap();
    let mut config = Config {
        plan: plan.resized(),
        estimator: Some(EstimatorConfig::standard(10, 10)),
        period_nanos: 2_000_000,
        ..base
    };
    config.free_flight.height_gain *= 1.25;
    config.contact.stiffness *= 0.75;
    config.params.mass *= 1.1;
    config.limits.speed *= 2.0;
    config
}

fn hello<T: WireReal, const N: usize>(config: &Config<T, N>, session: u32) -> Frame<T> {
    Frame::Hello(Hello {
        precision: T::PRECISION,
        session,
        period_nanos: config.period_nanos,
        plan_hash: plan_hash(&config.plan),
        parameter_hash: parameter_hash(config),
        telemetry: true,
    })
}

/// The upload's records of `config`, in order.
fn records<T: WireReal, const N: usize>(config: &Config<T, N>, session: u32) -> Vec<UploadMessage> {
    let count = record_count(config);
    (0..count)
        .map(|index| {
            let mut body = [0_u8; RECORD_MAX];
            let len = write_record(config, index, &mut body).expect("a record");
            UploadMessage {
                session,
                index: u8::try_from(index).unwrap(),
                count: u8::try_from(count).unwrap(),
                len: u8::try_from(len).unwrap(),
                body,
            }
        })
        .collect()
}

/// Sends one frame and returns the server's poll and its answer, if any.
fn send<T: WireReal, const N: usize>(
    server: &mut Server<T, N>,
    io: &mut Loop,
    frame: &Frame<T>,
) -> (Poll, Option<Frame<T>>) {
    io.input.extend(wire(frame));
    let poll = server.poll(io).unwrap();
    let answer = io.output.pop().map(|bytes| decode::<T>(&bytes).unwrap());
    assert!(io.output.is_empty());
    (poll, answer)
}

fn ack<T: WireReal, const N: usize>(
    server: &mut Server<T, N>,
    io: &mut Loop,
    message: UploadMessage,
) -> dfmav_link::UploadAck {
    match send(server, io, &Frame::Upload(message)) {
        (Poll::Uploaded(status), Some(Frame::UploadAck(ack))) => {
            assert_eq!(ack.status, status);
            assert_eq!((ack.session, ack.index), (message.session, message.index));
            ack
        }
        other => panic!("not an upload answer: {other:?}"),
    }
}

/// The configuration a server flies, as its records (the way it was received).
fn flown<T: WireReal, const N: usize>(server: &Server<T, N>) -> Vec<Vec<u8>> {
    records(server.config(), 0)
        .iter()
        .map(|m| m.record().to_vec())
        .collect()
}

/// Uploads `config` whole: every record stored, the last one accepted.
fn upload_whole<T: WireReal, const N: usize>(
    server: &mut Server<T, N>,
    io: &mut Loop,
    config: &Config<T, N>,
    session: u32,
) -> UploadStatus {
    let mut status = UploadStatus::Refused;
    for message in records(config, session) {
        status = ack(server, io, message).status;
    }
    status
}

fn as_sent(messages: &[UploadMessage]) -> Vec<Vec<u8>> {
    messages.iter().map(|m| m.record().to_vec()).collect()
}

#[test]
fn an_uploaded_configuration_is_flown_with_the_senders_hashes() {
    let mut server = Server::new(&paper()).unwrap();
    let mut io = Loop::default();
    let target = robust();
    // The handshake for the robust configuration is refused: the server flies the paper one.
    let (poll, _) = send(&mut server, &mut io, &hello(&target, 7));
    assert_eq!(poll, Poll::Handshake(Some(Refusal::Period)));
    let messages = records(&target, 7);
    assert_eq!(messages.len(), 3 + target.plan.len());
    for (k, message) in messages.iter().enumerate() {
        let answer = ack(&mut server, &mut io, *message);
        if k + 1 < messages.len() {
            assert_eq!(answer.status, UploadStatus::Stored, "record {k}");
            assert_eq!(answer.plan_hash, plan_hash(&paper().plan), "record {k}");
        } else {
            assert_eq!(
                answer.status,
                UploadStatus::Accepted,
                "{}",
                answer.text.as_str()
            );
            assert_eq!(answer.plan_hash, plan_hash(&target.plan));
            assert_eq!(answer.parameter_hash, parameter_hash(&target));
        }
    }
    // A retry of the last record is answered again, nothing else happens.
    let again = ack(&mut server, &mut io, *messages.last().unwrap());
    assert_eq!(again.status, UploadStatus::Accepted);
    assert_eq!(server.stats().uploads, 1);
    assert_eq!(flown(&server), as_sent(&messages));
    assert_eq!(server.plan_hash(), plan_hash(&target.plan));
    // A record past the count (one more phase) is refused unread: the configuration flown
    // stays the one its hashes are of.
    let mut extra = *messages.last().unwrap();
    extra.index += 1;
    let answer = ack(&mut server, &mut io, extra);
    assert_eq!(answer.status, UploadStatus::Refused);
    assert_eq!(
        answer.text.as_str(),
        "more records than the upload announced"
    );
    assert!(server.flyable());
    assert_eq!(flown(&server), as_sent(&messages));
    assert_eq!(server.plan_hash(), plan_hash(&target.plan));
    // The same handshake is now accepted, and the computer flies the estimator it was sent.
    let (poll, _) = send(&mut server, &mut io, &hello(&target, 7));
    assert_eq!(poll, Poll::Handshake(None));
    assert!(server.computer().estimates());
    let (poll, answer) = send(&mut server, &mut io, &sensor_of(7, 0, 0));
    assert_eq!(poll, Poll::Evaluated(0));
    let Some(Frame::Actuator(reply)) = answer else {
        panic!("no actuator frame")
    };
    assert!(reply.estimate.is_some());
}

#[test]
fn an_f32_target_receives_the_senders_rounding_bit_for_bit() {
    // The simulator rounds its f64 configuration once (`Config::cast`) and sends the f32
    // values; the target derives nothing, so its hashes are the simulator's.
    let target: Config<f32, PAPER_PHASES> = robust().cast();
    let mut server = Server::new(&paper().cast::<f32>()).unwrap();
    let mut io = Loop::default();
    let messages = records(&target, 1);
    for message in &messages {
        ack(&mut server, &mut io, *message);
    }
    assert_eq!(server.plan_hash(), plan_hash(&target.plan));
    assert_eq!(server.parameter_hash(), parameter_hash(&target));
    assert_eq!(flown(&server), as_sent(&messages));
    let (poll, _) = send(&mut server, &mut io, &hello(&target, 2));
    assert_eq!(poll, Poll::Handshake(None));
}

/// Makes a configuration invalid in one field.
type Spoil = fn(&mut Config<f64, PAPER_PHASES>);

#[test]
fn a_refused_value_is_named_and_nothing_half_written_is_flown() {
    let before = flown(&Server::new(&paper()).unwrap());
    let cases: [(Spoil, &str); 4] = [
        (
            |c| c.params.mass = -1.0,
            "params.mass: must be greater than 0",
        ),
        (|c| c.contact.stiffness = f64::NAN, "gains."),
        (
            |c| {
                let mut plan = c.plan;
                plan.clear();
                for (k, phase) in c.plan.phases().enumerate() {
                    let mut phase = *phase;
                    if k == 3 {
                        phase.value = dfmav_control::Source::Given(f64::INFINITY);
                    }
                    plan.try_push(phase).unwrap();
                }
                c.plan = plan;
            },
            "plan.phase[3]: ",
        ),
        (|c| c.latency_ticks = 1000, "latency_ticks: 1000"),
    ];
    for (session, (spoil, expected)) in (1..).zip(cases) {
        let mut server = Server::new(&paper()).unwrap();
        let mut io = Loop::default();
        let mut target = robust();
        spoil(&mut target);
        let messages = records(&target, session);
        let mut last = None;
        for message in &messages {
            let answer = ack(&mut server, &mut io, *message);
            last = Some(answer);
            if answer.status != UploadStatus::Stored {
                break;
            }
        }
        let last = last.unwrap();
        assert_eq!(last.status, UploadStatus::Refused, "{expected}");
        assert!(
            last.text.as_str().starts_with(expected),
            "{:?} does not start with {expected:?}",
            last.text.as_str()
        );
        assert_eq!(server.stats().upload_refusals, 1);
        // The records before the refused one are in the computer's configuration (the target
        // holds one): it is not flown, every session is refused until an upload validates.
        assert!(!server.flyable(), "{expected}");
        assert_eq!(server.plan_hash(), plan_hash(&paper().plan));
        let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 99));
        assert_eq!(
            poll,
            Poll::Handshake(Some(Refusal::Parameters)),
            "{expected}"
        );
        assert_eq!(
            upload_whole(&mut server, &mut io, &paper(), 100),
            UploadStatus::Accepted
        );
        assert_eq!(flown(&server), before, "{expected}");
        let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 101));
        assert_eq!(poll, Poll::Handshake(None), "{expected}");
    }
}

#[test]
fn records_out_of_order_foreign_or_during_a_flight_change_nothing() {
    let mut server = Server::new(&paper()).unwrap();
    let mut io = Loop::default();
    let before = flown(&server);
    let messages = records(&robust(), 5);
    // No upload in progress: only record 0 starts one.
    let answer = ack(&mut server, &mut io, messages[1]);
    assert_eq!(answer.status, UploadStatus::OutOfOrder);
    assert!(answer.text.as_str().contains("expected record 0"));
    assert_eq!(
        ack(&mut server, &mut io, messages[0]).status,
        UploadStatus::Stored
    );
    let answer = ack(&mut server, &mut io, messages[2]);
    assert_eq!(answer.status, UploadStatus::OutOfOrder);
    assert_eq!(answer.text.as_str(), "expected record 1");
    // Another simulator's record mid-upload is dropped unanswered.
    let mut stranger = messages[1];
    stranger.session = 6;
    io.input.extend(wire(&Frame::<f64>::Upload(stranger)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Foreign));
    assert!(io.output.is_empty());
    // A Hello abandons the upload, whose record 0 is in the computer's configuration: no
    // session until a whole upload validates.
    let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 5));
    assert_eq!(poll, Poll::Handshake(Some(Refusal::Parameters)));
    assert!(!server.flyable());
    assert_eq!(
        upload_whole(&mut server, &mut io, &paper(), 5),
        UploadStatus::Accepted
    );
    let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 5));
    assert_eq!(poll, Poll::Handshake(None));
    assert_eq!(flown(&server), before);
    // During the session every record is refused as busy, and the session goes on.
    for message in &messages {
        let answer = ack(&mut server, &mut io, *message);
        assert_eq!(answer.status, UploadStatus::Busy);
        assert!(answer.text.as_str().contains("flight session"));
    }
    let (poll, _) = send(&mut server, &mut io, &sensor_of(5, 0, 0));
    assert_eq!(poll, Poll::Evaluated(0));
    assert_eq!(flown(&server), before);
    assert_eq!(server.stats().uploads, 1);
}

#[test]
fn a_plan_larger_than_the_target_holds_is_refused_at_record_0() {
    let base = paper();
    let (plan, _) = robust_plan(&base.params, &base.intervals, &ApproachSpec::standard()).unwrap();
    let small: Config<f64, 17> = Config {
        plan,
        ..Config::standard(PAPER_PLAN_F64.resized(), 1_000_000)
    };
    let mut server = Server::new(&small).unwrap();
    let mut io = Loop::default();
    let answer = ack(&mut server, &mut io, records(&paper(), 1)[0]);
    assert_eq!(answer.status, UploadStatus::Refused);
    assert!(
        answer.text.as_str().contains("more phases than"),
        "{}",
        answer.text.as_str()
    );
}

#[test]
fn a_phase_name_the_target_does_not_know_is_refused() {
    let mut message = records(&paper(), 1)[3];
    // Record 3 starts with phase 0's name: its length, then its bytes.
    let len = usize::from(message.body[0]);
    assert!(len > 0);
    message.body[1] = b'#';
    let mut server = Server::new(&paper()).unwrap();
    let mut io = Loop::default();
    ack(&mut server, &mut io, records(&paper(), 1)[0]);
    ack(&mut server, &mut io, records(&paper(), 1)[1]);
    ack(&mut server, &mut io, records(&paper(), 1)[2]);
    let answer = ack(&mut server, &mut io, message);
    assert_eq!(answer.status, UploadStatus::Refused);
    assert!(
        answer.text.as_str().starts_with("plan.phase[0]"),
        "{}",
        answer.text.as_str()
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Any bytes in any record, in any order: no panic, every record answered, and the
    /// server flies the paper configuration or a whole one that validated, or none (every
    /// session refused) until a whole upload validates.
    #[test]
    fn hostile_records_never_panic_nor_leave_a_half_configuration(
        records_sent in proptest::collection::vec(
            (0_u8..24, 0_u8..24, proptest::collection::vec(any::<u8>(), 0..RECORD_MAX)),
            1..40,
        ),
        corrupt_real_records in any::<bool>(),
    ) {
        let mut server = Server::new(&paper()).unwrap();
        let mut io = Loop::default();
        let real = records(&robust(), 3);
        for (k, (index, count, bytes)) in records_sent.into_iter().enumerate() {
            let mut message = if corrupt_real_records {
                real[k % real.len()]
            } else {
                let mut body = [0_u8; RECORD_MAX];
                body[..bytes.len()].copy_from_slice(&bytes);
                UploadMessage {
                    session: 3,
                    index,
                    count,
                    len: u8::try_from(bytes.len()).unwrap(),
                    body,
                }
            };
            if corrupt_real_records && !bytes.is_empty() {
                let at = usize::from(bytes[0]) % usize::from(message.len.max(1));
                message.body[at] ^= bytes.get(1).copied().unwrap_or(1).max(1);
            }
            let answer = ack(&mut server, &mut io, message);
            prop_assert!(answer.text.as_str().len() <= dfmav_link::upload::TEXT_MAX);
        }
        // A Hello ends an upload in progress; the next one is for what is flown then.
        send(&mut server, &mut io, &hello(&paper(), 4));
        let flown_hello = hello(server.config(), 4);
        let (poll, _) = send(&mut server, &mut io, &flown_hello);
        if server.flyable() {
            let flown_hashes = (server.plan_hash(), server.parameter_hash());
            prop_assert_eq!(flown_hashes, (plan_hash(&server.config().plan), parameter_hash(server.config())));
            prop_assert!(server.config().validate().is_ok());
            prop_assert_eq!(poll, Poll::Handshake(None));
            if server.stats().uploads == 0 {
                prop_assert_eq!(flown_hashes, (plan_hash(&paper().plan), parameter_hash(&paper())));
            }
        } else {
            prop_assert!(matches!(poll, Poll::Handshake(Some(_))), "{:?}", poll);
            let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 5));
            prop_assert!(matches!(poll, Poll::Handshake(Some(_))), "{:?}", poll);
            prop_assert_eq!(upload_whole(&mut server, &mut io, &paper(), 6), UploadStatus::Accepted);
            let (poll, _) = send(&mut server, &mut io, &hello(&paper(), 6));
            prop_assert_eq!(poll, Poll::Handshake(None));
        }
    }
}

#[test]
fn a_precision_refusal_is_not_fixed_by_an_upload() {
    // An f32 image cannot fly an f64 configuration: the upload is for the configuration, the
    // precision is the image's.
    let mut server = Server::new(&paper().cast::<f32>()).unwrap();
    let mut io = Loop::default();
    assert_eq!(
        upload_whole(&mut server, &mut io, &robust().cast::<f32>(), 1),
        UploadStatus::Accepted
    );
    let mut hello = hello(&robust().cast::<f32>(), 1);
    if let Frame::Hello(h) = &mut hello {
        h.precision = Precision::F64;
    }
    let (poll, _) = send(&mut server, &mut io, &hello);
    assert_eq!(poll, Poll::Handshake(Some(Refusal::Precision)));
}
