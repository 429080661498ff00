//! The handshake's fingerprints of a flight computer's configuration: FNV-1a (64 bit) over a
//! canonical little-endian encoding of the values in the flight computer's precision, so a
//! firmware that holds its configuration as `f32` constants computes the same numbers as the
//! simulator that rounds its `f64` scenario to `f32`.

use dfmav_control::{Config, Goal, Next, Phase, Plan, Primitive, Shape, Source, Trigger};
use dfmav_model::Params;

use crate::WireReal;

/// FNV-1a, 64 bit: the project's one fingerprint (the handshake's hashes, a scenario's hash,
/// a sweep's id).
///
/// ```
/// let mut hash = dfmav_link::Fnv1a::new();
/// hash.bytes(b"a");
/// assert_eq!(hash.finish(), 0xaf63_dc4c_8601_ec8c);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

/// The hashes below name it by its old, shorter name.
type Fnv = Fnv1a;

impl Fnv1a {
    /// The offset basis.
    #[must_use]
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    /// Folds `bytes` in.
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash so far.
    #[must_use]
    pub const fn finish(&self) -> u64 {
        self.0
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn i64(&mut self, v: i64) {
        self.bytes(&v.to_le_bytes());
    }
    fn real<T: WireReal>(&mut self, v: T) {
        let mut buffer = [0_u8; 8];
        if v.write_le(&mut buffer).is_some() {
            self.bytes(buffer.get(..T::SIZE).unwrap_or_default());
        }
    }
    fn source<T: WireReal>(&mut self, s: Source<T>) {
        match s {
            Source::Keep => self.u8(0),
            Source::Measured => self.u8(1),
            Source::Given(v) => {
                self.u8(2);
                self.real(v);
            }
        }
    }
    /// A phase: its name, shape, sources, time law and triggers.
    fn phase<T: WireReal>(&mut self, phase: &Phase<T>) {
        self.i64(i64::try_from(phase.name.len()).unwrap_or(-1));
        self.bytes(phase.name.as_bytes());
        self.shape(phase.shape);
        self.source(phase.value);
        self.source(phase.rate);
        self.law(phase.law);
        for slot in &phase.triggers {
            let Some((trigger, next)) = slot else {
                self.u8(0);
                continue;
            };
            self.u8(1);
            self.trigger(*trigger);
            self.next(*next);
        }
    }
    /// A reference shape: its kind and the source of its constant part.
    fn shape<T: WireReal>(&mut self, shape: Shape<T>) {
        match shape {
            Shape::Lateral { height } => {
                self.u8(0);
                self.source(height);
            }
            Shape::Slide { pitch } => {
                self.u8(1);
                self.source(pitch);
            }
            Shape::Rotate { height } => {
                self.u8(2);
                self.source(height);
            }
        }
    }
    /// A time law: its kind and its parameters.
    fn law<T: WireReal>(&mut self, law: Primitive<T>) {
        match law {
            Primitive::Coast => self.u8(0),
            Primitive::Accelerate { accel, until_rate } => {
                self.u8(1);
                self.real(accel);
                match until_rate {
                    Some(rate) => {
                        self.u8(1);
                        self.real(rate);
                    }
                    None => self.u8(0),
                }
            }
            Primitive::Exponential { gain, until_rate } => {
                self.u8(2);
                self.real(gain);
                self.real(until_rate);
            }
            Primitive::Trapezoid {
                peak_rate,
                accel,
                duration,
            } => {
                self.u8(3);
                self.real(peak_rate);
                self.real(accel);
                self.real(duration);
            }
        }
    }
    /// An exit trigger: its kind and its threshold.
    fn trigger<T: WireReal>(&mut self, trigger: Trigger<T>) {
        match trigger {
            Trigger::Elapsed(nanos) => {
                self.u8(0);
                self.i64(nanos);
            }
            Trigger::AtTime(nanos) => {
                self.u8(1);
                self.i64(nanos);
            }
            Trigger::ContactMade => self.u8(2),
            Trigger::Docked => self.u8(3),
            Trigger::Rebound => self.u8(4),
            Trigger::ContactLost => self.u8(5),
            Trigger::WallDistanceBelow(v) => {
                self.u8(6);
                self.real(v);
            }
            Trigger::ValueBelow(v) => {
                self.u8(7);
                self.real(v);
            }
            Trigger::ValueAbove(v) => {
                self.u8(8);
                self.real(v);
            }
        }
    }
    /// Where a trigger leads: a phase, or a fault by name.
    fn next(&mut self, next: Next) {
        match next {
            Next::Phase(id) => {
                self.u8(0);
                self.u8(id);
            }
            Next::Fault(kind) => {
                self.u8(1);
                self.bytes(kind.name().as_bytes());
            }
        }
    }
}

/// The plan's fingerprint: every phase (name, shape, sources, time law, triggers) and the
/// special phases, dwell and rebound limit.
#[must_use]
pub fn plan_hash<T: WireReal, const N: usize>(plan: &Plan<T, N>) -> u64 {
    let mut h = Fnv::new();
    h.i64(i64::try_from(plan.len()).unwrap_or(-1));
    for id in [
        plan.start,
        plan.recovery,
        plan.safe_free_flight,
        plan.safe_contact,
    ] {
        h.u8(id);
    }
    match plan.docked {
        Some(id) => {
            h.u8(1);
            h.u8(id);
        }
        None => h.u8(0),
    }
    h.i64(plan.min_dwell_nanos);
    h.u8(plan.max_rebounds);
    match plan.goal {
        Goal::Duration => h.u8(0),
        Goal::Phase {
            phase,
            after_release,
        } => {
            h.u8(1);
            h.u8(phase);
            h.u8(u8::from(after_release));
        }
    }
    match plan.max_jerk {
        Some(jerk) => {
            h.u8(1);
            h.real(jerk);
        }
        None => h.u8(0),
    }
    for phase in plan.phases() {
        h.phase(phase);
    }
    h.0
}

fn params<T: WireReal>(h: &mut Fnv, p: &Params<T>) {
    // Declaration order (`dfmav_model::PARAM_NAMES`): a new field is hashed without more code.
    for v in p.to_array() {
        h.real(v);
    }
}

/// The fingerprint of everything but the plan: the nominal vehicle parameters and the
/// controller's intervals, gains, measurement limits, the tick period and the latency it
/// compensates.
#[must_use]
pub fn parameter_hash<T: WireReal, const N: usize>(config: &Config<T, N>) -> u64 {
    let mut h = Fnv::new();
    params(&mut h, &config.params);
    for v in config.intervals.to_array() {
        h.real(v);
    }
    let g = &config.free_flight;
    for v in [
        g.height_gain,
        g.height_rate_gain,
        g.attitude_gain,
        g.attitude_rate_weight,
        g.position_level,
        g.velocity_level,
        g.position_gain,
        g.velocity_gain,
    ] {
        h.real(v);
    }
    let c = &config.contact;
    for v in [c.stiffness, c.rate_weight, c.pitch_margin] {
        h.real(v);
    }
    let l = &config.limits;
    for v in [l.position, l.speed, l.pitch, l.pitch_rate] {
        h.real(v);
    }
    h.i64(config.period_nanos);
    if config.latency_ticks > 0 {
        // Folded in only when there is a latency to compensate, so that every configuration
        // without one keeps the fingerprint it had before the field existed.
        h.i64(i64::from(config.latency_ticks));
    }
    if let Some(e) = &config.estimator {
        // Likewise only with an estimator: its schedule, noise model, tuning and limits.
        h.i64(i64::from(e.fix_every));
        h.i64(i64::from(e.fix_latency));
        for v in [
            e.gyro_noise,
            e.accel_noise,
            e.gyro_bias_walk,
            e.accel_bias_walk,
            e.accel_range,
            e.fix_position_noise,
            e.fix_pitch_noise,
            e.initial_speed,
            e.initial_gyro_bias,
            e.initial_accel_bias,
            e.contact_position_noise,
            e.contact_speed_noise,
            e.impact_speed_noise,
            e.gate,
            e.max_position_sigma,
        ] {
            h.real(v);
        }
        h.i64(i64::from(e.max_rejections));
    }
    h.0
}
