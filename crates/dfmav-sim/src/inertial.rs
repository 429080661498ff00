//! The sensors of `[sensors] kind = "imu"`: an IMU sampled at the tick and position fixes that
//! arrive late, at their own rate (SPEC 7 extended; `docs/scenario.md` gives the parts the
//! defaults come from).

use std::collections::VecDeque;

use dfmav_control::{ImuSample, PositionFix};
use dfmav_model::State;
use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// One axis of the IMU (the gyro, or one accelerometer axis): what turns the true value into
/// the sample, in the order applied (scale, bias, noise, saturation, quantisation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisSettings {
    /// White noise density, unit/sqrt(Hz): a sample averaged over a period `T` has standard
    /// deviation `noise_density / sqrt(T)`.
    pub noise_density: f64,
    /// Constant bias at power-up, unit.
    pub bias: f64,
    /// Bias random walk, unit/sqrt(s): the bias drifts by `bias_walk * sqrt(T)` (standard
    /// deviation) per period.
    pub bias_walk: f64,
    /// Scale-factor error, a fraction: the sample is `(1 + scale) * value`.
    pub scale: f64,
    /// Saturation, unit: the sample is clipped to `[-range, range]` (0 = none).
    pub range: f64,
    /// Quantisation step, unit (0 = none).
    pub quantization: f64,
}

impl AxisSettings {
    const fn ideal() -> Self {
        Self {
            noise_density: 0.0,
            bias: 0.0,
            bias_walk: 0.0,
            scale: 0.0,
            range: 0.0,
            quantization: 0.0,
        }
    }
}

impl Default for AxisSettings {
    fn default() -> Self {
        Self::ideal()
    }
}

/// Degrees to radians.
const DEG: f64 = std::f64::consts::PI / 180.0;
/// Standard gravity, m/s^2 (for datasheet figures in g).
const G0: f64 = 9.806_65;

/// The IMU: a gyro and a two-axis accelerometer. The defaults are a current MEMS part of the
/// ICM-42688-P class (`docs/scenario.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSettings {
    /// The gyro, rad/s.
    pub gyro: AxisSettings,
    /// The accelerometer's body `x` axis, m/s^2.
    pub accel_x: AxisSettings,
    /// The accelerometer's thrust axis, m/s^2.
    pub accel_z: AxisSettings,
}

impl ImuSettings {
    /// The gyro of the defaults: 0.0028 deg/s/sqrt(Hz), a 0.5 deg/s zero-rate offset drifting
    /// by 1e-4 rad/s/sqrt(s), 0.5 % scale error, 16 bits over +-500 deg/s.
    #[must_use]
    pub fn default_gyro() -> AxisSettings {
        AxisSettings {
            noise_density: 0.0028 * DEG,
            bias: 0.5 * DEG,
            bias_walk: 1e-4,
            scale: 0.005,
            range: 500.0 * DEG,
            quantization: 1000.0 * DEG / 65536.0,
        }
    }

    /// An accelerometer axis of the defaults: 70 ug/sqrt(Hz), a zero-g offset of `offset_mg`
    /// drifting by 1e-3 m/s^2/sqrt(s), 0.5 % scale error, 16 bits over +-16 g.
    #[must_use]
    pub fn default_accel(offset_mg: f64) -> AxisSettings {
        AxisSettings {
            noise_density: 70e-6 * G0,
            bias: offset_mg * 1e-3 * G0,
            bias_walk: 1e-3,
            scale: 0.005,
            range: 16.0 * G0,
            quantization: 32.0 * G0 / 65536.0,
        }
    }
}

impl Default for ImuSettings {
    fn default() -> Self {
        Self {
            gyro: Self::default_gyro(),
            accel_x: Self::default_accel(20.0),
            accel_z: Self::default_accel(-15.0),
        }
    }
}

/// Noise of a fix per component.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FixNoise {
    /// `x`, m.
    pub x: f64,
    /// `z`, m.
    pub z: f64,
    /// `theta`, rad.
    pub theta: f64,
}

impl Default for FixNoise {
    fn default() -> Self {
        Self {
            x: 0.5e-3,
            z: 0.5e-3,
            theta: 1e-3,
        }
    }
}

