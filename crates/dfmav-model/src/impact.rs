//! The hybrid automaton's guards, the compliant-impact restitution law and the reset maps
//! (SPEC 5).

use crate::{ArmAngle, Attitude, Params, Real, State};

/// The impact guard in FF: `alpha_V - alpha_bar` (SPEC 5.1), m. An impact happens when it
/// reaches zero from below with `alpha_V_dot > 0`.
#[inline]
#[must_use]
pub fn impact_guard<T: Real>(params: &Params<T>, state: &State<T>) -> T {
    Attitude::new(params, state.theta)
        .with_arm(ArmAngle::at(params, state.theta))
        .impact_guard(state)
}

/// Outcome of the restitution test of SPEC 5.2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ImpactKind {
    /// `c_R = 0`: the vehicle docks (FF -> VI).
    Inelastic,
    /// `c_R = c_R_bar`: the vehicle rebounds (FF -> FF).
    Elastic,
}

/// The classification of one impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Restitution<T> {
    /// Elastic or inelastic.
    pub kind: ImpactKind,
    /// `c_R`: `0` if inelastic, `c_R_bar` if elastic.
    pub coefficient: T,
    /// The smallest deformation `nu` over `[0, dT_i]` of the compliant model (12), m;
    /// negative means the contact point would leave the wall.
    pub min_deformation: T,
}

/// The coefficient of restitution `c_R(F_X, alpha_V_dot)` of SPEC 5.2, in closed form.
///
/// The compliant model `nu'' + k_d nu' + k_e nu = F_X / M`, `nu(0) = 0`,
/// `nu'(0) = alpha_V_dot`, with `F_X` frozen, decides: the impact is inelastic when
/// `F_X >= 0` and `nu(t) >= 0` on `[0, dT_i]`. For an under-damped model, `nu'` vanishes at
/// times spaced `pi / omega_d` apart, the first a maximum (the wall is being compressed) and the
/// second the lowest minimum (later minima are damped), so the minimum over the window is
/// `min(0, nu(min(t_2, dT_i)))`. Over- and critically damped models never undershoot their
/// static deflection `F_X / k_e >= 0`. No iteration.
///
/// # Example
/// ```
/// use dfmav_model::{restitution, ImpactKind, Params};
/// let params = Params::<f64>::paper();
/// assert_eq!(restitution(&params, 1.0, 1.0).kind, ImpactKind::Elastic);
/// assert_eq!(restitution(&params, 0.57, 0.22).kind, ImpactKind::Inelastic);
/// ```
#[must_use]
pub fn restitution<T: Real>(
    params: &Params<T>,
    lateral_force: T,
    approach_speed: T,
) -> Restitution<T> {
    let min_deformation = min_deformation(params, lateral_force, approach_speed);
    let inelastic = lateral_force >= T::ZERO && min_deformation >= T::ZERO;
    if inelastic {
        Restitution {
            kind: ImpactKind::Inelastic,
            coefficient: T::ZERO,
            min_deformation,
        }
    } else {
        Restitution {
            kind: ImpactKind::Elastic,
            coefficient: params.restitution,
            min_deformation,
        }
    }
}

/// The inelastic threshold of the restitution law: the smallest `F_X / alpha_V_dot` (N s/m) at
/// which an impact is inelastic (SPEC 5.3: 2.2547 for the defaults).
///
/// `nu` of (12) is linear in `(F_X, alpha_V_dot)`, so for `alpha_V_dot > 0` the classification
/// depends on the ratio only, and it is monotone in it (a larger force keeps the wall
/// compressed). The threshold is found by a fixed 64 bisections of [`restitution`] at unit
/// speed on `[0, 10^4]` N s/m: bounded work, no allocation. `None` if even `10^4` is elastic.
///
/// # Example
/// ```
/// use dfmav_model::{inelastic_threshold, Params};
/// let threshold = inelastic_threshold(&Params::<f64>::paper()).unwrap();
/// assert!((threshold - 2.2547).abs() < 1e-4);
/// ```
#[must_use]
pub fn inelastic_threshold<T: Real>(params: &Params<T>) -> Option<T> {
    let inelastic = |ratio: T| restitution(params, ratio, T::ONE).kind == ImpactKind::Inelastic;
    let (mut low, mut high) = (T::ZERO, T::lit(1e4));
    if !inelastic(high) {
        return None;
    }
    for _ in 0..64 {
        let middle = T::HALF * (low + high);
        if inelastic(middle) {
            high = middle;
        } else {
            low = middle;
        }
    }
    Some(high)
}

