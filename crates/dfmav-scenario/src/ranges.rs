//! The range of every numeric scenario key, in one table. The ranges keep a run's memory and
//! time bounded (no 34 GB Zeno buffer, no billion-entry wind list) and reject values no vehicle
//! of this kind has, before the physics' own checks ([`dfmav_model::Params::validate`]) run.
//! `docs/scenario.md` shows this table (a test keeps the two equal).

use std::f64::consts::FRAC_PI_2;

use dfmav_control::MAX_LATENCY_TICKS;
use std::fmt::Write as _;

/// The range of one key. Array elements are written `wind.steps[].t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyRange {
    /// The dotted key path.
    pub key: &'static str,
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
    /// Unit, or what is counted.
    pub unit: &'static str,
}

const fn r(key: &'static str, min: f64, max: f64, unit: &'static str) -> KeyRange {
    KeyRange {
        key,
        min,
        max,
        unit,
    }
}

/// Just inside `(-pi/2, pi/2)`, rad.
const PITCH: f64 = FRAC_PI_2 - 1e-3;

/// Most integration steps one run may take (`duration / step`): about 30 s of wall time
/// unlogged.
pub const MAX_STEPS: f64 = 1e8;

/// Largest scenario file, bytes.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Every numeric key of a scenario file and its range. Keys of lists (`wind.steps`) bound the
/// list's length.
pub const KEY_RANGES: &[KeyRange] = &[
    r("run.duration", 1e-3, 1e5, "s"),
    r("run.step", 1e-6, 0.1, "s"),
    r("run.tick", 1e-6, 1.0, "s"),
    r("run.seed", 0.0, i64::MAX as f64, "integer"),
    r("run.log_every", 1.0, 1e6, "ticks"),
    r("run.view_every", 1.0, 1e6, "ticks"),
    r("run.status_every", 1.0, 1e6, "ticks"),
    r("run.scene_every", 1.0, 1e6, "ticks"),
    r("vehicle.mass", 1e-3, 1e3, "kg"),
    r("vehicle.gravity", 0.1, 100.0, "m/s^2"),
    r("vehicle.inertia", 1e-6, 1e3, "kg m^2"),
    r("vehicle.arm_length", 1e-3, 10.0, "m"),
    r("vehicle.flap_arm_length", 1e-3, 10.0, "m"),
    r("vehicle.arm_angle", 1e-3, PITCH, "rad"),
    r("vehicle.flap_arm_angle", 1e-3, PITCH, "rad"),
    r("vehicle.flap_lift_gain", 1e-3, 100.0, "1/rad"),
    r("vehicle.flap_torque_gain", 1e-4, 100.0, "m/rad"),
    r("vehicle.ram_drag", 0.0, 1e3, "N s/m"),
    r("vehicle.wall_friction", 0.0, 1e3, "N s/m"),
    r("vehicle.coulomb_friction", 0.0, 10.0, "-"),
    r("vehicle.coulomb_speed", 1e-4, 100.0, "m/s"),
    r("vehicle.thrust_min", 1e-3, 1e5, "N"),
    r("vehicle.thrust_max", 1e-3, 1e5, "N"),
    r("vehicle.flap_max", 1e-3, PITCH, "rad"),
    r("vehicle.wall_position", -1e3, 1e3, "m"),
    r("vehicle.impact_stiffness", 1e-3, 1e8, "1/s^2"),
    r("vehicle.impact_damping", 1e-3, 1e5, "1/s"),
    r("vehicle.restitution", 1e-6, 1.0, "-"),
    r("vehicle.energy_loss", 1e-6, 1.0, "-"),
    r("vehicle.impact_window", 1e-6, 10.0, "s"),
    r("uncertainty.wall_lower", -1e3, 1e3, "m"),
    r("uncertainty.wall_upper", -1e3, 1e3, "m"),
    r("uncertainty.impact_stiffness_spread", 0.0, 0.95, "-"),
    r("uncertainty.impact_damping_spread", 0.0, 0.95, "-"),
    r("uncertainty.mass_spread", 0.0, 0.95, "-"),
    r("initial.x", -1e3, 1e3, "m"),
    r("initial.xdot", -50.0, 50.0, "m/s"),
    r("initial.z", -1e3, 1e3, "m"),
    r("initial.zdot", -50.0, 50.0, "m/s"),
    r("initial.theta", -PITCH, PITCH, "rad"),
    r("initial.thetadot", -50.0, 50.0, "rad/s"),
    r("controller.free_flight.eps", 1e-4, 10.0, "-"),
    r("controller.free_flight.attitude_gain", 1e-3, 1e4, "-"),
    r(
        "controller.free_flight.attitude_rate_weight",
        1e-4,
        100.0,
        "s",
    ),
    r("controller.free_flight.l", 1e-3, 1e3, "-"),
    r("controller.free_flight.position_level", 1e-4, 100.0, "m/s"),
    r("controller.free_flight.vertical_gain", 1e-3, 1e5, "N/m"),
    r("controller.free_flight.velocity_level", 1e-6, 1e4, "-"),
    r("controller.free_flight.position_gain", 1e-6, 1e4, "1/s"),
    r("controller.free_flight.velocity_gain", 1e-6, 1e4, "s/m"),
    r("controller.contact.stiffness", 1e-3, 1e6, "1/s^2"),
    r("controller.contact.rate_weight", 1e-4, 100.0, "s"),
    r("controller.contact.pitch_margin", 1e-4, 0.5, "rad"),
    r("controller.limits.position", 1e-3, 1e6, "m"),
    r("controller.limits.speed", 1e-3, 1e4, "m/s"),
    r("controller.limits.pitch", 1e-3, 3.2, "rad"),
    r("controller.limits.pitch_rate", 1e-3, 1e4, "rad/s"),
    r(
        "controller.latency_ticks",
        0.0,
        MAX_LATENCY_TICKS as f64,
        "ticks",
    ),
    r(
        "controller.estimator.gyro_noise",
        1e-9,
        1.0,
        "rad/s/sqrt(Hz)",
    ),
    r(
        "controller.estimator.accel_noise",
        1e-9,
        10.0,
        "m/s^2/sqrt(Hz)",
    ),
    r(
        "controller.estimator.gyro_bias_walk",
        0.0,
        1.0,
        "rad/s/sqrt(s)",
    ),
    r(
        "controller.estimator.accel_bias_walk",
        0.0,
        10.0,
        "m/s^2/sqrt(s)",
    ),
    r("controller.estimator.accel_range", 1.0, 1e4, "m/s^2"),
    r("controller.estimator.fix_position_noise", 1e-6, 1.0, "m"),
    r("controller.estimator.fix_pitch_noise", 1e-6, 1.0, "rad"),
    r(
        "controller.estimator.gate",
        1.0,
        100.0,
        "standard deviations",
    ),
    r("controller.estimator.max_rejections", 1.0, 1e6, "fixes"),
    r("sensors.noise.x", 0.0, 1e3, "m"),
    r("sensors.noise.xdot", 0.0, 1e3, "m/s"),
    r("sensors.noise.z", 0.0, 1e3, "m"),
    r("sensors.noise.zdot", 0.0, 1e3, "m/s"),
    r("sensors.noise.theta", 0.0, 1e3, "rad"),
    r("sensors.noise.thetadot", 0.0, 1e3, "rad/s"),
    r("sensors.bias.x", -1e3, 1e3, "m"),
    r("sensors.bias.xdot", -1e3, 1e3, "m/s"),
    r("sensors.bias.z", -1e3, 1e3, "m"),
    r("sensors.bias.zdot", -1e3, 1e3, "m/s"),
    r("sensors.bias.theta", -1e3, 1e3, "rad"),
    r("sensors.bias.thetadot", -1e3, 1e3, "rad/s"),
    r("sensors.quantization.x", 0.0, 1e3, "m"),
    r("sensors.quantization.xdot", 0.0, 1e3, "m/s"),
    r("sensors.quantization.z", 0.0, 1e3, "m"),
    r("sensors.quantization.zdot", 0.0, 1e3, "m/s"),
    r("sensors.quantization.theta", 0.0, 1e3, "rad"),
    r("sensors.quantization.thetadot", 0.0, 1e3, "rad/s"),
    r("sensors.latency_ticks", 0.0, 1000.0, "ticks"),
    r("sensors.imu.gyro.noise_density", 0.0, 1e3, "rad/s/sqrt(Hz)"),
    r("sensors.imu.gyro.bias", -1e3, 1e3, "rad/s"),
    r("sensors.imu.gyro.bias_walk", 0.0, 1e3, "rad/s/sqrt(s)"),
    r("sensors.imu.gyro.scale", -0.5, 0.5, "fraction"),
    r("sensors.imu.gyro.range", 0.0, 1e6, "rad/s"),
    r("sensors.imu.gyro.quantization", 0.0, 1e3, "rad/s"),
    r(
        "sensors.imu.accel_x.noise_density",
        0.0,
        1e3,
        "m/s^2/sqrt(Hz)",
    ),
    r("sensors.imu.accel_x.bias", -1e3, 1e3, "m/s^2"),
    r("sensors.imu.accel_x.bias_walk", 0.0, 1e3, "m/s^2/sqrt(s)"),
    r("sensors.imu.accel_x.scale", -0.5, 0.5, "fraction"),
    r("sensors.imu.accel_x.range", 0.0, 1e6, "m/s^2"),
    r("sensors.imu.accel_x.quantization", 0.0, 1e3, "m/s^2"),
    r(
        "sensors.imu.accel_z.noise_density",
        0.0,
        1e3,
        "m/s^2/sqrt(Hz)",
    ),
    r("sensors.imu.accel_z.bias", -1e3, 1e3, "m/s^2"),
    r("sensors.imu.accel_z.bias_walk", 0.0, 1e3, "m/s^2/sqrt(s)"),
    r("sensors.imu.accel_z.scale", -0.5, 0.5, "fraction"),
    r("sensors.imu.accel_z.range", 0.0, 1e6, "m/s^2"),
    r("sensors.imu.accel_z.quantization", 0.0, 1e3, "m/s^2"),
    r("sensors.fix.rate", 0.01, 1e6, "Hz"),
    r("sensors.fix.latency", 0.0, 10.0, "s"),
    r("sensors.fix.noise.x", 0.0, 1e3, "m"),
    r("sensors.fix.noise.z", 0.0, 1e3, "m"),
    r("sensors.fix.noise.theta", 0.0, 1e3, "rad"),
    r("sensors.fix.dropout", 0.0, 0.99, "fraction"),
    r("sensors.fix.dropout_burst", 1.0, 1e6, "fixes"),
    r("sensors.fix.outlier", 0.0, 0.99, "fraction"),
    r("sensors.fix.outlier_position", 0.0, 1e3, "m"),
    r("sensors.fix.outlier_theta", 0.0, 1e3, "rad"),
    r("actuators.thrust_time_constant", 0.0, 100.0, "s"),
    r("actuators.flap_rate_limit", 0.0, 1e4, "rad/s"),
    r("wind.x", -1e4, 1e4, "N"),
    r("wind.z", -1e4, 1e4, "N"),
    r("wind.steps", 0.0, 100_000.0, "entries"),
    r("wind.steps[].t", 0.0, 1e5, "s"),
    r("wind.steps[].x", -1e4, 1e4, "N"),
    r("wind.steps[].z", -1e4, 1e4, "N"),
    r("wind.gusts", 0.0, 64.0, "entries"),
    r("wind.gusts[].start", 0.0, 1e5, "s"),
    r("wind.gusts[].duration", 1e-6, 1e5, "s"),
    r("wind.gusts[].x", -1e4, 1e4, "N"),
    r("wind.gusts[].z", -1e4, 1e4, "N"),
    r("wind.turbulence", 0.0, 1e4, "N"),
    r("wind.turbulence_time", 0.0, 1e5, "s"),
    r("impact.zeno_impacts", 1.0, 1000.0, "impacts"),
    r("impact.zeno_window", 1e-6, 100.0, "s"),
    r("impact.rest_speed", 0.0, 10.0, "m/s"),
    r("plan.min_dwell", 0.0, 1e5, "s"),
    r("plan.max_rebounds", 1.0, 255.0, "rebounds"),
    r("plan.max_jerk", 0.0, 1e4, "m/s^3"),
    r("plan.phase", 1.0, 32.0, "entries"),
    r("plan.phase[].constant", -1e6, 1e6, "m or rad"),
    r("plan.phase[].value", -1e6, 1e6, "m or rad"),
    r("plan.phase[].rate", -1e6, 1e6, "m/s or rad/s"),
    r("plan.phase[].law.accel", -1e4, 1e4, "m/s^2 or rad/s^2"),
    r("plan.phase[].law.until_rate", -1e4, 1e4, "m/s or rad/s"),
    r("plan.phase[].law.peak_rate", -1e4, 1e4, "m/s or rad/s"),
    r("plan.phase[].law.duration", 1e-6, 1e5, "s"),
    r("plan.phase[].law.gain", 1e-6, 1e4, "1/s"),
    r("plan.approach.margin", 1.0, 10.0, "-"),
    r("plan.approach.max_contact_speed", 1e-3, 10.0, "m/s"),
    r("plan.approach.near_contact_speed", 1e-3, 10.0, "m/s"),
    r("plan.approach.redock_accel", 1e-3, 5.0, "m/s^2"),
    r("plan.approach.redock_rate", 1e-3, 1.0, "m/s"),
    r("plan.approach.redock_restitution", 1e-3, 0.999, "-"),
    r("plan.phase[].triggers", 0.0, 4.0, "entries"),
    r("plan.phase[].triggers[].elapsed", 0.0, 1e5, "s"),
    r("plan.phase[].triggers[].at", 0.0, 1e5, "s"),
    r(
        "plan.phase[].triggers[].wall_distance_below",
        -1e6,
        1e6,
        "m",
    ),
    r("plan.phase[].triggers[].value_below", -1e6, 1e6, "m or rad"),
    r("plan.phase[].triggers[].value_above", -1e6, 1e6, "m or rad"),
];

