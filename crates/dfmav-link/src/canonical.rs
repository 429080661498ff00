//! The one byte encoding of a plan's parts, shared by the handshake's plan hash
//! ([`crate::plan_hash`], FNV-1a over it) and the upload's records (`crate::upload`, written
//! with it): a tag, then the values, little-endian, each real in the flight computer's
//! precision. So the hash and the records cannot disagree on what a phase is.

use dfmav_control::{Goal, Plan, Primitive, Shape, Source, Trigger};

use crate::WireReal;

/// Where the encoding goes: a record being written, or a hash being folded.
pub(crate) trait Sink {
    fn u8(&mut self, value: u8);
    fn i64(&mut self, value: i64);
    fn real<T: WireReal>(&mut self, value: T);
}

/// `u8 0`, or `u8 1` then the value.
fn optional<S: Sink, V>(s: &mut S, value: Option<V>, write: impl FnOnce(&mut S, V)) {
    match value {
        Some(v) => {
            s.u8(1);
            write(s, v);
        }
        None => s.u8(0),
    }
}

/// A source: `u8 0` keep, `1` measured, or `2` then the value.
pub(crate) fn source<S: Sink, T: WireReal>(s: &mut S, source: Source<T>) {
    match source {
        Source::Keep => s.u8(0),
        Source::Measured => s.u8(1),
        Source::Given(v) => {
            s.u8(2);
            s.real(v);
        }
    }
}

/// A reference shape: `u8 0` lateral, `1` slide, `2` rotate, then its constant's source.
pub(crate) fn shape<S: Sink, T: WireReal>(s: &mut S, shape: Shape<T>) {
    let (tag, constant) = match shape {
        Shape::Lateral { height } => (0, height),
        Shape::Slide { pitch } => (1, pitch),
        Shape::Rotate { height } => (2, height),
    };
    s.u8(tag);
    source(s, constant);
}

/// A time law: its kind, then its parameters.
pub(crate) fn law<S: Sink, T: WireReal>(s: &mut S, law: Primitive<T>) {
    match law {
        Primitive::Coast => s.u8(0),
        Primitive::Accelerate { accel, until_rate } => {
            s.u8(1);
            s.real(accel);
            optional(s, until_rate, |s, rate| s.real(rate));
        }
        Primitive::Exponential { gain, until_rate } => {
            s.u8(2);
            s.real(gain);
            s.real(until_rate);
        }
        Primitive::Trapezoid {
            peak_rate,
            accel,
            duration,
        } => {
            s.u8(3);
            s.real(peak_rate);
            s.real(accel);
            s.real(duration);
        }
    }
}

/// An exit trigger: its kind, then its time or threshold.
pub(crate) fn trigger<S: Sink, T: WireReal>(s: &mut S, trigger: Trigger<T>) {
    match trigger {
        Trigger::Elapsed(nanos) => {
            s.u8(0);
            s.i64(nanos);
        }
        Trigger::AtTime(nanos) => {
            s.u8(1);
            s.i64(nanos);
        }
        Trigger::ContactMade => s.u8(2),
        Trigger::Docked => s.u8(3),
        Trigger::Rebound => s.u8(4),
        Trigger::ContactLost => s.u8(5),
        Trigger::WallDistanceBelow(v) => {
            s.u8(6);
            s.real(v);
        }
        Trigger::ValueBelow(v) => {
            s.u8(7);
            s.real(v);
        }
        Trigger::ValueAbove(v) => {
            s.u8(8);
            s.real(v);
        }
    }
}

/// The plan's settings beside its phases: the start, recovery and safe phases, the docked
/// phase, the minimum dwell, the rebound limit, the goal and the jerk limit.
pub(crate) fn plan_settings<S: Sink, T: WireReal, const N: usize>(s: &mut S, plan: &Plan<T, N>) {
    for id in [
        plan.start,
        plan.recovery,
        plan.safe_free_flight,
        plan.safe_contact,
    ] {
        s.u8(id);
    }
    optional(s, plan.docked, Sink::u8);
    s.i64(plan.min_dwell_nanos);
    s.u8(plan.max_rebounds);
    match plan.goal {
        Goal::Duration => s.u8(0),
        Goal::Phase {
            phase,
            after_release,
        } => {
            s.u8(1);
            s.u8(phase);
            s.u8(u8::from(after_release));
        }
    }
    optional(s, plan.max_jerk, |s, jerk| s.real(jerk));
}