/// `min(nu(t))` over `t` in `[0, dT_i]` for the compliant impact model (12), m (see
/// [`restitution`]). `NaN` inputs give `NaN`.
#[must_use]
pub fn min_deformation<T: Real>(params: &Params<T>, lateral_force: T, approach_speed: T) -> T {
    let stiffness = params.impact_stiffness;
    let decay = T::HALF * params.impact_damping;
    let forcing = lateral_force / params.mass;
    let speed = approach_speed;
    if speed < T::ZERO {
        // Moving away from the wall at contact: nu is negative at once.
        return speed * params.impact_window;
    }
    let static_deflection = forcing / stiffness;
    let discriminant = stiffness - decay * decay;
    if discriminant <= T::ZERO {
        // Over- or critically damped: at most one extremum, a maximum when speed > 0; nu then
        // decays monotonically towards the static deflection. Without speed nu moves straight
        // to the static deflection.
        return static_deflection.min(T::ZERO);
    }
    let damped = discriminant.sqrt();
    // nu(t) = F/k_e + exp(-decay t) (a cos(w t) + b sin(w t)) with nu(0) = 0, nu'(0) = speed.
    let a = -static_deflection;
    let b = (speed + decay * a) / damped;
    // nu'(t) = exp(-decay t) (speed cos(w t) + q sin(w t)), q = -decay b - w a; zeros where
    // w t = phase + pi/2 + k pi with tan(phase) = q / speed.
    let q = -decay * b - damped * a;
    // First positive zero of speed cos(x) + q sin(x): x1 = atan2(speed, -q) in (0, pi].
    let first = speed.atan2(-q);
    let first = if first <= T::ZERO { T::PI } else { first };
    let second = (first + T::PI) / damped;
    let t = second.min(params.impact_window);
    let (sin, cos) = (damped * t).sin_cos();
    let nu = static_deflection + (-decay * t).exp() * (a * cos + b * sin);
    nu.min(T::ZERO)
}

/// The deformation `nu(t)` of the compliant impact model (12) `t` seconds after the contact, m:
/// `nu'' + k_d nu' + k_e nu = F_X / M`, `nu(0) = 0`, `nu'(0) = alpha_V_dot`, `F_X` frozen, in
/// closed form for under-, critically and over-damped parameters. [`restitution`] judges an
/// impact by the smallest of these over `[0, dT_i]` ([`min_deformation`]); this is the curve
/// itself, for figures and checks.
///
/// # Example
/// ```
/// use dfmav_model::{deformation, min_deformation, Params};
/// let params = Params::<f64>::paper();
/// assert_eq!(deformation(&params, 1.0, 1.0, 0.0), 0.0);
/// // The elastic first impact of the paper: nu dips below zero inside the window.
/// let lowest = (0..=1000)
///     .map(|i| deformation(&params, 1.0, 1.0, params.impact_window * f64::from(i) / 1000.0))
///     .fold(0.0_f64, f64::min);
/// assert!((lowest - min_deformation(&params, 1.0, 1.0)).abs() < 1e-6);
/// ```
#[must_use]
pub fn deformation<T: Real>(params: &Params<T>, lateral_force: T, approach_speed: T, t: T) -> T {
    let stiffness = params.impact_stiffness;
    let decay = T::HALF * params.impact_damping;
    let static_deflection = lateral_force / params.mass / stiffness;
    let speed = approach_speed;
    let a = -static_deflection;
    let discriminant = stiffness - decay * decay;
    if discriminant > T::ZERO {
        let damped = discriminant.sqrt();
        let b = (speed + decay * a) / damped;
        let (sin, cos) = (damped * t).sin_cos();
        static_deflection + (-decay * t).exp() * (a * cos + b * sin)
    } else if discriminant == T::ZERO {
        static_deflection + (a + (speed + decay * a) * t) * (-decay * t).exp()
    } else {
        let spread = (-discriminant).sqrt();
        let (fast, slow) = (-decay - spread, -decay + spread);
        // spread > 0 here, so the division is safe.
        let c_slow = (speed - fast * a) / (slow - fast);
        let c_fast = a - c_slow;
        static_deflection + c_slow * (slow * t).exp() + c_fast * (fast * t).exp()
    }
}

/// The rebound reset model (SPEC 5.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ReboundModel {
    /// The centre of mass bounces: `xdot+ = xdot- - (1 + c_R) alpha_V_dot-`, pitch rate kept.
    #[default]
    Translational,
    /// The paper's written map: `thetadot+ = c_E omega`,
    /// `xdot+ = l_V s thetadot+ - c_R alpha_V_dot-`.
    Paper,
}

