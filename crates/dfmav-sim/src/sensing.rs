//! What sits between the plant and the controller (SPEC 7): sensors, actuators, wind.

use std::collections::VecDeque;

use dfmav_control::{ImuSample, PositionFix};
use dfmav_model::{Disturbance, Input, Params, State};
use serde::{Deserialize, Serialize};

pub use crate::inertial::{AxisSettings, FixNoise, FixSettings, ImuSettings};
use crate::inertial::{Fixes, Imu};
use crate::rng::Rng;

/// Per-component settings for the six measured states `(x, xdot, z, zdot, theta, thetadot)`:
/// the state type itself, so the scenario's tables (`sensors.noise.x`, ...) have its field
/// names and order ([`dfmav_model::STATE_NAMES`]).
pub type PerState = State<f64>;

/// What the flight computer is given to measure the state with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// The whole state, with the noise, bias, quantisation and latency below (SPEC 7).
    #[default]
    State,
    /// An IMU at the tick and late position fixes ([`ImuSettings`], [`FixSettings`]); the
    /// flight computer estimates the state.
    Imu,
}

impl SensorKind {
    /// `"state"` or `"imu"`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::State => "state",
            Self::Imu => "imu",
        }
    }
}

/// Sensor settings. Ideal full-state sensing by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSettings {
    /// Full state (default) or IMU and position fixes.
    pub kind: SensorKind,
    /// Standard deviation of white Gaussian noise per component (units of the component).
    pub noise: PerState,
    /// Constant bias per component.
    pub bias: PerState,
    /// Quantisation step per component (0 = none).
    pub quantization: PerState,
    /// The measured state is this many controller ticks old (the contact sensor and the impact
    /// counter are not delayed: they are switches).
    pub latency_ticks: u32,
    /// The IMU of `kind = "imu"`.
    pub imu: ImuSettings,
    /// The position fixes of `kind = "imu"`.
    pub fix: FixSettings,
}

/// What the estimator is told of the fixes' schedule, in ticks of `tick_nanos`: one fix about
/// every `every` ticks (the tick rate over the fix rate, rounded, at least 1), and the horizon's
/// lag, the latency rounded up to whole ticks. `None` for a fix rate above the tick rate or not
/// positive.
#[must_use]
pub fn fix_schedule(fix: &FixSettings, tick_nanos: i64) -> Option<(u64, u64)> {
    let tick = tick_nanos as f64 * 1e-9;
    if !(fix.rate > 0.0 && tick > 0.0 && fix.rate * tick <= 1.0 + 1e-9) {
        return None;
    }
    let every = (1.0 / (fix.rate * tick)).round().max(1.0) as u64;
    let ticks = fix.latency / tick;
    // Up to whole ticks, forgiving the rounding of a latency that is one already.
    let lag = (ticks - 1e-9 * ticks.max(1.0)).ceil().max(0.0) as u64;
    Some((every, lag))
}

/// What the sensors report at one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// The measured state (`kind = "state"`; zero for `"imu"`).
    pub state: State<f64>,
    /// The IMU's sample of the period that ends now (`"imu"`, from the second tick on).
    pub imu: Option<ImuSample<f64>>,
    /// The position fix that arrives now (`"imu"`).
    pub fix: Option<PositionFix<f64>>,
}

/// The IMU and fix sources of `kind = "imu"`, with the true state and time of the last tick.
#[derive(Clone, Debug)]
struct Inertial {
    imu: Imu,
    fixes: Fixes,
    last: Option<(i64, State<f64>)>,
}

/// The sensors: delay line, bias, noise, quantisation; or an IMU and position fixes.
#[derive(Clone, Debug)]
pub struct Sensors {
    settings: SensorSettings,
    inertial: Option<Inertial>,
    history: VecDeque<State<f64>>,
    rng: Rng,
    /// The settings as arrays, and whether any component has noise or quantisation, worked
    /// out once: most scenarios have neither, and a measurement is then one addition each.
    bias: [f64; 6],
    noise: Option<[f64; 6]>,
    quantization: Option<[f64; 6]>,
}

impl Sensors {
    /// Sensors with a seeded noise generator, in a world of `gravity` (the IMU's).
    #[must_use]
    pub fn new(settings: SensorSettings, seed: u64, gravity: f64) -> Self {
        let any = |values: [f64; 6]| values.iter().any(|v| *v > 0.0).then_some(values);
        let inertial = (settings.kind == SensorKind::Imu).then(|| Inertial {
            imu: Imu::new(&settings.imu, gravity, seed ^ 0x1A1A_0001),
            fixes: Fixes::new(settings.fix, seed ^ 0xF1F1_0002),
            last: None,
        });
        Self {
            settings,
            inertial,
            history: VecDeque::with_capacity(settings.latency_ticks as usize + 1),
            rng: Rng::new(seed),
            bias: settings.bias.to_array(),
            noise: any(settings.noise.to_array()),
            quantization: any(settings.quantization.to_array()),
        }
    }

