//! State estimation from an IMU and delayed position fixes (`[sensors] kind = "imu"`).
//!
//! [`Ekf`] is an extended Kalman filter on a *fusion horizon* with an *output predictor*, the
//! design of PX4's EKF2:
//! - the filter's state lives `fix_latency` ticks in the past, where the position fixes are
//!   taken; it is propagated one IMU sample at a time (strapdown: the gyro integrates the pitch,
//!   the accelerometer's specific force, rotated to the world and less gravity, the velocity),
//!   and a fix that arrives now is fused at the time it was taken, which is the horizon's time;
//! - its covariance is propagated once per fix period through the product of the period's
//!   linearised steps (accumulated tick by tick, a few multiply-adds each), so the 9x9 work is
//!   done once per fix, not once per tick;
//! - the output predictor carries the horizon's estimate to now: one strapdown step per tick,
//!   each output kept for [`MAX_FIX_LATENCY_TICKS`] ticks; after a fusion, the difference
//!   between the horizon and the output kept for the horizon's time is added to every output
//!   since, carried forward by the kinematics (`p += e_p + tau e_v`, `theta += e_theta -
//!   tau e_bg`), as EKF2 corrects its output buffer;
//! - the work of a fix is spread over [`FUSION_TICKS`] ticks (fewer if fixes come sooner), so
//!   that no tick carries it all:
//!   the covariance's propagation at the tick the fix arrives, its fusion at the next (the
//!   horizon then one tick past the fix, which the fusion's offset corrects), the contact
//!   constraint, the health checks and the output's correction at the third.
//!
//! The output's correction, rather than a re-propagation through the samples since, costs a few
//! additions per kept output instead of a strapdown step each; what it leaves out (the change
//! of the rotated specific force with the pitch's correction, an impact between the horizon
//! and now) is measured again at the next fusion, against the output kept for that time, so it
//! does not accumulate. The filter's states are `(x, z, xdot, zdot, theta)`, the gyro bias, the two
//! accelerometer biases (body axes) and the wall position. In wall contact the contact
//! constraint (the contact point is at the wall, its horizontal speed zero) is fused as a
//! measurement; the wall's state is initialised at the first contact. An impact that saturates
//! the accelerometer (the IMU then sees only part of the velocity jump) is replaced by the
//! nominal impact reset, and the velocity's variance widened. Fixes whose innovation exceeds
//! `gate` standard deviations are rejected; a run of rejections, or a covariance that grows
//! past its bounds or stops being finite, is divergence.

use dfmav_model::{Params, Real, ReboundModel, State, dock_reset, rebound_reset};

use crate::{ImuSample, PositionFix, SensorFrame};

/// The longest fix latency the horizon holds, ticks.
pub const MAX_FIX_LATENCY_TICKS: u32 = 32;

/// The ticks a fix's work is spread over, when fixes come at most once per this many ticks.
pub const FUSION_TICKS: u32 = 3;

/// Samples kept: one per tick of the latency and the newest.
const RING: usize = MAX_FIX_LATENCY_TICKS as usize + 1;

/// The filter's states.
const N: usize = 9;
const X: usize = 0;
const Z: usize = 1;
const VX: usize = 2;
const VZ: usize = 3;
const TH: usize = 4;
const BG: usize = 5;
const BAX: usize = 6;
const BAZ: usize = 7;
const WALL: usize = 8;

/// What the estimator is told about its sensors, and its tuning. Rates and densities are the
/// sensors' datasheet figures; the rest are choices (`docs/estimation.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig<T> {
    /// Ticks between two fixes, about: the covariance is propagated at every fix, and a tick
    /// after this many without one. A fix's work is spread over one tick fewer, at most
    /// [`FUSION_TICKS`].
    pub fix_every: u32,
    /// The horizon's lag, ticks: the fixes' latency rounded up, at most
    /// [`MAX_FIX_LATENCY_TICKS`]. A fix is fused if it was taken within a tick of the horizon.
    pub fix_latency: u32,
    /// Gyro white noise density, rad/s/sqrt(Hz).
    pub gyro_noise: T,
    /// Accelerometer white noise density, m/s^2/sqrt(Hz).
    pub accel_noise: T,
    /// Gyro bias random walk, rad/s/sqrt(s).
    pub gyro_bias_walk: T,
    /// Accelerometer bias random walk, m/s^2/sqrt(s).
    pub accel_bias_walk: T,
    /// Accelerometer saturation, m/s^2: a sample at it is clipped.
    pub accel_range: T,
    /// Standard deviation of a fix's `x` and `z`, m.
    pub fix_position_noise: T,
    /// Standard deviation of a fix's `theta`, rad.
    pub fix_pitch_noise: T,
    /// Initial standard deviations: speed (m/s), gyro bias (rad/s), accelerometer bias (m/s^2).
    pub initial_speed: T,
    /// See [`initial_speed`](Self::initial_speed).
    pub initial_gyro_bias: T,
    /// See [`initial_speed`](Self::initial_speed).
    pub initial_accel_bias: T,
    /// Standard deviation of the contact constraint's position (the wall's compliance), m.
    pub contact_position_noise: T,
    /// Standard deviation of the contact constraint's horizontal speed, m/s.
    pub contact_speed_noise: T,
    /// Standard deviation added to each speed at an impact the accelerometer clipped (the
    /// nominal reset's error: the restitution's spread times the approach speed), m/s.
    pub impact_speed_noise: T,
    /// Innovation gate, standard deviations.
    pub gate: T,
    /// Fixes rejected in a row that mean divergence.
    pub max_rejections: u32,
    /// A position standard deviation past this is divergence, m.
    pub max_position_sigma: T,
}

real_fields!(EstimatorConfig {
    gyro_noise,
    accel_noise,
    gyro_bias_walk,
    accel_bias_walk,
    accel_range,
    fix_position_noise,
    fix_pitch_noise,
    initial_speed,
    initial_gyro_bias,
    initial_accel_bias,
    contact_position_noise,
    contact_speed_noise,
    impact_speed_noise,
    gate,
    max_position_sigma,
} and {
    fix_every,
    fix_latency,
    max_rejections,
});