/// Which formula a rebound reset finally used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ReboundMap {
    /// The translational map of SPEC 5.4.
    Translational,
    /// The paper's map of SPEC 5.4.
    Paper,
    /// A rigid-body impulse at `P_V1` with Newton's restitution law; used only when both maps
    /// above would raise the kinetic energy (it cannot).
    Impulse,
}

/// `omega = sqrt(xdot^2 / l_V^2 + J thetadot^2 / (M l_V^2))`, the pendulum rate the impact
/// resets use (SPEC 5.4), rad/s.
#[must_use]
pub fn pendulum_rate<T: Real>(params: &Params<T>, state: &State<T>) -> T {
    let l2 = params.arm_length * params.arm_length;
    (state.xdot * state.xdot / l2
        + params.inertia * state.thetadot * state.thetadot / (params.mass * l2))
        .sqrt()
}

/// The FF -> VI reset of an inelastic impact (SPEC 5.4): `thetadot+ = c_E omega`,
/// `xdot+ = l_V s thetadot+`, position and `zdot` unchanged.
///
/// If the pendulum's kinetic energy would exceed the energy before the impact (possible only for
/// `c_E` near 1 with a large `J / (M l_V^2)`), the pitch rate is scaled down to keep it equal:
/// an impact never creates energy.
#[must_use]
pub fn dock_reset<T: Real>(params: &Params<T>, state: &State<T>) -> State<T> {
    let arm = ArmAngle::at(params, state.theta);
    let mut thetadot = params.energy_loss * pendulum_rate(params, state);
    let lateral_before =
        params.mass * state.xdot * state.xdot + params.inertia * state.thetadot * state.thetadot;
    let reduced = params.mass * (params.arm_length * arm.sin).squared() + params.inertia;
    let lateral_after = reduced * thetadot * thetadot;
    if lateral_after > lateral_before && lateral_after > T::ZERO {
        thetadot *= (lateral_before / lateral_after).sqrt();
    }
    State {
        xdot: params.arm_length * arm.sin * thetadot,
        thetadot,
        ..*state
    }
}

