//! The messages of the log's own channels, protobuf-encoded through the Foxglove SDK's
//! `Encode` derive (which also derives each schema, so a schema cannot drift from its struct).
//! The per-tick message is flat: nested messages cost the encoder four times as much
//! (`docs/simulation.md`), and flat fields read well in plots (`/dfmav/state.x`,
//! `/dfmav/state.x_ref`).
//!
//! Values are single precision (7 digits, enough for plots); times and events keep double
//! precision. The run summary keeps full precision.

use dfmav_control::{FaultKind, Mode as ControlMode};
use dfmav_model::{ImpactKind, Params, State as ModelState};
use foxglove::Encode;

use dfmav_sim::plant::{Impact, PlantEvent, RestCause};
use dfmav_sim::{SimEvent, TickSample};

/// The plant's mode.
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// Free flight (FF).
    #[default]
    FreeFlight,
    /// Wall contact (VI).
    Contact,
}

impl From<bool> for Mode {
    fn from(in_contact: bool) -> Self {
        if in_contact {
            Self::Contact
        } else {
            Self::FreeFlight
        }
    }
}

/// The six-state's field names, in state order: the true state's fields of [`State`], with
/// `_ref`, `_err` and `_meas` appended for the reference, the error and the measurement, and
/// the fields of [`Six`]. Readers of logs (the Python bindings, the plots) find them by these
/// names.
pub const SIX: [&str; 6] = dfmav_model::STATE_NAMES;

/// `/dfmav/state`: one controller tick, everything a plot needs. Reference values are `_ref`,
/// tracking errors `_err`, measurements `_meas`; units SI (m, s, rad, N).
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Simulation time, s.
    pub t: f64,
    /// The plant's mode (the contact sensor).
    pub mode: Mode,
    /// The supervisor's phase index (`/dfmav/supervisor` and the events name it).
    pub phase: u32,
    /// True state: `x`, m.
    pub x: f32,
    /// `xdot`, m/s.
    pub xdot: f32,
    /// `z`, m.
    pub z: f32,
    /// `zdot`, m/s.
    pub zdot: f32,
    /// `theta`, rad.
    pub theta: f32,
    /// `thetadot`, rad/s.
    pub thetadot: f32,
    /// Measured `x`, m.
    pub x_meas: f32,
    /// Measured `xdot`, m/s.
    pub xdot_meas: f32,
    /// Measured `z`, m.
    pub z_meas: f32,
    /// Measured `zdot`, m/s.
    pub zdot_meas: f32,
    /// Measured `theta`, rad.
    pub theta_meas: f32,
    /// Measured `thetadot`, rad/s.
    pub thetadot_meas: f32,
    /// `alpha_V`, horizontal position of the contact point `P_V1`, m.
    pub alpha_v: f32,
    /// `beta`, height of `P_V1`, m.
    pub beta: f32,
    /// `x*`, m.
    pub x_ref: f32,
    /// `x*'`, m/s.
    pub xdot_ref: f32,
    /// `z*`, m.
    pub z_ref: f32,
    /// `z*'`, m/s.
    pub zdot_ref: f32,
    /// `theta*`, rad.
    pub theta_ref: f32,
    /// `theta*'`, rad/s.
    pub thetadot_ref: f32,
    /// `beta*` (VI), m.
    pub beta_ref: f32,
    /// `beta*'` (VI), m/s.
    pub betadot_ref: f32,
    /// `u_M*`, N.
    pub thrust_ref: f32,
    /// `u_F*`, rad.
    pub flap_ref: f32,
    /// The time law `rho` (m or rad).
    pub rho: f32,
    /// `rho'`.
    pub rho_rate: f32,
    /// `rho''`.
    pub rho_accel: f32,
    /// FF error `x - x*` (0 in VI), m.
    pub x_err: f32,
    /// FF error `z - z*` (0 in VI), m.
    pub z_err: f32,
    /// Pitch error `theta - theta*` (FF or VI), rad.
    pub theta_err: f32,
    /// VI error `beta - beta*` (0 in FF), m.
    pub beta_err: f32,
    /// The commanded `u_M`, N.
    pub thrust_cmd: f32,
    /// The commanded `u_F`, rad.
    pub flap_cmd: f32,
    /// The applied `u_M` (after saturation, lag), N.
    pub thrust: f32,
    /// The applied `u_F` (after saturation, rate limit), rad.
    pub flap: f32,
    /// `F_X` of the applied input, N.
    pub f_x: f32,
    /// The wall's normal force in contact (paper: `F_X + d_x`; rigid: `N`), N; absent in FF.
    pub normal_force: Option<f32>,
    /// The safe fallback command was sent.
    pub safe_command: bool,
    /// The latched impact counter the controller saw.
    pub impact_count: u32,
    /// Every controller fault so far, as bits ([`dfmav_control::FaultFlags`]).
    pub faults: u32,
}