/// Position fixes (motion capture by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FixSettings {
    /// Fixes per second, Hz, at most the tick rate. Fixes keep their own clock: they are
    /// taken between ticks when the tick rate is not a multiple.
    pub rate: f64,
    /// Time from a fix being taken to its arrival at the flight computer, s: it arrives at the
    /// first tick at least this long after it was taken.
    pub latency: f64,
    /// White noise (standard deviation) per component.
    pub noise: FixNoise,
    /// The fraction of fixes lost, in `[0, 1)`.
    pub dropout: f64,
    /// The mean length of a run of lost fixes, fixes (>= 1): losses come in bursts.
    pub dropout_burst: f64,
    /// The fraction of fixes that are outliers, in `[0, 1)`.
    pub outlier: f64,
    /// An outlier's extra error (standard deviation) in `x` and `z`, m.
    pub outlier_position: f64,
    /// An outlier's extra error (standard deviation) in `theta`, rad.
    pub outlier_theta: f64,
}

impl Default for FixSettings {
    fn default() -> Self {
        Self {
            rate: 100.0,
            latency: 0.010,
            noise: FixNoise::default(),
            dropout: 0.01,
            dropout_burst: 3.0,
            outlier: 0.001,
            outlier_position: 0.05,
            outlier_theta: 0.05,
        }
    }
}

/// One axis's state: its bias now.
#[derive(Clone, Copy, Debug)]
struct Axis {
    settings: AxisSettings,
    bias: f64,
}

impl Axis {
    fn new(settings: AxisSettings) -> Self {
        Self {
            settings,
            bias: settings.bias,
        }
    }

    /// The sample of `value` averaged over `period` s. The draws: the bias walk (when `walk`),
    /// then the noise (each only when its setting is non-zero).
    fn sample(&mut self, value: f64, period: f64, walk: bool, rng: &mut Rng) -> f64 {
        let s = &self.settings;
        if walk && s.bias_walk > 0.0 {
            self.bias += s.bias_walk * period.sqrt() * rng.normal();
        }
        let mut out = (1.0 + s.scale) * value + self.bias;
        if s.noise_density > 0.0 {
            out += s.noise_density / period.sqrt() * rng.normal();
        }
        if s.range > 0.0 {
            out = out.clamp(-s.range, s.range);
        }
        if s.quantization > 0.0 {
            out = (out / s.quantization).round() * s.quantization;
        }
        out
    }
}

/// The IMU model: the true pitch rate and specific force averaged over each period, from the
/// true states at its ends, through each axis's errors.
#[derive(Clone, Debug)]
pub struct Imu {
    gyro: Axis,
    accel_x: Axis,
    accel_z: Axis,
    gravity: f64,
    rng: Rng,
}

impl Imu {
    /// The IMU of `settings` in a world of `gravity`, seeded.
    #[must_use]
    pub fn new(settings: &ImuSettings, gravity: f64, seed: u64) -> Self {
        Self {
            gyro: Axis::new(settings.gyro),
            accel_x: Axis::new(settings.accel_x),
            accel_z: Axis::new(settings.accel_z),
            gravity,
            rng: Rng::new(seed),
        }
    }

    /// The true averages over a period of `period` s from `from` to `to`: the pitch rate
    /// `(theta_1 - theta_0) / T`, and the specific force `(v_1 - v_0) / T + (0, g)` in the body
    /// frame at the mean pitch (an impact inside the period shows as the spike it is).
    #[must_use]
    pub fn truth(&self, from: &State<f64>, to: &State<f64>, period: f64) -> ImuSample<f64> {
        let force_x = (to.xdot - from.xdot) / period;
        let force_z = (to.zdot - from.zdot) / period + self.gravity;
        let (sin, cos) = (0.5 * (from.theta + to.theta)).sin_cos();
        ImuSample {
            gyro: (to.theta - from.theta) / period,
            accel_x: force_x * cos - force_z * sin,
            accel_z: force_x * sin + force_z * cos,
        }
    }

    /// The sample of a period: [`Imu::truth`] through the errors. Draws in axis order (gyro,
    /// `x`, `z`).
    pub fn sample(&mut self, from: &State<f64>, to: &State<f64>, period: f64) -> ImuSample<f64> {
        self.sample_walking(from, to, period, true)
    }

