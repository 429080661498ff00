//! The handshake's fingerprints of a flight computer's configuration: FNV-1a (64 bit) over a
//! canonical little-endian encoding of the values in the flight computer's precision, so a
//! firmware that holds its configuration as `f32` constants computes the same numbers as the
//! simulator that rounds its `f64` scenario to `f32`.

use dfmav_control::{Config, Next, Phase, Plan};
use dfmav_model::Params;

use crate::WireReal;
use crate::canonical::{self, Sink};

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

impl Sink for Fnv1a {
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
}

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
    /// A phase: its name, shape, sources, time law and triggers.
    fn phase<T: WireReal>(&mut self, phase: &Phase<T>) {
        self.i64(i64::try_from(phase.name.len()).unwrap_or(-1));
        self.bytes(phase.name.as_bytes());
        canonical::shape(self, phase.shape);
        canonical::source(self, phase.value);
        canonical::source(self, phase.rate);
        canonical::law(self, phase.law);
        for slot in &phase.triggers {
            let Some((trigger, next)) = slot else {
                self.u8(0);
                continue;
            };
            self.u8(1);
            canonical::trigger(self, *trigger);
            self.next(*next);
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
    canonical::plan_settings(&mut h, plan);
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
    for v in config.free_flight.to_array() {
        h.real(v);
    }
    for v in config.contact.to_array() {
        h.real(v);
    }
    for v in config.limits.to_array() {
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
        for v in e.reals() {
            h.real(v);
        }
        h.i64(i64::from(e.max_rejections));
    }
    h.0
}