impl State {
    /// The message of a tick.
    #[must_use]
    pub fn of(sample: &TickSample<'_>, params: &Params<f64>) -> Self {
        let tel = sample.telemetry;
        let (t, m) = (&sample.truth, &sample.measured);
        let (r, e) = (&tel.reference, &tel.error);
        let f = |v: f64| v as f32;
        let in_contact = tel.mode == ControlMode::Contact;
        Self {
            t: sample.time_nanos as f64 * 1e-9,
            mode: sample.in_contact.into(),
            phase: u32::from(tel.phase),
            x: f(t.x),
            xdot: f(t.xdot),
            z: f(t.z),
            zdot: f(t.zdot),
            theta: f(t.theta),
            thetadot: f(t.thetadot),
            x_meas: f(m.x),
            xdot_meas: f(m.xdot),
            z_meas: f(m.z),
            zdot_meas: f(m.zdot),
            theta_meas: f(m.theta),
            thetadot_meas: f(m.thetadot),
            alpha_v: f(sample.contact_point_x),
            beta: f(sample.truth.contact_point_z(params)),
            x_ref: f(r.x),
            xdot_ref: f(r.xdot),
            z_ref: f(r.z),
            zdot_ref: f(r.zdot),
            theta_ref: f(r.theta),
            thetadot_ref: f(r.thetadot),
            beta_ref: f(tel.contact_reference.beta),
            betadot_ref: f(tel.contact_reference.betadot),
            thrust_ref: f(tel.reference_input.thrust),
            flap_ref: f(tel.reference_input.flap),
            rho: f(tel.law.value),
            rho_rate: f(tel.law.rate),
            rho_accel: f(tel.law.accel),
            x_err: f(e.x),
            z_err: f(e.z),
            theta_err: if in_contact {
                f(tel.contact_error.theta)
            } else {
                f(e.theta)
            },
            beta_err: f(tel.contact_error.beta),
            thrust_cmd: f(tel.command.thrust),
            flap_cmd: f(tel.command.flap),
            thrust: f(sample.applied.thrust),
            flap: f(sample.applied.flap),
            f_x: f(sample.lateral_force),
            normal_force: sample.normal_force.map(f),
            safe_command: tel.safe_command,
            impact_count: sample.impact_count,
            faults: u32::from(tel.faults.bits()),
        }
    }
}

impl State {
    /// The largest encoding: every field present, the varints at their longest.
    pub const MAX_ENCODED_LEN: usize = 9 + 2 * 11 + 36 * 6 + 6 + 3 + 2 * 7;

