//! The parameter protocol: list, get and set on an idle flight computer; refused during a
//! flight, refused by the validation, and the hash follows every change.

use dfmav_control::{Config, EstimatorConfig, PAPER_PHASES, PAPER_PLAN_F64};
use dfmav_link::upload::Text;
use dfmav_link::{
    Frame, Hello, ParamOp, ParamReply, ParamRequest, ParamStatus, Poll, Precision, Refusal, Server,
    WireReal, decode, encode, param, parameter_hash, plan_hash,
};

mod common;
use common::{Loop, sensor_of};

fn paper() -> Config<f64, PAPER_PHASES> {
    Config::standard(PAPER_PLAN_F64, 1_000_000)
}

fn wire<T: WireReal>(frame: &Frame<T>) -> Vec<u8> {
    let mut out = vec![0_u8; dfmav_link::MAX_WIRE_LEN];
    let len = encode(frame, &mut out).unwrap();
    out.truncate(len);
    out
}

fn request<T: WireReal, const N: usize>(
    server: &mut Server<T, N>,
    io: &mut Loop,
    op: ParamOp,
    index: u8,
    name: &str,
    value: T,
) -> (Poll, ParamReply<T>) {
    let mut text = Text::new();
    text.push(name);
    io.input.extend(wire(&Frame::Param(ParamRequest {
        session: 77,
        op,
        index,
        value,
        name: text,
    })));
    let poll = server.poll(io).unwrap();
    let Some(Frame::ParamReply(reply)) = io.output.pop().map(|b| decode::<T>(&b).unwrap()) else {
        panic!("no parameter reply: {poll:?}")
    };
    assert_eq!(reply.session, 77);
    (poll, reply)
}

fn hello<const N: usize>(config: &Config<f64, N>, session: u32) -> Frame<f64> {
    Frame::Hello(Hello {
        precision: Precision::F64,
        session,
        period_nanos: config.period_nanos,
        plan_hash: plan_hash(&config.plan),
        parameter_hash: parameter_hash(config),
        telemetry: false,
    })
}

#[test]
fn every_parameter_has_one_name_and_reads_back_its_field() {
    let mut config = paper();
    assert_eq!(param::count(&config), 22 + 8 + 8 + 3 + 4);
    config.estimator = Some(EstimatorConfig::standard(10, 10));
    assert_eq!(param::count(&config), 22 + 8 + 8 + 3 + 4 + 15);
    let mut names = std::collections::BTreeSet::new();
    for index in 0..param::count(&config) {
        let mut name = Text::new();
        assert!(param::name_of(&config, index, &mut name));
        assert!(names.insert(name.as_str().to_owned()), "{}", name.as_str());
        assert_eq!(param::index_of(&config, name.as_bytes()), Some(index));
        // A set of a distinct value moves exactly that value.
        let mut moved = config;
        let value = param::get(&config, index).unwrap() + 0.125;
        assert!(param::set(&mut moved, index, value));
        assert_eq!(param::get(&moved, index), Some(value));
        for other in (0..param::count(&config)).filter(|&k| k != index) {
            assert_eq!(param::get(&moved, other), param::get(&config, other));
        }
        assert_ne!(
            parameter_hash(&moved),
            parameter_hash(&config),
            "{}",
            name.as_str()
        );
    }
    let mut name = Text::new();
    assert!(!param::name_of(&config, param::count(&config), &mut name));
    assert_eq!(param::index_of(&config, b"params.mass"), Some(0));
    assert_eq!(param::get(&config, 0), Some(config.params.mass));
    let speed = param::index_of(&config, b"limits.speed").unwrap();
    assert_eq!(param::get(&config, speed), Some(config.limits.speed));
    assert!(names.contains("intervals.wall_position.upper"));
    assert!(names.contains("estimator.gate"));
    assert_eq!(param::index_of(&paper(), b"estimator.gate"), None);
}