impl<T: Real> EstimatorConfig<T> {
    /// The tuning for the default sensors (`docs/estimation.md`) with fixes every `fix_every`
    /// ticks, `fix_latency` ticks late.
    #[must_use]
    pub fn standard(fix_every: u32, fix_latency: u32) -> Self {
        Self {
            fix_every,
            fix_latency,
            gyro_noise: T::lit(0.0028 * core::f64::consts::PI / 180.0),
            accel_noise: T::lit(70e-6 * 9.806_65),
            gyro_bias_walk: T::lit(1e-4),
            accel_bias_walk: T::lit(1e-3),
            accel_range: T::lit(16.0 * 9.806_65),
            fix_position_noise: T::lit(0.5e-3),
            fix_pitch_noise: T::lit(1e-3),
            initial_speed: T::lit(0.3),
            initial_gyro_bias: T::lit(0.02),
            initial_accel_bias: T::lit(0.3),
            contact_position_noise: T::lit(1e-3),
            contact_speed_noise: T::lit(0.02),
            impact_speed_noise: T::lit(0.1),
            gate: T::lit(5.0),
            max_rejections: 20,
            max_position_sigma: T::lit(0.5),
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// The first field out of its domain, by name.
    pub fn validate(&self) -> Result<(), &'static str> {
        if self.fix_every == 0 {
            return Err("fix_every");
        }
        if self.fix_latency > MAX_FIX_LATENCY_TICKS {
            return Err("fix_latency");
        }
        let positive = [
            (self.gyro_noise, "gyro_noise"),
            (self.accel_noise, "accel_noise"),
            (self.accel_range, "accel_range"),
            (self.fix_position_noise, "fix_position_noise"),
            (self.fix_pitch_noise, "fix_pitch_noise"),
            (self.initial_speed, "initial_speed"),
            (self.initial_gyro_bias, "initial_gyro_bias"),
            (self.initial_accel_bias, "initial_accel_bias"),
            (self.contact_position_noise, "contact_position_noise"),
            (self.contact_speed_noise, "contact_speed_noise"),
            (self.impact_speed_noise, "impact_speed_noise"),
            (self.gate, "gate"),
            (self.max_position_sigma, "max_position_sigma"),
        ];
        for (value, name) in positive {
            if !(value.is_finite() && value > T::ZERO) {
                return Err(name);
            }
        }
        for (value, name) in [
            (self.gyro_bias_walk, "gyro_bias_walk"),
            (self.accel_bias_walk, "accel_bias_walk"),
        ] {
            if !(value.is_finite() && value >= T::ZERO) {
                return Err(name);
            }
        }
        if self.max_rejections == 0 {
            return Err("max_rejections");
        }
        Ok(())
    }
}

/// Where the estimate stands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EstimateStatus {
    /// No fix fused yet: there is no estimate.
    #[default]
    Initialising,
    /// The estimate is usable.
    Valid,
    /// The filter diverged at this evaluation; it restarts from the next fix.
    Diverged,
}

/// What an estimator gives the flight computer at one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate<T> {
    /// Initialising, valid or diverged.
    pub status: EstimateStatus,
    /// The state now (valid only with [`EstimateStatus::Valid`]).
    pub state: State<T>,
    /// The wall's position, once found (the first contact).
    pub wall: Option<T>,
}

/// What the estimator reports for the log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimatorTelemetry<T> {
    /// The gyro bias, rad/s, and the accelerometer's (body `x`, thrust axis), m/s^2.
    pub biases: [T; 3],
    /// The covariance's diagonal at the horizon: `x, z, xdot, zdot, theta, b_g, b_ax, b_az,
    /// wall`.
    pub variances: [T; N],
    /// The last fix's innovations `(x, z, theta)` (m, m, rad), zero when none was fused.
    pub innovations: [T; 3],
    /// The last fix was rejected by the gate.
    pub rejected: bool,
    /// Fixes fused so far.
    pub fused: u32,
    /// Fixes rejected so far.
    pub rejections: u32,
    /// Fixes that came while the previous one was being fused (sooner than `fix_every - 1`
    /// ticks after it, or [`FUSION_TICKS`]), not fused.
    pub skipped: u32,
}

/// The estimator seam of the flight computer: one call per evaluation.
pub trait Estimator<T> {
    /// The estimate at this evaluation (a periodic tick, or an interrupt between two).
    fn estimate(
        &mut self,
        params: &Params<T>,
        frame: &SensorFrame<T>,
        interrupt: bool,
    ) -> Estimate<T>;
    /// What to log of its internals.
    fn telemetry(&self) -> EstimatorTelemetry<T>;
    /// The settings it was built with, if they are [`EstimatorConfig`]'s (the link reads a
    /// running computer's configuration back through them).
    fn settings(&self) -> Option<EstimatorConfig<T>> {
        None
    }
}

/// One tick's IMU sample and switches, as the horizon crosses them.
#[derive(Clone, Copy, Debug, Default)]
struct Sample<T> {
    imu: ImuSample<T>,
    contact: bool,
    /// The impact counter moved since the previous tick.
    impact: bool,
}

/// The filter's state vector, with `(sin, cos)` of its pitch carried along (a strapdown step
/// turns them by its small angle instead of evaluating them again).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Vector<T>([T; N], (T, T));

impl<T: Real> Vector<T> {
    /// The pitch's `(sin, cos)` evaluated afresh (after a fusion moved it).
    fn retrig(&mut self) {
        self.1 = self.0[TH].sin_cos();
    }
}

/// `(sin, cos)` of `theta + angle` from those of `theta`, for a small `angle` (second order:
/// the error is `angle^3 / 6`, below 2e-10 for the 1 mrad a tick turns at 1 rad/s).
fn turned<T: Real>((sin, cos): (T, T), angle: T) -> (T, T) {
    let near = T::ONE - T::HALF * angle * angle;
    (sin * near + cos * angle, cos * near - sin * angle)
}

/// The linearised step of a fix period: how the period's end depends on its start, in the
/// entries that are not those of the identity (`d p / d v = T` aside).
#[derive(Clone, Copy, Debug, Default)]
struct Block<T> {
    /// Seconds in the block.
    span: T,
    /// `d v / d (theta, b_g, b_ax, b_az)` per axis `(x, z)`.
    velocity: [[T; 4]; 2],
    /// `d p / d (theta, b_g, b_ax, b_az)` per axis.
    position: [[T; 4]; 2],
    /// Ticks in the block.
    ticks: u32,
    /// An impact the accelerometer clipped happened in it, with this speed change (m/s).
    clipped_impact: Option<T>,
}

/// Where the work of the current fix period stands.
#[derive(Clone, Copy, Debug, Default)]
enum Stage<T> {
    /// No fusion under way.
    #[default]
    Idle,
    /// The covariance is propagated; this fix (if any) is fused at the next tick.
    Fuse(Option<PositionFix<T>>),
    /// The fix is fused; the contact constraint, the checks and the output's correction follow.
    Close,
}