    /// Appends the message's protobuf encoding to `buf`: the same bytes as the derived
    /// [`Encode::encode`] (proto3, the fields in declaration order numbered from 1, `None` left
    /// out), without its length pass and its capacity check at every field: the bytes are
    /// assembled in a stack buffer and appended at once. This message is encoded at every tick.
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut out = Assembly {
            bytes: [0; Self::MAX_ENCODED_LEN],
            len: 0,
        };
        out.tag(1, 1);
        out.put(&self.t.to_le_bytes());
        out.tag(2, 0);
        out.varint(self.mode as u64);
        out.tag(3, 0);
        out.varint(u64::from(self.phase));
        macro_rules! floats {
            ($($field:ident = $number:literal),* $(,)?) => {
                $(
                    out.tag($number, 5);
                    out.put(&self.$field.to_le_bytes());
                )*
            };
        }
        floats!(
            x = 4,
            xdot = 5,
            z = 6,
            zdot = 7,
            theta = 8,
            thetadot = 9,
            x_meas = 10,
            xdot_meas = 11,
            z_meas = 12,
            zdot_meas = 13,
            theta_meas = 14,
            thetadot_meas = 15,
            alpha_v = 16,
            beta = 17,
            x_ref = 18,
            xdot_ref = 19,
            z_ref = 20,
            zdot_ref = 21,
            theta_ref = 22,
            thetadot_ref = 23,
            beta_ref = 24,
            betadot_ref = 25,
            thrust_ref = 26,
            flap_ref = 27,
            rho = 28,
            rho_rate = 29,
            rho_accel = 30,
            x_err = 31,
            z_err = 32,
            theta_err = 33,
            beta_err = 34,
            thrust_cmd = 35,
            flap_cmd = 36,
            thrust = 37,
            flap = 38,
            f_x = 39,
        );
        if let Some(normal) = self.normal_force {
            out.tag(40, 5);
            out.put(&normal.to_le_bytes());
        }
        out.tag(41, 0);
        out.put(&[u8::from(self.safe_command)]);
        out.tag(42, 0);
        out.varint(u64::from(self.impact_count));
        out.tag(43, 0);
        out.varint(u64::from(self.faults));
        buf.extend_from_slice(out.bytes.get(..out.len).unwrap_or_default());
    }
}

impl Estimate {
    /// The largest encoding: every field present, the varints at their longest.
    pub const MAX_ENCODED_LEN: usize =
        9 + 2 + 10 * 5 + 2 + 2 * 5 + 10 * 6 + 3 * (2 + 5) + 3 * 6 + (2 + 8) + 3 * 6;

    /// Appends the message's protobuf encoding to `buf`, the bytes of the derived
    /// [`Encode::encode`], assembled on the stack as [`State::encode_into`] does (this message
    /// is encoded at every tick of an estimating run).
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut out = Assembly {
            bytes: [0; Self::MAX_ENCODED_LEN],
            len: 0,
        };
        out.tag(1, 1);
        out.put(&self.t.to_le_bytes());
        out.tag(2, 0);
        out.varint(self.status as u64);
        macro_rules! floats {
            ($($field:ident = $number:literal),* $(,)?) => {
                $(
                    out.tag($number, 5);
                    out.put(&self.$field.to_le_bytes());
                )*
            };
        }
        floats!(
            x = 3,
            xdot = 4,
            z = 5,
            zdot = 6,
            theta = 7,
            thetadot = 8,
            wall = 9,
            innovation_x = 10,
            innovation_z = 11,
            innovation_theta = 12,
        );
        out.tag(13, 0);
        out.put(&[u8::from(self.rejected)]);
        floats!(
            bias_gyro = 14,
            bias_accel_x = 15,
            bias_accel_z = 16,
            var_x = 17,
            var_z = 18,
            var_xdot = 19,
            var_zdot = 20,
            var_theta = 21,
            var_bias_gyro = 22,
            var_bias_accel_x = 23,
            var_bias_accel_z = 24,
            var_wall = 25,
        );
        for (number, value) in [(26, self.fused), (27, self.rejections), (28, self.skipped)] {
            out.tag(number, 0);
            out.varint(u64::from(value));
        }
        for (number, value) in [
            (29, self.imu_gyro),
            (30, self.imu_accel_x),
            (31, self.imu_accel_z),
        ] {
            if let Some(value) = value {
                out.tag(number, 5);
                out.put(&value.to_le_bytes());
            }
        }
        if let Some(taken) = self.fix_taken {
            out.tag(32, 1);
            out.put(&taken.to_le_bytes());
        }
        for (number, value) in [(33, self.fix_x), (34, self.fix_z), (35, self.fix_theta)] {
            if let Some(value) = value {
                out.tag(number, 5);
                out.put(&value.to_le_bytes());
            }
        }
        buf.extend_from_slice(out.bytes.get(..out.len).unwrap_or_default());
    }
}

/// A message's bytes being assembled ([`State::encode_into`]). Writes past the end are dropped;
/// the buffer is sized for the longest message, so none are.
struct Assembly<const N: usize> {
    bytes: [u8; N],
    len: usize,
}