    /// The sample of part of a period (an interrupt between two ticks): as
    /// [`Imu::sample`], but the biases do not walk (the next tick's sample walks them over
    /// the whole period).
    pub fn sample_part(
        &mut self,
        from: &State<f64>,
        to: &State<f64>,
        period: f64,
    ) -> ImuSample<f64> {
        self.sample_walking(from, to, period, false)
    }

    fn sample_walking(
        &mut self,
        from: &State<f64>,
        to: &State<f64>,
        period: f64,
        walk: bool,
    ) -> ImuSample<f64> {
        let truth = self.truth(from, to, period);
        let rng = &mut self.rng;
        ImuSample {
            gyro: self.gyro.sample(truth.gyro, period, walk, rng),
            accel_x: self.accel_x.sample(truth.accel_x, period, walk, rng),
            accel_z: self.accel_z.sample(truth.accel_z, period, walk, rng),
        }
    }

    /// The biases now `(gyro, accel_x, accel_z)`, for the log and the tests.
    #[must_use]
    pub fn biases(&self) -> [f64; 3] {
        [self.gyro.bias, self.accel_x.bias, self.accel_z.bias]
    }
}

/// The position fixes: taken every `1 / rate` s on their own clock (between ticks, the true
/// pose interpolated by cubic Hermite from the ticks' states and rates), delivered at the first
/// tick at least `latency` after, some lost (in bursts), some outliers.
#[derive(Clone, Debug)]
pub struct Fixes {
    settings: FixSettings,
    period_nanos: i64,
    latency_nanos: i64,
    next_nanos: i64,
    /// Taken and not yet delivered, oldest first: `(arrival time, the fix)`.
    pending: VecDeque<(i64, PositionFix<f64>)>,
    /// The last fix taken was lost.
    losing: bool,
    rng: Rng,
}

impl Fixes {
    /// The fixes of `settings`, the first taken at time 0.
    #[must_use]
    pub fn new(settings: FixSettings, seed: u64) -> Self {
        let period_nanos = ((1e9 / settings.rate).round() as i64).max(1);
        let latency_nanos = (settings.latency * 1e9).round().max(0.0) as i64;
        Self {
            settings,
            period_nanos,
            latency_nanos,
            next_nanos: 0,
            pending: VecDeque::with_capacity((latency_nanos / period_nanos) as usize + 2),
            losing: false,
            rng: Rng::new(seed),
        }
    }

    /// The probability that a fix is lost after one that was not: the two-state chain whose
    /// losses last `dropout_burst` fixes on average and make up `dropout` of all fixes.
    fn start_loss(&self) -> f64 {
        let s = &self.settings;
        if s.dropout <= 0.0 {
            return 0.0;
        }
        (s.dropout / (s.dropout_burst * (1.0 - s.dropout))).min(1.0)
    }

    /// The tick at `nanos` with the true state `truth` (`last`: the previous tick's time and
    /// true state): takes the fixes due since, and returns the newest fix that has arrived
    /// (an older one arriving at the same tick is superseded).
    pub fn tick(
        &mut self,
        nanos: i64,
        last: Option<(i64, State<f64>)>,
        truth: &State<f64>,
    ) -> Option<PositionFix<f64>> {
        while self.next_nanos <= nanos {
            let at = self.next_nanos;
            let pose = match last {
                Some((then, from)) if then < at && nanos > then => {
                    hermite(then, &from, nanos, truth, at)
                }
                _ => *truth,
            };
            self.take(at, &pose);
            self.next_nanos = self.next_nanos.saturating_add(self.period_nanos);
        }
        let mut arrived = None;
        while let Some(&(arrival, fix)) = self.pending.front() {
            if arrival > nanos {
                break;
            }
            self.pending.pop_front();
            arrived = Some(fix);
        }
        arrived
    }