/// `plan.phase[2].law.accel` -> `plan.phase[].law.accel`.
#[must_use]
pub fn pattern_of(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut in_index = false;
    for c in key.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// The range of a key (`plan.phase[2].law.accel` finds `plan.phase[].law.accel`).
#[must_use]
pub fn range_of(key: &str) -> Option<&'static KeyRange> {
    // `[nominal]` takes the keys of `[vehicle]`, in the same ranges.
    if let Some(field) = key.strip_prefix("nominal.") {
        return range_of(&format!("vehicle.{field}"));
    }
    let pattern = pattern_of(key);
    KEY_RANGES.iter().find(|r| r.key == pattern)
}

/// A range bound as people write it: `1e-6`, `0.5`, `1e5`.
pub(crate) fn number(v: f64) -> String {
    if v == i64::MAX as f64 {
        "2^63 - 1".to_owned()
    } else if v.to_bits() == PITCH.to_bits() {
        "pi/2 - 0.001".to_owned()
    } else if v.to_bits() == (-PITCH).to_bits() {
        "-(pi/2 - 0.001)".to_owned()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The table as Markdown, as `docs/scenario.md` shows it.
#[must_use]
pub fn ranges_markdown() -> String {
    let mut out = String::from("| key | min | max | unit |\n|---|---|---|---|\n");
    for r in KEY_RANGES {
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} |",
            r.key,
            number(r.min),
            number(r.max),
            r.unit
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_drop_indices() {
        assert_eq!(
            pattern_of("plan.phase[12].triggers[3].at"),
            "plan.phase[].triggers[].at"
        );
        assert!(range_of("plan.phase[7].law.accel").is_some());
        assert!(range_of("vehicle.masss").is_none());
    }

    #[test]
    fn every_vehicle_parameter_has_a_range_and_every_vehicle_range_a_parameter() {
        // A field added to `dfmav_model::Params` (one line in its field list) fails here until
        // its scenario key has a range.
        for name in dfmav_model::PARAM_NAMES {
            let key = format!("vehicle.{name}");
            assert!(range_of(&key).is_some(), "{key} has no range");
        }
        for r in KEY_RANGES.iter().filter(|r| r.key.starts_with("vehicle.")) {
            assert!(
                dfmav_model::PARAM_NAMES.contains(&&r.key["vehicle.".len()..]),
                "{} is no parameter",
                r.key
            );
        }
    }

    #[test]
    fn ranges_are_ordered_and_unique() {
        for (k, r) in KEY_RANGES.iter().enumerate() {
            assert!(r.min <= r.max, "{}", r.key);
            assert!(
                KEY_RANGES.iter().skip(k + 1).all(|o| o.key != r.key),
                "{} twice",
                r.key
            );
        }
    }
}