impl<const N: usize> Assembly<N> {
    #[inline(always)]
    fn put(&mut self, data: &[u8]) {
        let end = self.len + data.len();
        if let Some(slot) = self.bytes.get_mut(self.len..end) {
            slot.copy_from_slice(data);
            self.len = end;
        }
    }

    #[inline(always)]
    fn tag(&mut self, field: u32, wire: u32) {
        self.varint(u64::from((field << 3) | wire));
    }

    #[inline(always)]
    fn varint(&mut self, mut value: u64) {
        while value >= 0x80 {
            self.put(&[(value & 0x7f) as u8 | 0x80]);
            value >>= 7;
        }
        self.put(&[value as u8]);
    }
}

/// The estimator's status.
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EstimateStatus {
    /// No fix fused yet: no estimate (the computer sends the safe command).
    #[default]
    Initialising,
    /// The estimate is what the laws use.
    Valid,
    /// The filter diverged at this tick (`estimator_diverged`); it restarts at the next fix.
    Diverged,
}

impl From<dfmav_control::EstimateStatus> for EstimateStatus {
    fn from(status: dfmav_control::EstimateStatus) -> Self {
        match status {
            dfmav_control::EstimateStatus::Initialising => Self::Initialising,
            dfmav_control::EstimateStatus::Valid => Self::Valid,
            dfmav_control::EstimateStatus::Diverged => Self::Diverged,
        }
    }
}

/// `/dfmav/estimate`: one controller tick of a computer that estimates its state, beside the
/// tick's `/dfmav/state` (same time): the estimate the laws used, the filter's internals and
/// the sensor samples it received. Units SI. The variances are those of the filter's horizon
/// (the fixes' latency behind the estimate, `docs/estimation.md`); the innovations are the last
/// fix's, and change when `fused` or `rejections` does.
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// Simulation time, s.
    pub t: f64,
    /// Initialising, valid or diverged.
    pub status: EstimateStatus,
    /// The estimated state the laws used (zero unless valid).
    pub x: f32,
    /// See `x`.
    pub xdot: f32,
    /// See `x`.
    pub z: f32,
    /// See `x`.
    pub zdot: f32,
    /// See `x`.
    pub theta: f32,
    /// See `x`.
    pub thetadot: f32,
    /// The wall position the computer used, m (the nominal one until the first contact).
    pub wall: f32,
    /// The last fix's innovation in `x`, m.
    pub innovation_x: f32,
    /// The last fix's innovation in `z`, m.
    pub innovation_z: f32,
    /// The last fix's innovation in `theta`, rad.
    pub innovation_theta: f32,
    /// The last fix was rejected by the gate.
    pub rejected: bool,
    /// The gyro bias, rad/s.
    pub bias_gyro: f32,
    /// The accelerometer's bias along the body `x` axis, m/s^2.
    pub bias_accel_x: f32,
    /// The accelerometer's bias along the thrust axis, m/s^2.
    pub bias_accel_z: f32,
    /// The covariance's diagonal at the horizon: `x`, m^2.
    pub var_x: f32,
    /// `z`, m^2.
    pub var_z: f32,
    /// `xdot`, (m/s)^2.
    pub var_xdot: f32,
    /// `zdot`, (m/s)^2.
    pub var_zdot: f32,
    /// `theta`, rad^2.
    pub var_theta: f32,
    /// The gyro bias, (rad/s)^2.
    pub var_bias_gyro: f32,
    /// The accelerometer's `x` bias, (m/s^2)^2.
    pub var_bias_accel_x: f32,
    /// The accelerometer's `z` bias, (m/s^2)^2.
    pub var_bias_accel_z: f32,
    /// The wall position, m^2 (zero before the first contact).
    pub var_wall: f32,
    /// Fixes fused so far.
    pub fused: u32,
    /// Fixes rejected so far.
    pub rejections: u32,
    /// Fixes skipped so far (they came while the previous one was being fused).
    pub skipped: u32,
    /// The IMU's gyro sample, rad/s (absent at the first tick).
    pub imu_gyro: Option<f32>,
    /// The IMU's accelerometer along the body `x` axis, m/s^2.
    pub imu_accel_x: Option<f32>,
    /// The IMU's accelerometer along the thrust axis, m/s^2.
    pub imu_accel_z: Option<f32>,
    /// When the fix that arrived at this tick was taken, s (absent without one).
    pub fix_taken: Option<f64>,
    /// That fix's `x`, m.
    pub fix_x: Option<f32>,
    /// That fix's `z`, m.
    pub fix_z: Option<f32>,
    /// That fix's `theta`, rad.
    pub fix_theta: Option<f32>,
}