#[test]
fn a_set_on_an_idle_vehicle_is_validated_flown_and_seen_by_the_next_handshake() {
    let mut server = Server::new(&paper()).unwrap();
    let mut io = Loop::default();
    // List: index by index until `Unknown`.
    let mut listed = Vec::new();
    for index in 0.. {
        let (_, reply) = request(&mut server, &mut io, ParamOp::Get, index, "", 0.0);
        if reply.status == ParamStatus::Unknown {
            break;
        }
        assert_eq!(reply.status, ParamStatus::Value);
        listed.push((reply.text.as_str().to_owned(), reply.value));
        assert_eq!(usize::from(reply.count), param::count(&paper()));
    }
    assert_eq!(listed.len(), param::count(&paper()));
    assert_eq!(listed[0], ("params.mass".to_owned(), paper().params.mass));
    // Set: the hash changes to the configuration's with the value.
    let (poll, reply) = request(&mut server, &mut io, ParamOp::Set, 0, "limits.speed", 40.0);
    assert_eq!(poll, Poll::Param(ParamStatus::Value, true));
    assert_eq!((reply.value, reply.text.as_str()), (40.0, "limits.speed"));
    let mut expected = paper();
    expected.limits.speed = 40.0;
    assert_eq!(reply.parameter_hash, parameter_hash(&expected));
    assert_eq!(server.parameter_hash(), parameter_hash(&expected));
    assert_eq!(&server.computer().config().plan, &paper().plan);
    // The next run's handshake sees it.
    io.input.extend(wire(&hello(&paper(), 1)));
    assert_eq!(
        server.poll(&mut io),
        Ok(Poll::Handshake(Some(Refusal::Parameters)))
    );
    io.output.clear();
    io.input.extend(wire(&hello(&expected, 2)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    io.output.clear();
    io.input.extend(wire(&Frame::<f64>::Bye { session: 2 }));
    assert_eq!(server.poll(&mut io), Ok(Poll::Ended));
    // Get by name.
    let (_, reply) = request(&mut server, &mut io, ParamOp::Find, 0, "limits.speed", 0.0);
    assert_eq!((reply.status, reply.value), (ParamStatus::Value, 40.0));
    let (_, reply) = request(&mut server, &mut io, ParamOp::Find, 0, "limits.sped", 0.0);
    assert_eq!(reply.status, ParamStatus::Unknown);
    assert_eq!(server.stats().param_sets, 1);
}

#[test]
fn a_refused_value_and_a_set_during_a_flight_change_nothing() {
    let mut server = Server::new(&paper()).unwrap();
    let mut io = Loop::default();
    let hash = server.parameter_hash();
    let (poll, reply) = request(&mut server, &mut io, ParamOp::Set, 0, "params.mass", -1.0);
    assert_eq!(poll, Poll::Param(ParamStatus::Refused, false));
    assert_eq!(reply.text.as_str(), "params.mass: must be greater than 0");
    assert_eq!(server.parameter_hash(), hash);
    assert_eq!(server.config().params.mass, paper().params.mass);
    let (_, reply) = request(
        &mut server,
        &mut io,
        ParamOp::Set,
        0,
        "limits.speed",
        f64::NAN,
    );
    assert_eq!(reply.status, ParamStatus::Refused);
    assert!(
        reply.text.as_str().starts_with("limits"),
        "{}",
        reply.text.as_str()
    );
    // In a flight session: refused, counted, and the flight goes on.
    io.input.extend(wire(&hello(&paper(), 5)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Handshake(None)));
    io.output.clear();
    let (poll, reply) = request(&mut server, &mut io, ParamOp::Set, 0, "limits.speed", 40.0);
    assert_eq!(poll, Poll::Param(ParamStatus::Busy, false));
    assert!(reply.text.as_str().contains("flight session"));
    let (_, reply) = request(&mut server, &mut io, ParamOp::Get, 0, "", 0.0);
    assert_eq!(reply.status, ParamStatus::Busy);
    io.input.extend(wire(&sensor_of(5, 0, 0)));
    assert_eq!(server.poll(&mut io), Ok(Poll::Evaluated(0)));
    assert_eq!(server.parameter_hash(), hash);
    assert_eq!(server.stats().param_refusals, 4);
    assert_eq!(server.stats().param_sets, 0);
}

#[test]
fn an_f32_flight_computer_answers_in_f32_and_drops_f64_requests() {
    let mut server = Server::new(&paper().cast::<f32>()).unwrap();
    let mut io = Loop::default();
    let (_, reply) = request(
        &mut server,
        &mut io,
        ParamOp::Find,
        0,
        "params.mass",
        0.0_f32,
    );
    assert_eq!(reply.value, paper().params.mass as f32);
    let mut text = Text::new();
    text.push("params.mass");
    io.input.extend(wire(&Frame::<f64>::Param(ParamRequest {
        session: 1,
        op: ParamOp::Find,
        index: 0,
        value: 0.0,
        name: text,
    })));
    assert!(matches!(server.poll(&mut io), Ok(Poll::Rejected(_))));
    assert!(io.output.is_empty());
}
