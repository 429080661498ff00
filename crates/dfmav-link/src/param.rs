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

use dfmav_control::{Config, ContactGains, EstimatorConfig, FreeFlightGains, MeasurementLimits};
use dfmav_model::{
    INTERVAL_NAMES, INTERVAL_VALUES, Intervals, PARAM_COUNT, PARAM_NAMES, Params, Real,
};

use crate::upload::Text;

// The names of each group's fields, in their declaration order (the types' own lists).
const FREE_FLIGHT: [&str; 8] = FreeFlightGains::<f64>::NAMES;
const CONTACT: [&str; 3] = ContactGains::<f64>::NAMES;
const LIMITS: [&str; 4] = MeasurementLimits::<f64>::NAMES;
const ESTIMATOR: [&str; 15] = EstimatorConfig::<f64>::REAL_NAMES;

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
        2 => fill(&config.free_flight.to_array()),
        3 => fill(&config.contact.to_array()),
        4 => fill(&config.limits.to_array()),
        _ => fill(&config.estimator.as_ref()?.reals()),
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
    set_value(config, index, value).is_some()
}

fn set_value<T: Real, const N: usize>(
    config: &mut Config<T, N>,
    index: usize,
    value: T,
) -> Option<()> {
    if index >= count(config) {
        return None;
    }
    let (group, k) = locate(index)?;
    match group {
        0 => config.params = Params::from_array(replaced(config.params.to_array(), k, value)?),
        1 => {
            config.intervals =
                Intervals::from_array(replaced(config.intervals.to_array(), k, value)?);
        }
        2 => {
            config.free_flight =
                FreeFlightGains::from_array(replaced(config.free_flight.to_array(), k, value)?);
        }
        3 => {
            config.contact =
                ContactGains::from_array(replaced(config.contact.to_array(), k, value)?);
        }
        4 => {
            config.limits =
                MeasurementLimits::from_array(replaced(config.limits.to_array(), k, value)?);
        }
        _ => {
            let e = config.estimator.as_mut()?;
            *e = e.with_reals(replaced(e.reals(), k, value)?);
        }
    }
    Some(())
}

/// `values` with its value `k` replaced by `value`; `None` past its end.
fn replaced<T, const K: usize>(mut values: [T; K], k: usize, value: T) -> Option<[T; K]> {
    *values.get_mut(k)? = value;
    Some(values)
}
