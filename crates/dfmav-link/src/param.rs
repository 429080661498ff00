//! The parameter protocol: every real value of a flight computer's configuration but the
//! plan's, by name, read and written on an idle vehicle (PX4's parameter protocol, over this
//! link: `dfmav param list|get|set`, `docs/hil.md`, "Parameters").
//!
//! A parameter is named `GROUP.NAME`: `params.mass` (the nominal vehicle parameters,
//! [`dfmav_model::PARAM_NAMES`]), `intervals.wall_position.lower`, `free_flight.height_gain`,
//! `contact.stiffness`, `limits.speed` and, when the computer estimates its state,
//! `estimator.gate`. Their indices are the order of that list. A set is validated with the
//! whole configuration ([`Config::validate`]) and refused, unchanged, if it fails; the
//! parameter hash covers every one of them, so a set changes it and the next run's handshake
//! sees the change.

use dfmav_control::Config;
use dfmav_model::{
    INTERVAL_NAMES, INTERVAL_VALUES, Intervals, PARAM_COUNT, PARAM_NAMES, Params, Real,
};

use crate::upload::{Text, estimator_reals, free_flight_reals};

/// The free-flight gains' names, in their declaration order.
const FREE_FLIGHT: [&str; 8] = [
    "height_gain",
    "height_rate_gain",
    "attitude_gain",
    "attitude_rate_weight",
    "position_level",
    "velocity_level",
    "position_gain",
    "velocity_gain",
];
const CONTACT: [&str; 3] = ["stiffness", "rate_weight", "pitch_margin"];
const LIMITS: [&str; 4] = ["position", "speed", "pitch", "pitch_rate"];
/// The estimator's real settings, in their declaration order.
const ESTIMATOR: [&str; 15] = [
    "gyro_noise",
    "accel_noise",
    "gyro_bias_walk",
    "accel_bias_walk",
    "accel_range",
    "fix_position_noise",
    "fix_pitch_noise",
    "initial_speed",
    "initial_gyro_bias",
    "initial_accel_bias",
    "contact_position_noise",
    "contact_speed_noise",
    "impact_speed_noise",
    "gate",
    "max_position_sigma",
];

// `group_values` holds a group in an array of the largest group's size.
const _: () = assert!(
    INTERVAL_VALUES <= PARAM_COUNT
        && FREE_FLIGHT.len() <= PARAM_COUNT
        && ESTIMATOR.len() <= PARAM_COUNT
);

/// The groups, in index order: their prefix and size.
const GROUPS: [(&str, usize); 6] = [
    ("params", PARAM_COUNT),
    ("intervals", INTERVAL_VALUES),
    ("free_flight", FREE_FLIGHT.len()),
    ("contact", CONTACT.len()),
    ("limits", LIMITS.len()),
    ("estimator", ESTIMATOR.len()),
];

/// The parameters of `config`: all groups, the estimator's only when it has one.
#[must_use]
pub fn count<T, const N: usize>(config: &Config<T, N>) -> usize {
    let all: usize = GROUPS.iter().map(|g| g.1).sum();
    if config.estimator.is_some() {
        all
    } else {
        all - ESTIMATOR.len()
    }
}

/// Group and index in it of parameter `index`.
fn locate(index: usize) -> Option<(usize, usize)> {
    let mut start = 0;
    for (group, (_, size)) in GROUPS.iter().enumerate() {
        if index < start + size {
            return Some((group, index - start));
        }
        start += size;
    }
    None
}

/// Writes the name of parameter `index` (`params.mass`); `false` past the last.
pub fn name_of<T, const N: usize>(config: &Config<T, N>, index: usize, out: &mut Text) -> bool {
    if index >= count(config) {
        return false;
    }
    let Some((group, k)) = locate(index) else {
        return false;
    };
    let (prefix, _) = GROUPS.get(group).copied().unwrap_or(("", 0));
    out.push(prefix);
    out.push(".");
    match group {
        0 => out.push(PARAM_NAMES.get(k).copied().unwrap_or("")),
        1 => {
            out.push(INTERVAL_NAMES.get(k / 2).copied().unwrap_or(""));
            out.push(if k % 2 == 0 { ".lower" } else { ".upper" });
        }
        2 => out.push(FREE_FLIGHT.get(k).copied().unwrap_or("")),
        3 => out.push(CONTACT.get(k).copied().unwrap_or("")),
        4 => out.push(LIMITS.get(k).copied().unwrap_or("")),
        _ => out.push(ESTIMATOR.get(k).copied().unwrap_or("")),
    }
    true
}