    /// The sensors at a controller tick at `nanos` with the true state `truth`.
    pub fn tick(&mut self, nanos: i64, truth: &State<f64>) -> Measurement {
        let Some(inertial) = self.inertial.as_mut() else {
            self.record_tick(truth);
            return Measurement {
                state: self.measure(truth),
                ..Measurement::default()
            };
        };
        let imu = inertial.last.map(|(then, from)| {
            let period = (nanos - then) as f64 * 1e-9;
            inertial.imu.sample(&from, truth, period)
        });
        let fix = inertial.fixes.tick(nanos, inertial.last, truth);
        inertial.last = Some((nanos, *truth));
        Measurement {
            imu,
            fix,
            ..Measurement::default()
        }
    }

    /// The sensors at a contact-sensor interrupt at `nanos` between two ticks: a full-state
    /// sensor's delay line as at the last tick with fresh noise; an IMU's sample of the part of
    /// the period up to now (fresh noise, its bias not walked), and no fix.
    pub fn interrupt(&mut self, nanos: i64, truth: &State<f64>) -> Measurement {
        let Some(inertial) = self.inertial.as_mut() else {
            return Measurement {
                state: self.measure(truth),
                ..Measurement::default()
            };
        };
        let imu = inertial.last.and_then(|(then, from)| {
            let period = (nanos - then) as f64 * 1e-9;
            (period > 0.0).then(|| inertial.imu.sample_part(&from, truth, period))
        });
        Measurement {
            imu,
            ..Measurement::default()
        }
    }

    /// The IMU's biases now `(gyro, accel_x, accel_z)` (`kind = "imu"`).
    #[must_use]
    pub fn imu_biases(&self) -> Option<[f64; 3]> {
        self.inertial.as_ref().map(|i| i.imu.biases())
    }

    /// Records the true state at a controller tick (feeds the delay line; nothing without
    /// latency).
    fn record_tick(&mut self, truth: &State<f64>) {
        if self.settings.latency_ticks == 0 {
            return;
        }
        self.history.push_back(*truth);
        while self.history.len() > self.settings.latency_ticks as usize + 1 {
            self.history.pop_front();
        }
    }

    /// The measurement: the delayed true state (or `now` when there is no history yet or no
    /// latency) with bias, noise and quantisation.
    fn measure(&mut self, now: &State<f64>) -> State<f64> {
        let source = if self.settings.latency_ticks == 0 {
            *now
        } else {
            self.history.front().copied().unwrap_or(*now)
        };
        // Per component: bias, then noise (the draws in component order), then quantisation.
        let mut out = source.to_array();
        for (value, bias) in out.iter_mut().zip(self.bias) {
            *value += bias;
        }
        if let Some(noise) = self.noise {
            for (value, sigma) in out.iter_mut().zip(noise) {
                if sigma > 0.0 {
                    *value += sigma * self.rng.normal();
                }
            }
        }
        if let Some(steps) = self.quantization {
            for (value, step) in out.iter_mut().zip(steps) {
                if step > 0.0 {
                    *value = (*value / step).round() * step;
                }
            }
        }
        State::from_array(out)
    }
}

/// Actuator settings. Ideal (saturation only) by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorSettings {
    /// First-order motor lag of the thrust, s (0 = none).
    pub thrust_time_constant: f64,
    /// Flap rate limit, rad/s (0 = none).
    pub flap_rate_limit: f64,
}

/// The actuators: saturation to the input box, optional thrust lag and flap rate limit, both
/// discretised exactly at the integration step (the output is held over each step).
#[derive(Clone, Copy, Debug)]
pub struct Actuators {
    settings: ActuatorSettings,
    output: Input<f64>,
}

impl Actuators {
    /// Actuators starting at `initial` (hover thrust, neutral flap).
    #[must_use]
    pub fn new(settings: ActuatorSettings, initial: Input<f64>) -> Self {
        Self {
            settings,
            output: initial,
        }
    }

    /// The input applied over a step of length `h` for a command: saturated, then lagged and
    /// rate limited from the previous output.
    pub fn apply(&mut self, params: &Params<f64>, command: Input<f64>, h: f64) -> Input<f64> {
        let target = command.clamped(params);
        let tau = self.settings.thrust_time_constant;
        if tau <= 0.0 && self.settings.flap_rate_limit <= 0.0 {
            // Ideal actuators: the saturated command (clamping it again changes nothing).
            self.output = target;
            return target;
        }
        let thrust = if tau > 0.0 {
            target.thrust + (self.output.thrust - target.thrust) * (-h / tau).exp()
        } else {
            target.thrust
        };
        let rate = self.settings.flap_rate_limit;
        let flap = if rate > 0.0 {
            let limit = rate * h;
            self.output.flap + (target.flap - self.output.flap).clamp(-limit, limit)
        } else {
            target.flap
        };
        self.output = Input { thrust, flap }.clamped(params);
        self.output
    }