/// The fusion-horizon EKF with an output predictor (module documentation).
#[derive(Clone, Copy, Debug)]
pub struct Ekf<T> {
    config: EstimatorConfig<T>,
    period: T,
    period_nanos: i64,
    /// The IMU samples of the last [`RING`] ticks, by tick index modulo [`RING`].
    ring: [Sample<T>; RING],
    /// Ticks seen.
    ticks: u64,
    /// The ring's slot of the newest sample.
    head: usize,
    last_impact_count: Option<u32>,
    last_sample: ImuSample<T>,
    last_tick_nanos: i64,
    /// The horizon's state and covariance (when initialised).
    horizon: Vector<T>,
    covariance: [[T; N]; N],
    initialised: bool,
    wall_found: bool,
    block: Block<T>,
    /// The state now.
    output: Vector<T>,
    /// The output after each of the last [`RING`] ticks, in the slots of `ring`.
    outputs: [Vector<T>; RING],
    stage: Stage<T>,
    rejected_in_a_row: u32,
    telemetry: EstimatorTelemetry<T>,
}

impl<T: Real> Ekf<T> {
    /// A filter for a computer ticking every `period_nanos`, not initialised (it starts at the
    /// first fix).
    #[must_use]
    pub fn new(config: EstimatorConfig<T>, period_nanos: i64) -> Self {
        Self {
            config,
            period: T::from_nanos(period_nanos),
            period_nanos,
            ring: [Sample::default(); RING],
            ticks: 0,
            head: RING - 1,
            last_impact_count: None,
            last_sample: ImuSample::default(),
            last_tick_nanos: 0,
            horizon: Vector::default(),
            covariance: [[T::ZERO; N]; N],
            initialised: false,
            wall_found: false,
            block: Block::default(),
            output: Vector::default(),
            outputs: [Vector::default(); RING],
            stage: Stage::Idle,
            rejected_in_a_row: 0,
            telemetry: EstimatorTelemetry::default(),
        }
    }