/// The index of the parameter named `name`, if `config` has one.
#[must_use]
pub fn index_of<T, const N: usize>(config: &Config<T, N>, name: &[u8]) -> Option<usize> {
    (0..count(config)).find(|&index| {
        let mut text = Text::new();
        name_of(config, index, &mut text) && text.as_bytes() == name
    })
}

/// The reals of a group, in index order (`None` for an estimator the computer has not).
fn group_values<T: Real, const N: usize>(
    config: &Config<T, N>,
    group: usize,
) -> Option<[T; PARAM_COUNT]> {
    let mut out = [T::ZERO; PARAM_COUNT];
    let mut fill = |values: &[T]| {
        for (slot, v) in out.iter_mut().zip(values) {
            *slot = *v;
        }
    };
    match group {
        0 => fill(&config.params.to_array()),
        1 => fill(&config.intervals.to_array()),
        2 => fill(&free_flight_reals(config)),
        3 => {
            let c = &config.contact;
            fill(&[c.stiffness, c.rate_weight, c.pitch_margin]);
        }
        4 => {
            let l = &config.limits;
            fill(&[l.position, l.speed, l.pitch, l.pitch_rate]);
        }
        _ => fill(&estimator_reals(config.estimator.as_ref()?)),
    }
    Some(out)
}

/// The value of parameter `index`.
#[must_use]
pub fn get<T: Real, const N: usize>(config: &Config<T, N>, index: usize) -> Option<T> {
    if index >= count(config) {
        return None;
    }
    let (group, k) = locate(index)?;
    group_values(config, group)?.get(k).copied()
}

/// Sets parameter `index` of `config` to `value` (not validated: [`Config::validate`] is the
/// caller's); `false` for an index `config` has not.
pub fn set<T: Real, const N: usize>(config: &mut Config<T, N>, index: usize, value: T) -> bool {
    if index >= count(config) {
        return false;
    }
    let Some((group, k)) = locate(index) else {
        return false;
    };
    match group {
        0 => {
            let mut values = config.params.to_array();
            let Some(slot) = values.get_mut(k) else {
                return false;
            };
            *slot = value;
            config.params = Params::from_array(values);
        }
        1 => {
            let mut values = config.intervals.to_array();
            let Some(slot) = values.get_mut(k) else {
                return false;
            };
            *slot = value;
            config.intervals = Intervals::from_array(values);
        }
        2 => {
            let g = &mut config.free_flight;
            let slot = match k {
                0 => &mut g.height_gain,
                1 => &mut g.height_rate_gain,
                2 => &mut g.attitude_gain,
                3 => &mut g.attitude_rate_weight,
                4 => &mut g.position_level,
                5 => &mut g.velocity_level,
                6 => &mut g.position_gain,
                _ => &mut g.velocity_gain,
            };
            *slot = value;
        }
        3 => {
            let c = &mut config.contact;
            let slot = match k {
                0 => &mut c.stiffness,
                1 => &mut c.rate_weight,
                _ => &mut c.pitch_margin,
            };
            *slot = value;
        }
        4 => {
            let l = &mut config.limits;
            let slot = match k {
                0 => &mut l.position,
                1 => &mut l.speed,
                2 => &mut l.pitch,
                _ => &mut l.pitch_rate,
            };
            *slot = value;
        }
        _ => {
            let Some(e) = config.estimator.as_mut() else {
                return false;
            };
            let slot = match k {
                0 => &mut e.gyro_noise,
                1 => &mut e.accel_noise,
                2 => &mut e.gyro_bias_walk,
                3 => &mut e.accel_bias_walk,
                4 => &mut e.accel_range,
                5 => &mut e.fix_position_noise,
                6 => &mut e.fix_pitch_noise,
                7 => &mut e.initial_speed,
                8 => &mut e.initial_gyro_bias,
                9 => &mut e.initial_accel_bias,
                10 => &mut e.contact_position_noise,
                11 => &mut e.contact_speed_noise,
                12 => &mut e.impact_speed_noise,
                13 => &mut e.gate,
                _ => &mut e.max_position_sigma,
            };
            *slot = value;
        }
    }
    true
}