    /// The last applied input.
    #[must_use]
    pub fn output(&self) -> Input<f64> {
        self.output
    }
}

/// A wind step: from `t` on, add `(x, z)` N.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindStep {
    /// Start, s.
    pub t: f64,
    /// Added `d_x`, N.
    #[serde(default)]
    pub x: f64,
    /// Added `d_z`, N.
    #[serde(default)]
    pub z: f64,
}

/// A "1 - cos" gust: `amplitude (1 - cos(2 pi (t - start) / duration)) / 2` during
/// `[start, start + duration]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start, s.
    pub start: f64,
    /// Duration, s, > 0.
    pub duration: f64,
    /// Peak `d_x`, N.
    #[serde(default)]
    pub x: f64,
    /// Peak `d_z`, N.
    #[serde(default)]
    pub z: f64,
}

/// Wind: constant force, steps, gusts and optional seeded turbulence (white noise through a
/// first-order filter). Evaluated at the start of each integration step and held over it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSettings {
    /// Constant `d_x`, N.
    pub x: f64,
    /// Constant `d_z`, N.
    pub z: f64,
    /// Steps.
    pub steps: Vec<WindStep>,
    /// Gusts.
    pub gusts: Vec<Gust>,
    /// Standard deviation of the turbulence force, N (0 = none).
    pub turbulence: f64,
    /// Correlation time of the turbulence, s (> 0 when `turbulence` > 0).
    pub turbulence_time: f64,
}

/// The wind model's state.
#[derive(Clone, Debug)]
pub struct Wind {
    settings: WindSettings,
    /// Start times of the steps, in time order.
    step_times: Vec<f64>,
    /// The constant force plus the steps up to each one, summed in time order.
    step_sums: Vec<(f64, f64)>,
    rng: Rng,
    turbulence: [f64; 2],
}

impl Wind {
    /// Wind with a seeded turbulence generator. The steps are put in time order (scenario
    /// files must give them so).
    #[must_use]
    pub fn new(mut settings: WindSettings, seed: u64) -> Self {
        settings.steps.sort_by(|a, b| a.t.total_cmp(&b.t));
        let step_times = settings.steps.iter().map(|s| s.t).collect();
        let mut sum = (settings.x, settings.z);
        let step_sums = settings
            .steps
            .iter()
            .map(|s| {
                sum = (sum.0 + s.x, sum.1 + s.z);
                sum
            })
            .collect();
        Self {
            settings,
            step_times,
            step_sums,
            rng: Rng::new(seed),
            turbulence: [0.0; 2],
        }
    }

    /// The force at time `t`, advancing the turbulence filter by `h`. The active steps are
    /// found by bisection: the cost does not grow with the length of the list.
    pub fn at(&mut self, t: f64, h: f64) -> Disturbance<f64> {
        let s = &self.settings;
        let active = self.step_times.partition_point(|start| *start <= t);
        let (mut x, mut z) = match active.checked_sub(1) {
            Some(last) => self.step_sums.get(last).copied().unwrap_or((s.x, s.z)),
            None => (s.x, s.z),
        };
        for gust in &s.gusts {
            let phase = (t - gust.start) / gust.duration;
            if (0.0..=1.0).contains(&phase) {
                let shape = 0.5 * (1.0 - (std::f64::consts::TAU * phase).cos());
                x += gust.x * shape;
                z += gust.z * shape;
            }
        }
        if s.turbulence > 0.0 {
            // Exact discretisation of a first-order Gauss-Markov process.
            let decay = (-h / s.turbulence_time).exp();
            let drive = s.turbulence * (1.0 - decay * decay).sqrt();
            for value in &mut self.turbulence {
                *value = decay * *value + drive * self.rng.normal();
            }
            x += self.turbulence[0];
            z += self.turbulence[1];
        }
        Disturbance { x, z }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wind_steps_sum_as_the_list_says() {
        let steps = (0..1000)
            .map(|k| WindStep {
                t: f64::from(k) * 0.01,
                x: 0.001 * f64::from(k % 7),
                z: -0.002 * f64::from(k % 3),
            })
            .collect::<Vec<_>>();
        let settings = WindSettings {
            x: 0.3,
            z: -0.1,
            steps: steps.clone(),
            ..WindSettings::default()
        };
        let mut wind = Wind::new(settings, 1);
        for t in [-1.0, 0.0, 0.005, 0.01, 3.333, 9.99, 10.0, 50.0] {
            // The definition: the constant plus every step that has started, in list order.
            let (mut x, mut z) = (0.3, -0.1);
            for step in &steps {
                if t >= step.t {
                    x += step.x;
                    z += step.z;
                }
            }
            let d = wind.at(t, 1e-3);
            assert_eq!(
                (d.x.to_bits(), d.z.to_bits()),
                (x.to_bits(), z.to_bits()),
                "t = {t}"
            );
        }
    }
}