    /// A fix taken at `nanos` of the pose `truth`. Draws: the loss, then (if kept) the noise
    /// of `x`, `z`, `theta`, the outlier test and, for an outlier, its three errors.
    fn take(&mut self, nanos: i64, truth: &State<f64>) {
        let s = self.settings;
        let keep_losing = 1.0 - 1.0 / s.dropout_burst.max(1.0);
        let p_loss = if self.losing {
            keep_losing
        } else {
            self.start_loss()
        };
        self.losing = p_loss > 0.0 && self.rng.unit() < p_loss;
        if self.losing {
            return;
        }
        let mut fix = PositionFix {
            taken_nanos: nanos,
            x: truth.x + s.noise.x * self.rng.normal(),
            z: truth.z + s.noise.z * self.rng.normal(),
            theta: truth.theta + s.noise.theta * self.rng.normal(),
        };
        if s.outlier > 0.0 && self.rng.unit() < s.outlier {
            fix.x += s.outlier_position * self.rng.normal();
            fix.z += s.outlier_position * self.rng.normal();
            fix.theta += s.outlier_theta * self.rng.normal();
        }
        self.pending
            .push_back((nanos.saturating_add(self.latency_nanos), fix));
    }
}

/// The pose at `at` between two ticks, by cubic Hermite interpolation of `x`, `z`, `theta`
/// with their rates (the rates themselves are interpolated linearly; fixes do not use them).
fn hermite(t0: i64, a: &State<f64>, t1: i64, b: &State<f64>, at: i64) -> State<f64> {
    let span = (t1 - t0) as f64 * 1e-9;
    let s = (at - t0) as f64 / (t1 - t0) as f64;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let curve = |p0: f64, v0: f64, p1: f64, v1: f64| {
        h00 * p0 + h10 * span * v0 + h01 * p1 + h11 * span * v1
    };
    let line = |v0: f64, v1: f64| v0 + s * (v1 - v0);
    State {
        x: curve(a.x, a.xdot, b.x, b.xdot),
        xdot: line(a.xdot, b.xdot),
        z: curve(a.z, a.zdot, b.z, b.zdot),
        zdot: line(a.zdot, b.zdot),
        theta: curve(a.theta, a.thetadot, b.theta, b.thetadot),
        thetadot: line(a.thetadot, b.thetadot),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn level(x: f64, xdot: f64, theta: f64) -> State<f64> {
        State {
            x,
            xdot,
            z: 2.8,
            zdot: 0.0,
            theta,
            thetadot: 0.0,
        }
    }

    #[test]
    fn the_accelerometer_reads_the_specific_force_in_the_body_frame() {
        let imu = Imu::new(&ImuSettings::default(), G, 1);
        // A level hover: g along the thrust axis.
        let hover = imu.truth(&level(0.0, 0.0, 0.0), &level(0.0, 0.0, 0.0), 1e-3);
        assert!(hover.gyro == 0.0 && hover.accel_x.abs() < 1e-12);
        assert!((hover.accel_z - G).abs() < 1e-12);
        // Tilted by 0.2 rad, thrust u/m along the body axis accelerating the vehicle sideways:
        // a = (u/m) (sin, cos) - (0, g); the accelerometer reads (0, u/m).
        let (theta, thrust) = (0.2_f64, 11.0);
        let a = (thrust * theta.sin(), thrust * theta.cos() - G);
        let from = State {
            theta,
            ..level(0.0, 0.0, theta)
        };
        let to = State {
            xdot: a.0 * 1e-3,
            zdot: a.1 * 1e-3,
            ..from
        };
        let sample = imu.truth(&from, &to, 1e-3);
        assert!(sample.accel_x.abs() < 1e-9, "{sample:?}");
        assert!((sample.accel_z - thrust).abs() < 1e-9, "{sample:?}");
    }

    #[test]
    fn an_axis_has_its_noise_density_bias_scale_range_and_steps() {
        let settings = AxisSettings {
            noise_density: 1e-3,
            bias: 0.05,
            bias_walk: 0.0,
            scale: 0.01,
            range: 0.0,
            quantization: 0.0,
        };
        let mut axis = Axis::new(settings);
        let mut rng = Rng::new(7);
        let period = 1e-3;
        let n = 20_000;
        let samples: Vec<f64> = (0..n)
            .map(|_| axis.sample(2.0, period, true, &mut rng))
            .collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let sd = (samples.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        // (1 + scale) 2 + bias, and density / sqrt(T).
        assert!((mean - 2.07).abs() < 1e-3, "{mean}");
        assert!((sd / (1e-3 / period.sqrt()) - 1.0).abs() < 0.03, "{sd}");
        // Saturation then quantisation.
        let mut clipped = Axis::new(AxisSettings {
            range: 1.5,
            quantization: 0.1,
            ..AxisSettings::default()
        });
        assert_eq!(clipped.sample(7.0, period, true, &mut rng), 1.5);
        assert!((clipped.sample(0.234, period, true, &mut rng) - 0.2).abs() < 1e-12);
        // The walk moves the bias by bias_walk sqrt(T) per sample.
        let mut walking = Axis::new(AxisSettings {
            bias_walk: 0.01,
            ..AxisSettings::default()
        });
        let steps: Vec<f64> = (0..n)
            .map(|_| {
                let before = walking.bias;
                walking.sample(0.0, period, true, &mut rng);
                walking.bias - before
            })
            .collect();
        let sd = (steps.iter().map(|s| s * s).sum::<f64>() / n as f64).sqrt();
        assert!((sd / (0.01 * period.sqrt()) - 1.0).abs() < 0.03, "{sd}");
    }

    /// The fixes delivered over `ticks` ticks of `tick_nanos`, the vehicle at rest.
    fn deliveries(
        settings: FixSettings,
        tick_nanos: i64,
        ticks: i64,
    ) -> Vec<(i64, PositionFix<f64>)> {
        let mut fixes = Fixes::new(settings, 3);
        let mut last = None;
        let mut out = Vec::new();
        for k in 0..ticks {
            let now = k * tick_nanos;
            let truth = level(0.1, 0.0, 0.0);
            if let Some(fix) = fixes.tick(now, last, &truth) {
                out.push((now, fix));
            }
            last = Some((now, truth));
        }
        out
    }

    #[test]
    fn fixes_arrive_at_their_rate_and_latency() {
        let clean = FixSettings {
            dropout: 0.0,
            outlier: 0.0,
            ..FixSettings::default()
        };
        let got = deliveries(clean, 1_000_000, 1000);
        // 100 Hz, 10 ms late: taken at 0, 10, ... ms, arriving 10 ms later; 99 in the first second.
        assert_eq!(got.len(), 99);
        for (k, (arrival, fix)) in got.iter().enumerate() {
            assert_eq!(fix.taken_nanos, k as i64 * 10_000_000);
            assert_eq!(*arrival, fix.taken_nanos + 10_000_000);
            assert!((fix.x - 0.1).abs() < 5.0 * 0.5e-3);
        }
        // 70 Hz on a 2 ms tick, 7 ms late: taken between ticks, arriving at the next tick after.
        let odd = FixSettings {
            rate: 70.0,
            latency: 0.007,
            ..clean
        };
        for (arrival, fix) in deliveries(odd, 2_000_000, 1000) {
            assert!(
                arrival >= fix.taken_nanos + 7_000_000 && arrival < fix.taken_nanos + 9_000_000
            );
        }
    }

    #[test]
    fn fixes_are_lost_in_bursts_at_the_rate_asked() {
        let lossy = FixSettings {
            dropout: 0.1,
            dropout_burst: 4.0,
            outlier: 0.0,
            latency: 0.0,
            ..FixSettings::default()
        };
        let got = deliveries(lossy, 1_000_000, 300_000);
        let taken = 30_000;
        let lost = taken - got.len();
        let share = lost as f64 / taken as f64;
        assert!((share - 0.1).abs() < 0.015, "{share}");
        // Runs of losses: the gaps between delivered fixes.
        let mut runs = Vec::new();
        for pair in got.windows(2) {
            let gap = (pair[1].1.taken_nanos - pair[0].1.taken_nanos) / 10_000_000 - 1;
            if gap > 0 {
                runs.push(gap as f64);
            }
        }
        let mean = runs.iter().sum::<f64>() / runs.len() as f64;
        assert!((mean - 4.0).abs() < 0.4, "{mean}");
    }

    #[test]
    fn hermite_interpolation_is_exact_for_a_cubic_course() {
        // x(t) = 1 + 2 t - 3 t^2 + 4 t^3 over [0, 0.01].
        let x = |t: f64| 1.0 + 2.0 * t - 3.0 * t * t + 4.0 * t * t * t;
        let v = |t: f64| 2.0 - 6.0 * t + 12.0 * t * t;
        let at = |t: f64| State {
            x: x(t),
            xdot: v(t),
            ..State::default()
        };
        let mid = hermite(0, &at(0.0), 10_000_000, &at(0.01), 3_000_000);
        assert!((mid.x - x(0.003)).abs() < 1e-12, "{mid:?}");
    }
}