impl Estimate {
    /// The message of a tick whose computer reported its estimate (`None` otherwise: a
    /// computer over a link that does not send it).
    #[must_use]
    pub fn of(sample: &TickSample<'_>) -> Option<Self> {
        let report = sample.estimate?;
        let f = |v: f64| v as f32;
        let e = &report.estimator;
        let [
            var_x,
            var_z,
            var_xdot,
            var_zdot,
            var_theta,
            var_bias_gyro,
            var_bias_accel_x,
            var_bias_accel_z,
            var_wall,
        ] = e.variances.map(f);
        let s = &report.state;
        Some(Self {
            t: sample.time_nanos as f64 * 1e-9,
            status: report.status.into(),
            x: f(s.x),
            xdot: f(s.xdot),
            z: f(s.z),
            zdot: f(s.zdot),
            theta: f(s.theta),
            thetadot: f(s.thetadot),
            wall: f(report.wall),
            innovation_x: f(e.innovations[0]),
            innovation_z: f(e.innovations[1]),
            innovation_theta: f(e.innovations[2]),
            rejected: e.rejected,
            bias_gyro: f(e.biases[0]),
            bias_accel_x: f(e.biases[1]),
            bias_accel_z: f(e.biases[2]),
            var_x,
            var_z,
            var_xdot,
            var_zdot,
            var_theta,
            var_bias_gyro,
            var_bias_accel_x,
            var_bias_accel_z,
            var_wall,
            fused: e.fused,
            rejections: e.rejections,
            skipped: e.skipped,
            imu_gyro: sample.imu.map(|i| f(i.gyro)),
            imu_accel_x: sample.imu.map(|i| f(i.accel_x)),
            imu_accel_z: sample.imu.map(|i| f(i.accel_z)),
            fix_taken: sample.fix.map(|x| x.taken_nanos as f64 * 1e-9),
            fix_x: sample.fix.map(|x| f(x.x)),
            fix_z: sample.fix.map(|x| f(x.z)),
            fix_theta: sample.fix.map(|x| f(x.theta)),
        })
    }
}

/// `/dfmav/supervisor`: the supervisor's status (decimated for display, and at every phase
/// change).
#[derive(Encode, Clone, Debug, Default, PartialEq)]
pub struct Supervisor {
    /// Simulation time, s.
    pub t: f64,
    /// Phase index.
    pub phase: u32,
    /// Phase name.
    pub phase_name: String,
    /// When the phase was entered, s.
    pub phase_entered: f64,
    /// Names of every fault raised so far.
    pub faults: Vec<String>,
    /// The safe fallback command was sent.
    pub safe_command: bool,
}

/// What an event is.
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EventKind {
    /// An impact.
    #[default]
    Impact,
    /// A resting contact (FF -> VI without an impact).
    Rest,
    /// A release (VI -> FF).
    Release,
    /// The plant changed mode.
    ModeSwitch,
    /// The supervisor changed phase.
    PhaseChange,
    /// A controller fault.
    Fault,
    /// A reset would have raised the kinetic energy (never expected).
    EnergyGain,
    /// The run ended.
    Termination,
    /// The HIL link dropped or repeated something (logged on `/dfmav/link`, not on
    /// `/dfmav/events`).
    Link,
    /// The plan reached its goal (SPEC 13).
    Goal,
}

/// A state in double precision (impacts keep it exactly).
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq)]
pub struct Six {
    /// m.
    pub x: f64,
    /// m/s.
    pub xdot: f64,
    /// m.
    pub z: f64,
    /// m/s.
    pub zdot: f64,
    /// rad.
    pub theta: f64,
    /// rad/s.
    pub thetadot: f64,
}