/// The FF -> FF reset of an elastic impact (SPEC 5.4) with restitution `coefficient`.
///
/// Tries `model` first; if it would raise the kinetic energy, falls back to the paper's map,
/// then to a rigid-body impulse at `P_V1` (which never raises it). Every map leaves `P_V1`
/// moving away at `coefficient` times its approach speed.
#[must_use]
pub fn rebound_reset<T: Real>(
    params: &Params<T>,
    state: &State<T>,
    coefficient: T,
    model: ReboundModel,
) -> (State<T>, ReboundMap) {
    let before = state.kinetic_energy(params);
    let arm = ArmAngle::at(params, state.theta);
    let approach = state.contact_point_x_rate(params);
    let l_s = params.arm_length * arm.sin;
    let translational = State {
        xdot: state.xdot - (T::ONE + coefficient) * approach,
        ..*state
    };
    let paper = {
        let thetadot = params.energy_loss * pendulum_rate(params, state);
        State {
            xdot: l_s * thetadot - coefficient * approach,
            thetadot,
            ..*state
        }
    };
    let order = match model {
        ReboundModel::Translational => [
            (translational, ReboundMap::Translational),
            (paper, ReboundMap::Paper),
        ],
        ReboundModel::Paper => [(paper, ReboundMap::Paper), (paper, ReboundMap::Paper)],
    };
    for (candidate, map) in order {
        if candidate.kinetic_energy(params) <= before {
            return (candidate, map);
        }
    }
    // Impulse P along -x at P_V1: xdot -= P / M, thetadot += l s P / J, with
    // P = (1 + c_R) alpha_V_dot / (1/M + (l s)^2 / J); the energy drops by
    // (1 - c_R^2) / 2 * alpha_V_dot^2 / (1/M + (l s)^2 / J).
    let compliance = T::ONE / params.mass + l_s * l_s / params.inertia;
    let impulse = (T::ONE + coefficient) * approach / compliance;
    let impulse_state = State {
        xdot: state.xdot - impulse / params.mass,
        thetadot: state.thetadot + l_s * impulse / params.inertia,
        ..*state
    };
    (impulse_state, ReboundMap::Impulse)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_impacts_classify_as_reported() {
        let params = Params::<f64>::paper();
        assert_eq!(restitution(&params, 1.0, 1.0).kind, ImpactKind::Elastic);
        assert_eq!(restitution(&params, 0.57, 0.22).kind, ImpactKind::Inelastic);
        assert_eq!(restitution(&params, -0.1, 0.01).kind, ImpactKind::Elastic);
        assert_eq!(restitution(&params, 1.0, 1.0).coefficient, 0.5);
    }

    #[test]
    fn inelastic_threshold_matches_spec() {
        let params = Params::<f64>::paper();
        let threshold = inelastic_threshold(&params).unwrap();
        assert_eq!(
            restitution(&params, threshold, 1.0).kind,
            ImpactKind::Inelastic
        );
        assert_eq!(
            restitution(&params, threshold * (1.0 - 1e-9), 1.0).kind,
            ImpactKind::Elastic
        );
        let single = inelastic_threshold(&Params::<f32>::paper()).unwrap();
        assert!((f64::from(single) - threshold).abs() < 1e-4);
        assert!((threshold - 2.255).abs() < 5e-4, "{threshold}");
        // Scale invariance: the same ratio at another speed.
        assert_eq!(
            restitution(&params, 2.26 * 0.3, 0.3).kind,
            ImpactKind::Inelastic
        );
        assert_eq!(
            restitution(&params, 2.25 * 0.3, 0.3).kind,
            ImpactKind::Elastic
        );
    }

    #[test]
    fn closed_form_matches_a_dense_scan() {
        let params = Params::<f64>::paper();
        for (force, speed) in [
            (1.0, 1.0),
            (0.57, 0.22),
            (3.0, 0.5),
            (0.1, 2.0),
            (5.0, 0.01),
            (0.0, 0.3),
        ] {
            let closed = min_deformation(&params, force, speed);
            let (a, b) = (params.impact_stiffness, params.impact_damping);
            let f = force / params.mass;
            // Exact solution sampled densely.
            let sigma = 0.5 * b;
            let w = (a - sigma * sigma).sqrt();
            let amp_a = -f / a;
            let amp_b = (speed + sigma * amp_a) / w;
            let mut scanned = 0.0_f64;
            for i in 0..=200_000 {
                let t = params.impact_window * f64::from(i) / 200_000.0;
                let nu =
                    f / a + (-sigma * t).exp() * (amp_a * (w * t).cos() + amp_b * (w * t).sin());
                scanned = scanned.min(nu);
            }
            assert!(
                (closed - scanned).abs() < 1e-9,
                "({force}, {speed}): {closed} vs {scanned}"
            );
        }
    }

    #[test]
    fn deformation_solves_the_impact_model_in_every_damping_regime() {
        let paper = Params::<f64>::paper();
        let critical = Params {
            impact_damping: 80.0,
            ..paper
        };
        let over = Params {
            impact_damping: 200.0,
            ..paper
        };
        for params in [paper, critical, over] {
            let (force, speed) = (0.8, 0.4);
            let nu = |t: f64| deformation(&params, force, speed, t);
            assert_eq!(nu(0.0), 0.0);
            // Residual of nu'' + k_d nu' + k_e nu = F/M by central differences, and nu'(0).
            let h = 1e-5;
            assert!(((nu(h) - nu(0.0)) / h - speed).abs() < 1e-3);
            for k in 1..50 {
                let t = 0.005 * f64::from(k);
                let d1 = (nu(t + h) - nu(t - h)) / (2.0 * h);
                let d2 = (nu(t + h) - 2.0 * nu(t) + nu(t - h)) / (h * h);
                let residual = d2 + params.impact_damping * d1 + params.impact_stiffness * nu(t)
                    - force / params.mass;
                assert!(
                    residual.abs() < 1e-3,
                    "{}: t {t}: {residual}",
                    params.impact_damping
                );
            }
        }
    }

    #[test]
    fn translational_rebound_reverses_the_contact_point() {
        let params = Params::<f64>::paper();
        let state = State {
            x: 4.6,
            xdot: 1.0,
            z: 3.0,
            zdot: 0.0,
            theta: 0.05,
            thetadot: 0.1,
        };
        let (after, map) = rebound_reset(&params, &state, 0.5, ReboundModel::Translational);
        assert_eq!(map, ReboundMap::Translational);
        let before_rate = state.contact_point_x_rate(&params);
        let after_rate = after.contact_point_x_rate(&params);
        assert!((after_rate + 0.5 * before_rate).abs() < 1e-12);
        assert!(after.kinetic_energy(&params) <= state.kinetic_energy(&params));
    }
}