    /// This filter made again, in place, as [`Ekf::new`] makes it (a board's flight computer
    /// rebuilt after an upload holds no second filter, kilobytes, on the stack). The field
    /// list is `new`'s; a test checks that both give the same filter.
    pub fn reset(&mut self, config: EstimatorConfig<T>, period_nanos: i64) {
        self.config = config;
        self.period = T::from_nanos(period_nanos);
        self.period_nanos = period_nanos;
        self.ring = [Sample::default(); RING];
        self.ticks = 0;
        self.head = RING - 1;
        self.last_impact_count = None;
        self.last_sample = ImuSample::default();
        self.last_tick_nanos = 0;
        self.horizon = Vector::default();
        self.covariance = [[T::ZERO; N]; N];
        self.initialised = false;
        self.wall_found = false;
        self.block = Block::default();
        self.output = Vector::default();
        self.outputs = [Vector::default(); RING];
        self.stage = Stage::Idle;
        self.rejected_in_a_row = 0;
        self.telemetry = EstimatorTelemetry::default();
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &EstimatorConfig<T> {
        &self.config
    }

    /// The sample of tick `tick`, one of the last [`RING`] (a default sample otherwise). The
    /// ring is indexed from its newest slot: no 64-bit division, which a 32-bit core calls a
    /// library routine for.
    fn sample_at(&self, tick: u64) -> Sample<T> {
        self.slot(tick)
            .and_then(|index| self.ring.get(index))
            .copied()
            .unwrap_or_default()
    }

    /// The slot of tick `tick` in `ring` and `outputs`, if it is one of the last [`RING`].
    fn slot(&self, tick: u64) -> Option<usize> {
        let back = self.ticks.checked_sub(1)?.checked_sub(tick)?;
        (back < RING as u64).then(|| (self.head + RING - back as usize) % RING)
    }

    /// Starts from a fix at the horizon: the fix's pose, at rest, the biases zero.
    fn initialise(&mut self, fix: &PositionFix<T>) {
        let c = &self.config;
        let mut v = [T::ZERO; N];
        v[X] = fix.x;
        v[Z] = fix.z;
        v[TH] = fix.theta;
        self.horizon = Vector(v, fix.theta.sin_cos());
        let mut p = [[T::ZERO; N]; N];
        let diagonal = [
            c.fix_position_noise * c.fix_position_noise,
            c.fix_position_noise * c.fix_position_noise,
            c.initial_speed * c.initial_speed,
            c.initial_speed * c.initial_speed,
            c.fix_pitch_noise * c.fix_pitch_noise,
            c.initial_gyro_bias * c.initial_gyro_bias,
            c.initial_accel_bias * c.initial_accel_bias,
            c.initial_accel_bias * c.initial_accel_bias,
            T::ZERO,
        ];
        for (i, value) in diagonal.into_iter().enumerate() {
            if let Some(row) = p.get_mut(i) {
                if let Some(entry) = row.get_mut(i) {
                    *entry = value;
                }
            }
        }
        self.covariance = p;
        self.block = Block::default();
        self.stage = Stage::Idle;
        self.initialised = true;
        self.wall_found = false;
        self.rejected_in_a_row = 0;
    }

    /// One strapdown step of `state` through `sample` over `dt`, with the impact reset when the
    /// sample clipped at an impact. Returns the step's Jacobian entries for the horizon.
    fn strapdown(
        &self,
        params: &Params<T>,
        state: &mut Vector<T>,
        sample: &Sample<T>,
        dt: T,
    ) -> ([T; 2], [[T; 2]; 2]) {
        let rate = sample.imu.gyro - state.0[BG];
        let turn = dt * rate;
        let (sin, cos) = turned(state.1, T::HALF * turn);
        state.1 = turned(state.1, turn);
        let v = &mut state.0;
        let fx = sample.imu.accel_x - v[BAX];
        let fz = sample.imu.accel_z - v[BAZ];
        let ax = fx * cos + fz * sin;
        let az = fz * cos - fx * sin - params.gravity;
        let clipped = self.clipped(&sample.imu);
        if sample.impact && clipped {
            // The IMU saw part of the jump: take the nominal reset of the velocity instead.
            let before = State {
                x: v[X],
                xdot: v[VX],
                z: v[Z],
                zdot: v[VZ],
                theta: v[TH],
                thetadot: rate,
            };
            let after = if sample.contact {
                dock_reset(params, &before)
            } else {
                rebound_reset(params, &before, params.restitution, ReboundModel::default()).0
            };
            // The impact's time inside the period is unknown: the midpoint.
            v[X] += dt * T::HALF * (v[VX] + after.xdot);
            v[Z] += dt * T::HALF * (v[VZ] + after.zdot);
            v[VX] = after.xdot;
            v[VZ] = after.zdot;
        } else {
            let half = T::HALF * dt * dt;
            v[X] += dt * v[VX] + half * ax;
            v[Z] += dt * v[VZ] + half * az;
            v[VX] += dt * ax;
            v[VZ] += dt * az;
        }
        v[TH] += turn;
        // d a / d theta and d a / d (b_ax, b_az) = -R.
        ([az + params.gravity, -ax], [[-cos, -sin], [sin, -cos]])
    }

    fn clipped(&self, imu: &ImuSample<T>) -> bool {
        let limit = self.config.accel_range * T::lit(0.999);
        !(imu.accel_x.abs() < limit && imu.accel_z.abs() < limit)
    }

    /// Advances the horizon by the sample of tick `tick`, accumulating the block's Jacobian.
    fn advance_horizon(&mut self, params: &Params<T>, tick: u64) {
        let sample = self.sample_at(tick);
        let dt = self.period;
        let elapsed = self.block.span;
        let mut state = self.horizon;
        let (d_theta, d_bias) = self.strapdown(params, &mut state, &sample, dt);
        let jump = (sample.impact && self.clipped(&sample.imu)).then(|| {
            let (dx, dz) = (
                state.0[VX] - self.horizon.0[VX],
                state.0[VZ] - self.horizon.0[VZ],
            );
            (dx * dx + dz * dz).sqrt()
        });
        self.horizon = state;
        let b = &mut self.block;
        // The step: v += dt (A_theta theta + A_b b), theta -= dt b_g, p += dt v.
        // Chained onto the block so far: the position first (it takes the old velocity terms).
        for axis in 0..2 {
            let (Some(velocity), Some(position)) = (b.velocity.get(axis), b.position.get(axis))
            else {
                continue;
            };
            let mut velocity = *velocity;
            let mut position = *position;
            for k in 0..4 {
                if let (Some(p), Some(v)) = (position.get_mut(k), velocity.get(k)) {
                    *p += dt * *v;
                }
            }
            let a_theta = d_theta.get(axis).copied().unwrap_or(T::ZERO);
            let a_b = d_bias.get(axis).copied().unwrap_or([T::ZERO; 2]);
            // theta at this step = theta_0 - elapsed b_g.
            let add = [
                dt * a_theta,
                -dt * a_theta * elapsed,
                dt * a_b[0],
                dt * a_b[1],
            ];
            for k in 0..4 {
                if let (Some(v), Some(a)) = (velocity.get_mut(k), add.get(k)) {
                    *v += *a;
                }
                if let (Some(p), Some(a)) = (position.get_mut(k), add.get(k)) {
                    *p += T::HALF * dt * *a;
                }
            }
            if let Some(slot) = b.velocity.get_mut(axis) {
                *slot = velocity;
            }
            if let Some(slot) = b.position.get_mut(axis) {
                *slot = position;
            }
        }
        b.span += dt;
        b.ticks += 1;
        if jump.is_some() {
            b.clipped_impact = jump;
        }
    }

    /// `P = F P F^T + Q` over the block, then a fresh block. `F = I + E` is the identity but
    /// in five rows (`x, z, xdot, zdot, theta`, the *moving* ones) of at most five entries
    /// each. So, in place and with no 9x9 product: `B = P F^T` row by row (its moving columns
    /// change, about 170 multiply-adds); then `F B` changes only the moving rows, whose
    /// entries in the other columns are, by symmetry, the other rows' moving columns of `B`,
    /// and whose 5x5 block is `B + E B` there (about 100).
    fn propagate_covariance(&mut self) {
        let b = self.block;
        if b.ticks == 0 {
            return;
        }
        let c = self.config;
        let t = b.span;
        let [px, pz] = b.position;
        let [vx, vz] = b.velocity;
        // A row's moving entries after `F^T`, from its entries (the rows of `E`).
        let moved = |r: &[T; N]| -> [T; 5] {
            [
                r[X] + t * r[VX] + px[0] * r[TH] + px[1] * r[BG] + px[2] * r[BAX] + px[3] * r[BAZ],
                r[Z] + t * r[VZ] + pz[0] * r[TH] + pz[1] * r[BG] + pz[2] * r[BAX] + pz[3] * r[BAZ],
                r[VX] + vx[0] * r[TH] + vx[1] * r[BG] + vx[2] * r[BAX] + vx[3] * r[BAZ],
                r[VZ] + vz[0] * r[TH] + vz[1] * r[BG] + vz[2] * r[BAX] + vz[3] * r[BAZ],
                r[TH] - t * r[BG],
            ]
        };
        // B = P F^T.
        for row in &mut self.covariance {
            let [x, z, vx, vz, th] = moved(row);
            row[X] = x;
            row[Z] = z;
            row[VX] = vx;
            row[VZ] = vz;
            row[TH] = th;
        }
        // F B: the moving rows' block is `F` applied to the moving columns of B's rows, that is
        // `moved` of B's columns; B's columns are its rows' entries at a moving index.
        let p = &mut self.covariance;
        let column = |p: &[[T; N]; N], j: usize| -> [T; N] {
            let mut out = [T::ZERO; N];
            for (o, row) in out.iter_mut().zip(p) {
                *o = row.get(j).copied().unwrap_or(T::ZERO);
            }
            out
        };
        let block = [
            moved(&column(p, X)),
            moved(&column(p, Z)),
            moved(&column(p, VX)),
            moved(&column(p, VZ)),
            moved(&column(p, TH)),
        ];
        // block[j][i] = (F B)[i][j] for moving i, j; the rest of a moving row mirrors B.
        for (i, index) in [X, Z, VX, VZ, TH].into_iter().enumerate() {
            let mut row = [T::ZERO; N];
            for (j, out) in row.iter_mut().enumerate() {
                *out = match block.get(j) {
                    Some(moving) => moving.get(i).copied().unwrap_or(T::ZERO),
                    None => p
                        .get(j)
                        .and_then(|r| r.get(index))
                        .copied()
                        .unwrap_or(T::ZERO),
                };
            }
            if let Some(slot) = p.get_mut(index) {
                *slot = row;
            }
        }
        // Q: the accelerometer's and gyro's white noise and the bias walks over the block.
        let qa = c.accel_noise * c.accel_noise;
        let qg = c.gyro_noise * c.gyro_noise;
        let t2 = t * t;
        let period = self.period;
        let covariance = &mut self.covariance;
        let mut add = |i: usize, j: usize, value: T| {
            if let Some(entry) = covariance.get_mut(i).and_then(|r| r.get_mut(j)) {
                *entry += value;
            }
        };
        for (pos, vel) in [(X, VX), (Z, VZ)] {
            add(pos, pos, qa * t2 * t / T::lit(3.0));
            add(pos, vel, qa * t2 * T::HALF);
            add(vel, pos, qa * t2 * T::HALF);
            add(vel, vel, qa * t);
            if let Some(jump) = b.clipped_impact {
                // The reset's speed, and where in the period the impact was (uniform).
                add(vel, vel, c.impact_speed_noise * c.impact_speed_noise);
                let spread = jump * period;
                add(pos, pos, spread * spread / T::lit(12.0));
            }
        }
        add(TH, TH, qg * t);
        add(BG, BG, c.gyro_bias_walk * c.gyro_bias_walk * t);
        add(BAX, BAX, c.accel_bias_walk * c.accel_bias_walk * t);
        add(BAZ, BAZ, c.accel_bias_walk * c.accel_bias_walk * t);
        self.block = Block::default();
    }

    /// A scalar measurement `h . x = value` with `h` given by up to three `(index, weight)`
    /// pairs, of variance `noise`, fused unless `gated` and its innovation is past the gate.
    fn fuse(&mut self, h: [(usize, T); 3], value: T, noise: T, gated: bool) {
        let x = &self.horizon.0;
        let mut predicted = T::ZERO;
        for (index, weight) in h {
            predicted += weight * x.get(index).copied().unwrap_or(T::ZERO);
        }
        let innovation = value - predicted;
        let mut ph = [T::ZERO; N];
        for (out, row) in ph.iter_mut().zip(&self.covariance) {
            let mut sum = T::ZERO;
            for (index, weight) in h {
                sum += weight * row.get(index).copied().unwrap_or(T::ZERO);
            }
            *out = sum;
        }
        let mut s = noise;
        for (index, weight) in h {
            s += weight * ph.get(index).copied().unwrap_or(T::ZERO);
        }
        if !(s > T::ZERO && innovation.is_finite()) {
            return;
        }
        if gated && innovation * innovation > self.config.gate * self.config.gate * s {
            return;
        }
        let inverse = T::ONE / s;
        let x = &mut self.horizon.0;
        for (value, phi) in x.iter_mut().zip(ph) {
            *value += phi * inverse * innovation;
        }
        // P -= P h h^T P / s (made symmetric again once per fix, by `symmetrize`).
        for (row, phi) in self.covariance.iter_mut().zip(ph) {
            let gain = phi * inverse;
            for (entry, phj) in row.iter_mut().zip(ph) {
                *entry -= gain * phj;
            }
        }
    }

    /// `H P H^T + noise` of a measurement row.
    fn innovation_variance(&self, h: [(usize, T); 3], noise: T) -> T {
        let p = &self.covariance;
        let mut s = noise;
        for (i, wi) in h {
            for (j, wj) in h {
                s += wi * wj * p.get(i).and_then(|r| r.get(j)).copied().unwrap_or(T::ZERO);
            }
        }
        s
    }

    /// Fuses a fix taken `offset` seconds before the horizon (within a tick either side): its
    /// pose is the horizon's carried back by the horizon's rates, `x - offset xdot`, ... .
    /// Returns whether it was accepted: a fix with any component past the gate is rejected
    /// whole.
    fn fuse_fix(&mut self, fix: &PositionFix<T>, offset: T, gyro: T) -> bool {
        let c = self.config;
        let rp = c.fix_position_noise * c.fix_position_noise;
        let rt = c.fix_pitch_noise * c.fix_pitch_noise;
        let zero = (0, T::ZERO);
        // Rows and the measured values in the rows' linear form.
        let rows = [
            ([(X, T::ONE), (VX, -offset), zero], fix.x, rp),
            ([(Z, T::ONE), (VZ, -offset), zero], fix.z, rp),
            (
                [(TH, T::ONE), (BG, offset), zero],
                fix.theta + offset * gyro,
                rt,
            ),
        ];
        let x = self.horizon.0;
        let mut innovations = [T::ZERO; 3];
        let mut passes = true;
        for (k, (h, value, noise)) in rows.iter().enumerate() {
            let mut predicted = T::ZERO;
            for &(index, weight) in h {
                predicted += weight * x.get(index).copied().unwrap_or(T::ZERO);
            }
            let innovation = *value - predicted;
            if let Some(slot) = innovations.get_mut(k) {
                *slot = innovation;
            }
            let s = self.innovation_variance(*h, *noise);
            passes &= innovation.is_finite() && innovation * innovation <= c.gate * c.gate * s;
        }
        self.telemetry.innovations = innovations;
        if !passes {
            return false;
        }
        for (h, value, noise) in rows {
            self.fuse(h, value, noise, false);
        }
        true
    }

    /// The contact constraint at the horizon: `x + l c = wall`, `xdot = l s thetadot`.
    fn fuse_contact(&mut self, params: &Params<T>, gyro: T) {
        let c = self.config;
        let x = self.horizon.0;
        let (s, co) = (x[TH] + params.arm_angle).sin_cos();
        let l = params.arm_length;
        if !self.wall_found {
            // The wall is where the contact point is: its state starts there, correlated.
            let j = [(X, T::ONE), (TH, -l * s)];
            let p = self.covariance;
            let mut row = [T::ZERO; N];
            for (i, out) in row.iter_mut().enumerate() {
                for (index, weight) in j {
                    *out += weight
                        * p.get(index)
                            .and_then(|r| r.get(i))
                            .copied()
                            .unwrap_or(T::ZERO);
                }
            }
            let mut variance = c.contact_position_noise * c.contact_position_noise;
            for (index, weight) in j {
                variance += weight * row.get(index).copied().unwrap_or(T::ZERO);
            }
            row[WALL] = variance;
            for (i, value) in row.into_iter().enumerate() {
                if let Some(entry) = self.covariance.get_mut(WALL).and_then(|r| r.get_mut(i)) {
                    *entry = value;
                }
                if let Some(entry) = self.covariance.get_mut(i).and_then(|r| r.get_mut(WALL)) {
                    *entry = value;
                }
            }
            self.horizon.0[WALL] = x[X] + l * co;
            self.wall_found = true;
            return;
        }
        // h1 = x + l cos(theta + gamma) - wall, linearised: e_x - l s e_theta - e_wall.
        let predicted = x[X] + l * co - x[WALL];
        let h1 = [(X, T::ONE), (TH, -l * s), (WALL, -T::ONE)];
        let linear = x[X] - l * s * x[TH] - x[WALL];
        let rp = c.contact_position_noise * c.contact_position_noise;
        self.fuse(h1, linear - predicted, rp, true);
        // h2 = xdot - l s (gyro - b_g), linearised in xdot, b_g, theta.
        let x = self.horizon.0;
        let (s, co) = (x[TH] + params.arm_angle).sin_cos();
        let rate = gyro - x[BG];
        let predicted = x[VX] - l * s * rate;
        let h2 = [(VX, T::ONE), (BG, l * s), (TH, -l * co * rate)];
        let linear = x[VX] + l * s * x[BG] - l * co * rate * x[TH];
        let rv = c.contact_speed_noise * c.contact_speed_noise;
        self.fuse(h2, linear - predicted, rv, true);
    }

    /// The covariance's health: finite, non-negative diagonal, position inside its bound.
    fn healthy(&self) -> bool {
        let bound = self.config.max_position_sigma * self.config.max_position_sigma;
        let p = &self.covariance;
        let mut ok = true;
        for (i, row) in p.iter().enumerate() {
            let d = row.get(i).copied().unwrap_or(T::ZERO);
            ok &= d.is_finite() && d >= T::ZERO;
        }
        for i in [X, Z] {
            let d = p.get(i).and_then(|r| r.get(i)).copied().unwrap_or(T::ZERO);
            ok &= d <= bound;
        }
        ok && self.horizon.0.iter().all(|v| v.is_finite())
    }

    /// Starts the output at the horizon, carried through the samples since (once, at the
    /// filter's start), and keeps each step.
    fn start_output(&mut self, params: &Params<T>) {
        let mut state = self.horizon;
        let latency = u64::from(self.config.fix_latency);
        let newest = self.ticks.saturating_sub(1);
        let start = newest + 1 - latency;
        self.keep_output(start.wrapping_sub(1), state);
        for k in 0..RING as u64 {
            if k >= latency {
                break;
            }
            let tick = start + k;
            let sample = self.sample_at(tick);
            self.strapdown(params, &mut state, &sample, self.period);
            self.keep_output(tick, state);
        }
        self.output = state;
    }

    fn keep_output(&mut self, tick: u64, state: Vector<T>) {
        if let Some(slot) = self.slot(tick).and_then(|i| self.outputs.get_mut(i)) {
            *slot = state;
        }
    }

    /// Adds the fusion's correction to the outputs since `horizon_tick` (module documentation):
    /// the horizon less the output kept for its time, carried forward by the kinematics.
    fn correct_output(&mut self, horizon_tick: u64) {
        let Some(base) = self.slot(horizon_tick) else {
            return;
        };
        let kept = self.outputs.get(base).copied().unwrap_or_default();
        let mut e = [T::ZERO; N];
        for ((out, h), o) in e.iter_mut().zip(&self.horizon.0).zip(&kept.0) {
            *out = *h - *o;
        }
        let latency = self.config.fix_latency as usize;
        let mut tau = T::ZERO;
        for k in 0..RING {
            if k > latency {
                break;
            }
            if let Some(output) = self.outputs.get_mut((base + k) % RING) {
                let o = &mut output.0;
                for (value, d) in o.iter_mut().zip(e) {
                    *value += d;
                }
                o[X] += tau * e[VX];
                o[Z] += tau * e[VZ];
                o[TH] -= tau * e[BG];
            }
            tau += self.period;
        }
        let mut now = self.outputs.get(self.head).copied().unwrap_or_default();
        now.retrig();
        self.output = now;
    }

    fn state_of(&self, v: &Vector<T>, gyro: T) -> State<T> {
        let v = &v.0;
        State {
            x: v[X],
            xdot: v[VX],
            z: v[Z],
            zdot: v[VZ],
            theta: v[TH],
            thetadot: gyro - v[BG],
        }
    }

    fn estimate_now(&self, state: &Vector<T>, gyro: T) -> Estimate<T> {
        Estimate {
            status: EstimateStatus::Valid,
            state: self.state_of(state, gyro),
            wall: self.wall_found.then_some(self.horizon.0[WALL]),
        }
    }

    fn refresh_telemetry(&mut self) {
        let x = &self.horizon.0;
        self.telemetry.biases = [x[BG], x[BAX], x[BAZ]];
        for (i, out) in self.telemetry.variances.iter_mut().enumerate() {
            *out = self
                .covariance
                .get(i)
                .and_then(|r| r.get(i))
                .copied()
                .unwrap_or(T::ZERO);
        }
    }

    fn tick(&mut self, params: &Params<T>, frame: &SensorFrame<T>) -> Estimate<T> {
        let imu = match frame.imu {
            Some(imu)
                if imu.gyro.is_finite() && imu.accel_x.is_finite() && imu.accel_z.is_finite() =>
            {
                imu
            }
            // A missing or broken sample: hold the last one.
            _ => self.last_sample,
        };
        // An impact, or a contact made without one (a touch the plant rests on): either way the
        // velocity jumped inside the period.
        let touched = frame.contact && self.ticks > 0 && !self.sample_at(self.ticks - 1).contact;
        let impact = touched
            || self
                .last_impact_count
                .is_some_and(|count| count != frame.impact_count);
        self.last_impact_count = Some(frame.impact_count);
        self.last_sample = imu;
        self.last_tick_nanos = frame.time_nanos;
        let tick = self.ticks;
        self.head = (self.head + 1) % RING;
        if let Some(slot) = self.ring.get_mut(self.head) {
            *slot = Sample {
                imu,
                contact: frame.contact,
                impact,
            };
        }
        self.ticks += 1;
        let latency = u64::from(self.config.fix_latency);
        let horizon_nanos = frame
            .time_nanos
            .saturating_sub(self.period_nanos.saturating_mul(latency as i64));
        // A fix taken within a tick of the horizon is fused there (the offset corrected by
        // the horizon's rates); any other is stale or from the future, and dropped.
        let period = self.period_nanos;
        let fix = frame.fix.filter(|f| {
            let offset = horizon_nanos.saturating_sub(f.taken_nanos);
            offset > -period
                && offset < period
                && f.x.is_finite()
                && f.z.is_finite()
                && f.theta.is_finite()
        });
        if !self.initialised {
            let Some(fix) = fix else {
                return Estimate::default();
            };
            if tick < latency {
                return Estimate::default();
            }
            self.initialise(&fix);
            self.telemetry.fused += 1;
            self.refresh_telemetry();
            self.start_output(params);
            return self.estimate_now(&self.output, imu.gyro);
        }
        // The horizon crosses the sample of tick `tick - latency`, the output this tick's.
        let horizon_tick = tick - latency;
        self.advance_horizon(params, horizon_tick);
        let mut output = self.output;
        let sample = self.sample_at(tick);
        self.strapdown(params, &mut output, &sample, self.period);
        self.output = output;
        self.keep_output(tick, output);
        // A fix's work, one stage per tick. Fixes on a clock of their own come every
        // `fix_every` ticks give or take one, so the stages spread over at most one tick fewer
        // (folded into the fix's tick when that leaves fewer than FUSION_TICKS), and a period
        // without a fix is closed one tick late, lest it always start just before the fix.
        // A fix that comes while the period's covariance waits for one is fused there; one
        // that comes later in the work is skipped.
        let busy = !matches!(self.stage, Stage::Idle);
        if let (Some(fix), true) = (fix, busy) {
            if let Stage::Fuse(pending @ None) = &mut self.stage {
                *pending = Some(fix);
            } else {
                self.telemetry.skipped += 1;
            }
        }
        let spread = self
            .config
            .fix_every
            .saturating_sub(1)
            .clamp(1, FUSION_TICKS);
        let mut steps = if busy {
            1
        } else if fix.is_some() || self.block.ticks > self.config.fix_every {
            1 + FUSION_TICKS - spread
        } else {
            0
        };
        let mut diverged = false;
        for _ in 0..FUSION_TICKS {
            if steps == 0 || diverged {
                break;
            }
            steps -= 1;
            match self.stage {
                Stage::Idle => {
                    self.propagate_covariance();
                    self.stage = Stage::Fuse(fix);
                }
                Stage::Fuse(pending) => {
                    if let Some(fix) = pending {
                        let offset = T::from_nanos(horizon_nanos.saturating_sub(fix.taken_nanos));
                        let gyro = self.sample_at(horizon_tick).imu.gyro;
                        if self.fuse_fix(&fix, offset, gyro) {
                            self.rejected_in_a_row = 0;
                            self.telemetry.fused += 1;
                            self.telemetry.rejected = false;
                        } else {
                            self.rejected_in_a_row += 1;
                            self.telemetry.rejections += 1;
                            self.telemetry.rejected = true;
                            diverged = self.rejected_in_a_row >= self.config.max_rejections;
                        }
                    }
                    self.stage = Stage::Close;
                }
                Stage::Close => {
                    let at_horizon = self.sample_at(horizon_tick);
                    if at_horizon.contact {
                        self.fuse_contact(params, at_horizon.imu.gyro);
                    }
                    symmetrize(&mut self.covariance);
                    diverged = !self.healthy();
                    self.horizon.retrig();
                    self.refresh_telemetry();
                    self.correct_output(horizon_tick);
                    self.stage = Stage::Idle;
                }
            }
        }
        if diverged {
            self.initialised = false;
            self.rejected_in_a_row = 0;
            return Estimate {
                status: EstimateStatus::Diverged,
                ..Estimate::default()
            };
        }
        let gyro = if impact {
            self.rate_after_impact(params, frame.contact, tick)
        } else {
            imu.gyro
        };
        self.estimate_now(&self.output, gyro)
    }

    /// The gyro reading that stands for the pitch rate now, after an impact inside the last
    /// period: the period's average mixes the rates before and after it. Docked, the contact
    /// constraint gives the rate from the horizontal speed (`xdot = l_V s thetadot`); rebounded,
    /// the rate before it (the translational rebound keeps the pitch rate).
    fn rate_after_impact(&self, params: &Params<T>, contact: bool, tick: u64) -> T {
        let v = &self.output.0;
        let before = self.sample_at(tick.wrapping_sub(1)).imu.gyro;
        if !contact {
            return before;
        }
        let arm = params.arm_length * (v[TH] + params.arm_angle).sin();
        if arm > T::lit(1e-3) {
            v[VX] / arm + v[BG]
        } else {
            before
        }
    }
}

impl<T: Real> Estimator<T> for Ekf<T> {
    fn settings(&self) -> Option<EstimatorConfig<T>> {
        Some(self.config)
    }