impl From<Six> for ModelState<f64> {
    fn from(s: Six) -> Self {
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

impl From<ModelState<f64>> for Six {
    fn from(s: ModelState<f64>) -> Self {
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

/// `/dfmav/link`: one thing the HIL link dropped or repeated (`docs/hil.md`): a retry after a
/// timeout, a corrupted frame, a stale answer, an unexpected frame. A clean link run logs
/// none; an in-process run never does.
#[derive(Encode, Clone, Debug, Default, PartialEq)]
pub struct Link {
    /// Controller time of the evaluation, s.
    pub t: f64,
    /// `retry`, `corrupted`, `stale` or `unexpected`.
    pub kind: String,
    /// The counter of the sensor frame being answered.
    pub counter: u32,
    /// Why a corrupted frame was rejected, or the counter of a stale answer.
    pub detail: String,
    /// A summary: this many events of `kind` in the second that ended were counted but not
    /// logged one by one (past `dfmav_sim::MAX_LINK_EVENTS_PER_SECOND`). 0 for one event.
    pub suppressed: u64,
}

impl Link {
    /// The message of a link event at `t` s.
    #[must_use]
    pub fn of(t: f64, event: &dfmav_sim::LinkEvent) -> Self {
        let detail = match (event.reason, event.stale_counter, event.suppressed) {
            (_, _, n @ 1..) => format!("{n} more in the second that ended, not logged one by one"),
            (Some(reason), _, _) => reason.to_string(),
            (None, Some(counter), _) => format!("answer to counter {counter}"),
            (None, None, _) => String::new(),
        };
        Self {
            t,
            kind: event.kind.name().to_owned(),
            counter: event.counter,
            detail,
            suppressed: event.suppressed,
        }
    }
}

/// `/dfmav/events`: one event, exact. Fields that do not apply to the kind are absent.
#[derive(Encode, Clone, Debug, Default, PartialEq)]
pub struct Event {
    /// Time, s.
    pub t: f64,
    /// What happened.
    pub kind: EventKind,
    /// A stable name: the impact kind (`elastic`, `inelastic`), the rest cause, the fault or
    /// the termination cause (`completed`, `interrupted`, ...).
    pub name: String,
    /// A one-line description.
    pub description: String,
    /// Mode or phase before (mode switch, phase change).
    pub from: Option<String>,
    /// Mode or phase after.
    pub to: Option<String>,
    /// `F_X`, N (impact, rest).
    pub f_x: Option<f64>,
    /// `alpha_V_dot` before, m/s (impact, rest).
    pub contact_speed: Option<f64>,
    /// `c_R` (impact).
    pub restitution: Option<f64>,
    /// Kinetic energy before, J (impact, rest, energy gain).
    pub energy_before: Option<f64>,
    /// Kinetic energy after, J.
    pub energy_after: Option<f64>,
    /// Pitch, rad (release).
    pub theta: Option<f64>,
    /// Contact force, N (release).
    pub normal_force: Option<f64>,
    /// State before the reset (impact).
    pub before: Option<Six>,
    /// State after the reset (impact).
    pub after: Option<Six>,
}

fn mode_name(mode: ControlMode) -> String {
    mode.name().to_owned()
}

impl Event {
    /// The message of an event; `phase_name` names phases by index.
    #[must_use]
    pub fn of(event: &SimEvent, phase_name: &dyn Fn(u8) -> String) -> Self {
        match *event {
            SimEvent::Plant(PlantEvent::Impact(i)) => Self::impact(&i),
            SimEvent::Plant(PlantEvent::Rest {
                t,
                cause,
                lateral_force,
                contact_speed,
                energy_before,
                energy_after,
            }) => {
                let name = match cause {
                    RestCause::Zeno => "zeno",
                    RestCause::SlowApproach => "slow_approach",
                };
                Self {
                    t,
                    kind: EventKind::Rest,
                    name: name.to_owned(),
                    description: format!("resting contact ({name})"),
                    f_x: Some(lateral_force),
                    contact_speed: Some(contact_speed),
                    energy_before: Some(energy_before),
                    energy_after: Some(energy_after),
                    ..Self::default()
                }
            }
            SimEvent::Plant(PlantEvent::Release {
                t,
                theta,
                normal_force,
            }) => Self {
                t,
                kind: EventKind::Release,
                name: "release".to_owned(),
                description: format!("release at {:.2} deg", theta.to_degrees()),
                theta: Some(theta),
                normal_force: Some(normal_force),
                ..Self::default()
            },
            SimEvent::ModeSwitch { t, from, to } => Self {
                t,
                kind: EventKind::ModeSwitch,
                name: "mode_switch".to_owned(),
                description: format!("mode {} -> {}", from.name(), to.name()),
                from: Some(mode_name(from)),
                to: Some(mode_name(to)),
                ..Self::default()
            },
            SimEvent::PhaseChange { t, from, to } => Self {
                t,
                kind: EventKind::PhaseChange,
                name: "phase_change".to_owned(),
                description: format!("phase {} -> {}", phase_name(from), phase_name(to)),
                from: Some(phase_name(from)),
                to: Some(phase_name(to)),
                ..Self::default()
            },
            SimEvent::Fault { t, kind } => Self {
                t,
                kind: EventKind::Fault,
                name: kind.name().to_owned(),
                description: fault_text(kind),
                ..Self::default()
            },
            SimEvent::EnergyGain { t, before, after } => Self {
                t,
                kind: EventKind::EnergyGain,
                name: "energy_gain".to_owned(),
                description: format!("a reset would raise the energy {before} -> {after} J"),
                energy_before: Some(before),
                energy_after: Some(after),
                ..Self::default()
            },
            SimEvent::Link { t, event } => Self {
                t,
                kind: EventKind::Link,
                name: event.kind.name().to_owned(),
                description: Link::of(t, &event).detail,
                ..Self::default()
            },
            SimEvent::Goal { t } => Self {
                t,
                kind: EventKind::Goal,
                name: "goal".to_owned(),
                description: "the plan reached its goal".to_owned(),
                ..Self::default()
            },
            SimEvent::Termination { t, cause } => Self {
                t,
                kind: EventKind::Termination,
                name: cause.name().to_owned(),
                description: cause.describe().to_owned(),
                ..Self::default()
            },
        }
    }

    /// The message of an impact: its kind, force, speed, restitution, energies and the states
    /// either side of the reset.
    fn impact(i: &Impact) -> Self {
        let name = match i.kind {
            ImpactKind::Elastic => "elastic",
            ImpactKind::Inelastic => "inelastic",
        };
        Self {
            t: i.t,
            kind: EventKind::Impact,
            name: name.to_owned(),
            description: format!(
                "{name} impact, F_X {:.3} N, {:.3} m/s",
                i.lateral_force, i.contact_speed
            ),
            f_x: Some(i.lateral_force),
            contact_speed: Some(i.contact_speed),
            restitution: Some(i.restitution),
            energy_before: Some(i.energy_before),
            energy_after: Some(i.energy_after),
            before: Some(i.before.into()),
            after: Some(i.after.into()),
            ..Self::default()
        }
    }
}

fn fault_text(kind: FaultKind) -> String {
    kind.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `encode_into` writes what the derived encoder writes, for every kind of value: signed
    /// zeros, infinities, NaN, subnormals, `None` and `Some` normal forces, both modes, and
    /// integers whose varints take one to five bytes.
    #[test]
    fn the_hand_written_state_encoder_matches_the_derived_one() {
        let mut rng = dfmav_sim::rng::Rng::new(7);
        let specials = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE / 2.0,
            f32::MAX,
            1.5,
        ];
        let integers = [0, 1, 127, 128, 16_383, 16_384, 2_097_152, u32::MAX];
        for k in 0..2_000_usize {
            let mut next = |i: usize| {
                if (k + i).is_multiple_of(5) {
                    specials[(k * 7 + i) % specials.len()]
                } else {
                    (rng.normal() * 10.0) as f32
                }
            };
            let message = State {
                t: k as f64 * 1e-3,
                mode: if k.is_multiple_of(2) {
                    Mode::FreeFlight
                } else {
                    Mode::Contact
                },
                phase: integers[k % integers.len()],
                x: next(1),
                xdot: next(2),
                z: next(3),
                zdot: next(4),
                theta: next(5),
                thetadot: next(6),
                x_meas: next(7),
                xdot_meas: next(8),
                z_meas: next(9),
                zdot_meas: next(10),
                theta_meas: next(11),
                thetadot_meas: next(12),
                alpha_v: next(13),
                beta: next(14),
                x_ref: next(15),
                xdot_ref: next(16),
                z_ref: next(17),
                zdot_ref: next(18),
                theta_ref: next(19),
                thetadot_ref: next(20),
                beta_ref: next(21),
                betadot_ref: next(22),
                thrust_ref: next(23),
                flap_ref: next(24),
                rho: next(25),
                rho_rate: next(26),
                rho_accel: next(27),
                x_err: next(28),
                z_err: next(29),
                theta_err: next(30),
                beta_err: next(31),
                thrust_cmd: next(32),
                flap_cmd: next(33),
                thrust: next(34),
                flap: next(35),
                f_x: next(36),
                normal_force: (!k.is_multiple_of(3)).then(|| next(37)),
                safe_command: k % 4 == 1,
                impact_count: integers[(k / 3) % integers.len()],
                faults: integers[(k / 7) % integers.len()],
            };
            let mut derived = vec![0xAA];
            message.encode(&mut derived).unwrap();
            let mut ours = vec![0xAA];
            message.encode_into(&mut ours);
            assert_eq!(ours, derived, "{message:?}");
            assert!(ours.len() <= 1 + State::MAX_ENCODED_LEN);
        }
    }

    /// The same for `/dfmav/estimate`: every status, present and absent samples and fixes.
    #[test]
    fn the_hand_written_estimate_encoder_matches_the_derived_one() {
        let mut rng = dfmav_sim::rng::Rng::new(11);
        let specials = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE / 2.0,
            f32::MAX,
        ];
        let integers = [0, 1, 127, 128, 16_384, u32::MAX];
        let statuses = [
            EstimateStatus::Initialising,
            EstimateStatus::Valid,
            EstimateStatus::Diverged,
        ];
        for k in 0..2_000_usize {
            let mut next = |i: usize| {
                if (k + i).is_multiple_of(5) {
                    specials[(k * 7 + i) % specials.len()]
                } else {
                    (rng.normal() * 10.0) as f32
                }
            };
            let imu = !k.is_multiple_of(3);
            let fix = k.is_multiple_of(4);
            let message = Estimate {
                t: k as f64 * 1e-3,
                status: statuses[k % 3],
                x: next(1),
                xdot: next(2),
                z: next(3),
                zdot: next(4),
                theta: next(5),
                thetadot: next(6),
                wall: next(7),
                innovation_x: next(8),
                innovation_z: next(9),
                innovation_theta: next(10),
                rejected: k % 7 == 1,
                bias_gyro: next(11),
                bias_accel_x: next(12),
                bias_accel_z: next(13),
                var_x: next(14),
                var_z: next(15),
                var_xdot: next(16),
                var_zdot: next(17),
                var_theta: next(18),
                var_bias_gyro: next(19),
                var_bias_accel_x: next(20),
                var_bias_accel_z: next(21),
                var_wall: next(22),
                fused: integers[k % integers.len()],
                rejections: integers[(k / 3) % integers.len()],
                skipped: integers[(k / 7) % integers.len()],
                imu_gyro: imu.then(|| next(23)),
                imu_accel_x: imu.then(|| next(24)),
                imu_accel_z: (imu || k % 5 == 2).then(|| next(25)),
                fix_taken: fix.then_some(k as f64 * 1e-3 - 0.01),
                fix_x: fix.then(|| next(26)),
                fix_z: fix.then(|| next(27)),
                fix_theta: (fix || k % 9 == 4).then(|| next(28)),
            };
            let mut derived = vec![0xAA];
            message.encode(&mut derived).unwrap();
            let mut ours = vec![0xAA];
            message.encode_into(&mut ours);
            assert_eq!(ours, derived, "{message:?}");
            assert!(ours.len() <= 1 + Estimate::MAX_ENCODED_LEN);
        }
    }
}