    // Out of line: a computer without an estimator does not carry its frame on its stack.
    #[inline(never)]
    fn estimate(
        &mut self,
        params: &Params<T>,
        frame: &SensorFrame<T>,
        interrupt: bool,
    ) -> Estimate<T> {
        if !interrupt {
            return self.tick(params, frame);
        }
        if !self.initialised {
            return Estimate::default();
        }
        // Between two ticks: the output carried over the part of the period, not kept.
        let dt = T::from_nanos(frame.time_nanos.saturating_sub(self.last_tick_nanos));
        let imu = frame.imu.unwrap_or(self.last_sample);
        let mut output = self.output;
        let sample = Sample {
            imu,
            contact: frame.contact,
            impact: false,
        };
        if dt > T::ZERO {
            self.strapdown(params, &mut output, &sample, dt);
        }
        self.estimate_now(&output, imu.gyro)
    }

    fn telemetry(&self) -> EstimatorTelemetry<T> {
        self.telemetry
    }
}

/// `P := (P + P^T) / 2`, and no negative variance, in place.
fn symmetrize<T: Real>(p: &mut [[T; N]; N]) {
    for i in 0..N {
        for j in (i + 1)..N {
            let a = p.get(i).and_then(|r| r.get(j)).copied().unwrap_or(T::ZERO);
            let b = p.get(j).and_then(|r| r.get(i)).copied().unwrap_or(T::ZERO);
            let mean = T::HALF * (a + b);
            if let Some(entry) = p.get_mut(i).and_then(|r| r.get_mut(j)) {
                *entry = mean;
            }
            if let Some(entry) = p.get_mut(j).and_then(|r| r.get_mut(i)) {
                *entry = mean;
            }
        }
        if let Some(entry) = p.get_mut(i).and_then(|r| r.get_mut(i)) {
            if *entry < T::ZERO {
                *entry = T::ZERO;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    /// A vehicle at rest at `(0.1, 2.8)`, pitched 0.02 rad, seen by an IMU with biases
    /// `(0.01 rad/s, 0.2, -0.15 m/s^2)` and fixes every 10 ms, 10 ms late, `fix_x` the fix's `x`
    /// at each tick of taking.
    struct Bench {
        params: Params<f64>,
        ekf: Ekf<f64>,
        tick: i64,
    }

    const THETA: f64 = 0.02;

    impl Bench {
        fn new() -> Self {
            Self {
                params: Params::paper_nominal(),
                ekf: Ekf::new(EstimatorConfig::standard(10, 10), MS),
                tick: 0,
            }
        }

        fn step(&mut self, fix_x: impl Fn(i64) -> f64) -> Estimate<f64> {
            let g = self.params.gravity;
            let now = self.tick * MS;
            let taken = self.tick - 10;
            let fix = (taken >= 0 && taken % 10 == 0).then(|| PositionFix {
                taken_nanos: taken * MS,
                x: fix_x(taken),
                z: 2.8,
                theta: THETA,
            });
            let frame = SensorFrame {
                time_nanos: now,
                state: State::default(),
                contact: false,
                impact_count: 0,
                imu: (self.tick > 0).then_some(ImuSample {
                    gyro: 0.01,
                    accel_x: -g * THETA.sin() + 0.2,
                    accel_z: g * THETA.cos() - 0.15,
                }),
                fix,
            };
            self.tick += 1;
            self.ekf.estimate(&self.params, &frame, false)
        }
    }

    #[test]
    fn it_waits_for_its_first_fix_then_learns_the_biases_at_rest() {
        let mut bench = Bench::new();
        for k in 0..10 {
            assert_eq!(
                bench.step(|_| 0.1).status,
                EstimateStatus::Initialising,
                "{k}"
            );
        }
        let mut last = Estimate::default();
        for _ in 0..10_000 {
            last = bench.step(|_| 0.1);
            assert_eq!(last.status, EstimateStatus::Valid);
        }
        let biases = bench.ekf.telemetry().biases;
        assert!((biases[0] - 0.01).abs() < 1e-4, "{biases:?}");
        assert!((biases[1] - 0.2).abs() < 0.01, "{biases:?}");
        assert!((biases[2] + 0.15).abs() < 0.01, "{biases:?}");
        let s = last.state;
        assert!(
            (s.x - 0.1).abs() < 1e-4 && (s.z - 2.8).abs() < 1e-4,
            "{s:?}"
        );
        assert!(s.xdot.abs() < 1e-3 && s.zdot.abs() < 1e-3, "{s:?}");
        assert!(
            (s.theta - THETA).abs() < 1e-4 && s.thetadot.abs() < 1e-4,
            "{s:?}"
        );
        assert!(last.wall.is_none());
    }

    #[test]
    fn an_outlier_is_gated_and_a_run_of_them_is_divergence() {
        let mut bench = Bench::new();
        for _ in 0..3_000 {
            bench.step(|_| 0.1);
        }
        // One fix 5 cm off: rejected, the estimate does not move.
        // The fix taken at tick 3 000 arrives at 3 010, inside the next 30 ticks.
        let outlier = 3_000;
        for _ in 0..30 {
            let e = bench.step(|taken| if taken == outlier { 0.15 } else { 0.1 });
            assert_eq!(e.status, EstimateStatus::Valid);
            assert!((e.state.x - 0.1).abs() < 1e-3, "{:?}", e.state);
        }
        let t = bench.ekf.telemetry();
        assert_eq!(t.rejections, 1, "{t:?}");
        // The fixes jump 1 m for good: 20 rejected in a row, then divergence, then a restart at
        // the next fix.
        let mut diverged_at = None;
        for k in 0..400 {
            let e = bench.step(|_| 1.1);
            match e.status {
                EstimateStatus::Diverged => {
                    assert!(diverged_at.is_none());
                    diverged_at = Some(k);
                }
                EstimateStatus::Valid if diverged_at.is_some() => {
                    assert!((e.state.x - 1.1).abs() < 0.01, "{:?}", e.state);
                }
                _ => {}
            }
        }
        let at = diverged_at.expect("diverged");
        assert!((190..=220).contains(&at), "diverged at tick {at}");
    }

    #[test]
    fn the_covariance_step_in_place_is_f_p_f_transpose() {
        let config = EstimatorConfig {
            gyro_noise: 0.0,
            accel_noise: 0.0,
            gyro_bias_walk: 0.0,
            accel_bias_walk: 0.0,
            ..EstimatorConfig::standard(10, 10)
        };
        let mut ekf = Ekf::<f64>::new(config, MS);
        // A symmetric P with every entry distinct, and a block with every entry distinct.
        let mut p = [[0.0; N]; N];
        for (i, row) in p.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                *entry = 1.0 / (1.0 + (i + j) as f64) + if i == j { 2.0 } else { 0.0 };
            }
        }
        ekf.covariance = p;
        ekf.block = Block {
            span: 0.01,
            velocity: [[0.1, -0.2, 0.3, -0.4], [0.5, -0.6, 0.7, -0.8]],
            position: [[0.9, -1.1, 1.2, -1.3], [1.4, -1.5, 1.6, -1.7]],
            ticks: 10,
            clipped_impact: None,
        };
        let b = ekf.block;
        let mut f = [[0.0; N]; N];
        for (i, row) in f.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        for (axis, (pos, vel)) in [(X, VX), (Z, VZ)].into_iter().enumerate() {
            f[pos][vel] = b.span;
            for (k, col) in [TH, BG, BAX, BAZ].into_iter().enumerate() {
                f[pos][col] = b.position[axis][k];
                f[vel][col] = b.velocity[axis][k];
            }
        }
        f[TH][BG] = -b.span;
        let mut expected = [[0.0; N]; N];
        for (i, row) in expected.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                for k in 0..N {
                    for l in 0..N {
                        *entry += f[i][k] * p[k][l] * f[j][l];
                    }
                }
            }
        }
        ekf.propagate_covariance();
        for (i, (got_row, want_row)) in ekf.covariance.iter().zip(&expected).enumerate() {
            for (j, (&got, &want)) in got_row.iter().zip(want_row).enumerate() {
                assert!(
                    (got - want).abs() < 1e-12 * want.abs().max(1.0),
                    "P[{i}][{j}]: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn its_settings_are_checked_by_name() {
        let good = EstimatorConfig::<f32>::standard(10, 10);
        assert_eq!(good.validate(), Ok(()));
        let late = EstimatorConfig {
            fix_latency: MAX_FIX_LATENCY_TICKS + 1,
            ..good
        };
        assert_eq!(late.validate(), Err("fix_latency"));
        let noisy = EstimatorConfig {
            accel_noise: f32::NAN,
            ..good
        };
        assert_eq!(noisy.validate(), Err("accel_noise"));
        let never = EstimatorConfig {
            fix_every: 0,
            ..good
        };
        assert_eq!(never.validate(), Err("fix_every"));
    }
}
