//! Vertical interaction (mode VI): `P_V1` on the wall, free to slide along it and to pivot
//! (SPEC 4). The control-design model (7)/(9) and the plant in two fidelities.

use core::fmt;

use crate::{
    ArmAngle, Attitude, ContactState, Disturbance, Input, Mat2, Params, Pitch, Real, Vec2, Vehicle,
};

/// Which VI plant the simulator integrates (SPEC 4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Fidelity {
    /// What the paper simulated: the design model (J neglected) with the plant's viscous and
    /// smoothed Coulomb friction on `F_X`; contact is lost when `F_X < 0`.
    #[default]
    Paper,
    /// The constrained rigid body: inertia kept, ram drag through the constraint, the wall's
    /// normal force `N` as the constraint force, Coulomb friction on `N`; contact is lost when
    /// `N < 0`.
    Rigid,
}

/// Why the VI dynamics could not be evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ContactFault {
    /// `theta` left `(-gamma_M, gamma_F)`, where `G(theta)` is invertible (5) and the contact
    /// geometry makes sense (SPEC 5.5).
    GeometryLimit,
    /// Painleve's paradox in the rigid fidelity: the friction-normal-force coupling has no
    /// consistent solution (`1 + k <= 0` with `N_0 > 0`, SPEC 4). With `N_0 <= 0` the separating
    /// solution is taken instead (the contact is lost).
    Painleve,
    /// A state or input was not finite.
    NotFinite,
}

impl fmt::Display for ContactFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::GeometryLimit => {
                "pitch left (-gamma_M, gamma_F): the wall-contact geometry is singular"
            }
            Self::Painleve => {
                "Painleve paradox: friction and normal force have no consistent solution (1 + k <= 0, N_0 > 0)"
            }
            Self::NotFinite => "non-finite state or input in wall contact",
        })
    }
}

/// The generalised actuator-force matrix of (4): `(F_theta, F_beta) = G(theta) (u_M, u_M u_F)`.
#[inline]
#[must_use]
pub fn actuator_matrix<T: Real>(params: &Params<T>, theta: T) -> Mat2<T> {
    Attitude::new(params, theta).actuator_matrix()
}

/// The first row of `G(theta)` (4), `(l_V cos(gamma_M), -k_F d_V sin(gamma_F))`: the geometry's
/// constants, evaluated once for a parameter set instead of at every evaluation of `G`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorArms<T> {
    /// `l_V cos(gamma_M)`, m.
    pub thrust: T,
    /// `-k_F d_V sin(gamma_F)`, m/rad.
    pub flap: T,
}

impl<T: Real> ActuatorArms<T> {
    /// The constants of `params`.
    #[inline]
    #[must_use]
    pub fn new(params: &Params<T>) -> Self {
        Self {
            thrust: params.arm_length * params.arm_angle.cos(),
            flap: -params.flap_lift_gain * params.flap_arm_length * params.flap_arm_angle.sin(),
        }
    }

    /// `G(theta)` from these constants and `(sin, cos)` of the pitch: the same bits as
    /// [`actuator_matrix`].
    #[inline]
    #[must_use]
    pub fn matrix(&self, params: &Params<T>, pitch: Pitch<T>) -> Mat2<T> {
        Mat2::new(
            self.thrust,
            self.flap,
            pitch.cos,
            -params.flap_lift_gain * pitch.sin,
        )
    }
}

/// The pendulum inertia matrix `L(theta) = M [[l_V^2, l_V c], [l_V c, 1]]` of (8), plus
/// `extra_inertia` in its (1,1) entry (`0` for the design model, `J` for the rigid plant).
#[inline]
#[must_use]
pub fn inertia_matrix<T: Real>(params: &Params<T>, arm: ArmAngle<T>, extra_inertia: T) -> Mat2<T> {
    let m = params.mass;
    let l = params.arm_length;
    Mat2::new(
        m * l * l + extra_inertia,
        m * l * arm.cos,
        m * l * arm.cos,
        m,
    )
}

/// The drift terms `(l_theta, l_beta)` of the design model (9), with viscous friction `lambda`:
///
/// ```text
/// l_theta = c thetadot^2 / s - lambda betadot c / (M l_V s^2)
/// l_beta  = g - l_V thetadot^2 / s + lambda betadot / (M s^2)
/// ```
///
/// `None` when `s = sin(theta + gamma_M)` is not positive (outside the contact geometry).
#[must_use]
pub fn design_drift<T: Real>(
    params: &Params<T>,
    arm: ArmAngle<T>,
    thetadot: T,
    betadot: T,
    lambda: T,
) -> Option<Vec2<T>> {
    if arm.sin <= T::EPSILON {
        return None;
    }
    let inv_s = T::ONE / arm.sin;
    let friction = lambda * betadot / params.mass * inv_s * inv_s;
    let spin = thetadot * thetadot;
    Some(Vec2::new(
        arm.cos * spin * inv_s - friction * arm.cos / params.arm_length,
        params.gravity - params.arm_length * spin * inv_s + friction,
    ))
}

/// The virtual inputs `(F_1, F_2) = L^-1(theta) G(theta) (u_M, u_M u_F)` of (8).
#[must_use]
pub fn virtual_inputs<T: Real>(params: &Params<T>, theta: T, input: Input<T>) -> Option<Vec2<T>> {
    let arm = ArmAngle::at(params, theta);
    let forces =
        actuator_matrix(params, theta) * Vec2::new(input.thrust, input.thrust * input.flap);
    inertia_matrix(params, arm, T::ZERO).try_solve(forces)
}

/// `(u_M, u_M u_F) = G^-1(theta) L(theta) (F_1, F_2)` (10): thrust and thrust-times-flap that
/// produce given virtual inputs. `None` if `G` is singular.
#[must_use]
pub fn thrust_and_lift_from_virtual<T: Real>(
    params: &Params<T>,
    theta: T,
    virtual_input: Vec2<T>,
) -> Option<Vec2<T>> {
    Attitude::new(params, theta).thrust_and_lift_from_virtual(virtual_input)
}

/// The actuator inputs that produce given virtual inputs (10)
/// ([`Attitude::inputs_from_virtual`]). `None` if `G` is singular or the thrust would not be
/// positive (then `u_F` is undefined).
#[must_use]
pub fn inputs_from_virtual<T: Real>(
    params: &Params<T>,
    theta: T,
    virtual_input: Vec2<T>,
) -> Option<Input<T>> {
    Attitude::new(params, theta).inputs_from_virtual(virtual_input)
}

/// The accelerations `(thetaddot, betaddot)` of the design model (7)/(9) with viscous friction
/// `lambda`, solved from the Lagrangian form
/// `L(theta) (thetaddot, betaddot) = G(theta) u - (0, lambda betadot) - (M g l_V c, M (g - l_V s thetadot^2))`
/// rather than through `(l_theta, l_beta)`, so that it checks [`design_drift`] independently.
/// `None` outside the contact geometry.
#[must_use]
pub fn contact_design<T: Real>(
    params: &Params<T>,
    state: &ContactState<T>,
    input: Input<T>,
    lambda: T,
) -> Option<Vec2<T>> {
    if !state.geometry_valid(params) {
        return None;
    }
    let arm = ArmAngle::at(params, state.theta);
    let m = params.mass;
    let l = params.arm_length;
    let actuators =
        actuator_matrix(params, state.theta) * Vec2::new(input.thrust, input.thrust * input.flap);
    let forces = Vec2::new(
        actuators.x - m * params.gravity * l * arm.cos,
        actuators.y - lambda * state.betadot - m * params.gravity
            + m * l * arm.sin * state.thetadot * state.thetadot,
    );
    inertia_matrix(params, arm, T::ZERO).try_solve(forces)
}

/// The smoothed Coulomb friction direction `sgn(betadot) (1 - exp(-betadot^2 / a^2))`.
#[inline]
#[must_use]
pub fn coulomb_direction<T: Real>(params: &Params<T>, betadot: T) -> T {
    let ratio = betadot / params.coulomb_speed;
    betadot.sign() * (T::ONE - (-ratio * ratio).exp())
}

/// One evaluation of the VI plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactFlow<T> {
    /// Time derivative of the VI state.
    pub rate: ContactState<T>,
    /// `F_X` of (11), N.
    pub lateral_force: T,
    /// The wall's normal force on the vehicle, N: `F_X + d_x` in the paper fidelity, the
    /// constraint force `N` in the rigid fidelity. Negative means the contact is being lost.
    pub normal_force: T,
    /// The Coulomb friction force along the wall, N (opposes `betadot`).
    pub coulomb_force: T,
}

/// The VI plant (SPEC 4) in the chosen fidelity, with the plant's friction and the disturbance
/// forces (applied at the centre of mass, entering as generalised forces).
///
/// # Errors
/// [`ContactFault::GeometryLimit`] outside `(-gamma_M, gamma_F)`, [`ContactFault::Painleve`]
/// when the rigid fidelity's friction coupling has no consistent solution (`1 + k <= 0` with
/// `N_0 > 0`; with `N_0 <= 0` the separating solution is returned, `normal_force = N_0`), and
/// [`ContactFault::NotFinite`] for non-finite data.
pub fn contact_plant<T: Real>(
    params: &Params<T>,
    fidelity: Fidelity,
    state: &ContactState<T>,
    input: Input<T>,
    disturbance: Disturbance<T>,
) -> Result<ContactFlow<T>, ContactFault> {
    ContactPlant::new(params, fidelity).flow(state, input, disturbance)
}

/// The VI plant of [`contact_plant`] for one parameter set and fidelity, with the geometry's
/// constants ([`ActuatorArms`]) evaluated once: an integrator builds one per step and evaluates
/// all its stages with it. Same results as [`contact_plant`], bit for bit.
#[derive(Clone, Copy, Debug)]
pub struct ContactPlant<'a, T> {
    vehicle: Vehicle<'a, T>,
    fidelity: Fidelity,
}

impl<'a, T: Real> ContactPlant<'a, T> {
    /// The plant of `params` in `fidelity`.
    #[must_use]
    pub fn new(params: &'a Params<T>, fidelity: Fidelity) -> Self {
        Self::of(Vehicle::new(params), fidelity)
    }

    /// The plant of a vehicle a caller keeps, in `fidelity`.
    #[must_use]
    pub fn of(vehicle: Vehicle<'a, T>, fidelity: Fidelity) -> Self {
        Self { vehicle, fidelity }
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &'a Params<T> {
        self.vehicle.params()
    }

    /// One evaluation, as [`contact_plant`].
    ///
    /// # Errors
    /// As [`contact_plant`].
    #[inline]
    pub fn flow(
        &self,
        state: &ContactState<T>,
        input: Input<T>,
        disturbance: Disturbance<T>,
    ) -> Result<ContactFlow<T>, ContactFault> {
        let attitude = self
            .vehicle
            .at(state.theta)
            .with_pitch(Pitch::at(state.theta))
            .with_arm(ArmAngle::at(self.vehicle.params(), state.theta));
        self.flow_in(&attitude, state, input, disturbance)
    }

    /// [`flow`](Self::flow) in a context a caller already holds for `state.theta` (a cache of
    /// its pitch's trigonometry).
    ///
    /// # Errors
    /// As [`contact_plant`].
    #[inline]
    pub fn flow_in(
        &self,
        attitude: &Attitude<'_, T>,
        state: &ContactState<T>,
        input: Input<T>,
        disturbance: Disturbance<T>,
    ) -> Result<ContactFlow<T>, ContactFault> {
        contact_flow(self.fidelity, attitude, state, input, disturbance)
    }
}

#[inline(always)]
fn contact_flow<T: Real>(
    fidelity: Fidelity,
    attitude: &Attitude<'_, T>,
    state: &ContactState<T>,
    input: Input<T>,
    disturbance: Disturbance<T>,
) -> Result<ContactFlow<T>, ContactFault> {
    let params = attitude.params();
    if !state.is_finite() || !input.thrust.is_finite() || !input.flap.is_finite() {
        return Err(ContactFault::NotFinite);
    }
    if !state.geometry_valid(params) {
        return Err(ContactFault::GeometryLimit);
    }
    let m = params.mass;
    let l = params.arm_length;
    let arm = attitude.arm();
    let lateral = attitude.lateral_force(input);
    let actuators = attitude.actuator_matrix() * Vec2::new(input.thrust, input.thrust * input.flap);
    // Generalised forces of the disturbance at the centre of mass: dx/dtheta = l s,
    // dz/dtheta = l c, dz/dbeta = 1.
    let wind = Vec2::new(
        l * (arm.sin * disturbance.x + arm.cos * disturbance.z),
        disturbance.z,
    );
    let spin = state.thetadot * state.thetadot;
    let gravity_and_centripetal = Vec2::new(
        -m * params.gravity * l * arm.cos,
        -m * params.gravity + m * l * arm.sin * spin,
    );
    let viscous = params.wall_friction * state.betadot;
    let direction = coulomb_direction(params, state.betadot);
    let (accel, normal, coulomb) = match fidelity {
        Fidelity::Paper => {
            let normal = lateral + disturbance.x;
            let coulomb = params.coulomb_friction * normal.max(T::ZERO) * direction;
            let forces = Vec2::new(
                actuators.x + wind.x + gravity_and_centripetal.x,
                actuators.y + wind.y + gravity_and_centripetal.y - viscous - coulomb,
            );
            let accel = inertia_matrix(params, arm, T::ZERO)
                .try_solve(forces)
                .ok_or(ContactFault::GeometryLimit)?;
            (accel, normal, coulomb)
        }
        Fidelity::Rigid => {
            let xdot = l * arm.sin * state.thetadot;
            let ram = params.ram_drag * xdot;
            let forces = Vec2::new(
                actuators.x + wind.x + gravity_and_centripetal.x - ram * l * arm.sin,
                actuators.y + wind.y + gravity_and_centripetal.y - viscous,
            );
            let inertia = inertia_matrix(params, arm, params.inertia);
            let free = inertia
                .try_solve(forces)
                .ok_or(ContactFault::GeometryLimit)?;
            // N = F_X + d_x - lambda_x xdot - M xddot, xddot = l (c thetadot^2 + s thetaddot).
            let normal_free =
                lateral + disturbance.x - ram - m * l * (arm.cos * spin + arm.sin * free.x);
            let reduced = m * l * l * arm.sin * arm.sin + params.inertia;
            let coupling =
                params.coulomb_friction * direction * m * l * l * arm.sin * arm.cos / reduced;
            let denominator = T::ONE + coupling;
            let normal = if denominator > T::ZERO {
                normal_free / denominator
            } else if normal_free <= T::ZERO {
                // Painleve's case with a separating solution (SPEC 4): N = 0 and no friction is
                // consistent, the wall would have to pull (N_0 <= 0), so the contact is lost.
                // `N_0` is reported so that the release guard (`N < 0`) fires.
                normal_free
            } else {
                // N_0 > 0 and 1 + k <= 0: no consistent solution at all.
                return Err(ContactFault::Painleve);
            };
            let coulomb = params.coulomb_friction * normal.max(T::ZERO) * direction;
            // Friction (0, -F_C) through L^-1: thetaddot gains l c F_C / reduced.
            let accel = inertia
                .try_solve(Vec2::new(forces.x, forces.y - coulomb))
                .ok_or(ContactFault::GeometryLimit)?;
            (accel, normal, coulomb)
        }
    };
    let rate = ContactState {
        theta: state.thetadot,
        thetadot: accel.x,
        beta: state.betadot,
        betadot: accel.y,
    };
    if !rate.is_finite() {
        return Err(ContactFault::NotFinite);
    }
    Ok(ContactFlow {
        rate,
        lateral_force: lateral,
        normal_force: normal,
        coulomb_force: coulomb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actuator_matrix_is_invertible_exactly_inside_the_geometry() {
        let params = Params::<f64>::paper();
        let limit = core::f64::consts::FRAC_PI_4;
        for i in 1..200 {
            let theta = -limit + 2.0 * limit * f64::from(i) / 200.0;
            let det = actuator_matrix(&params, theta).determinant();
            assert!(det.abs() > 1e-6, "theta {theta}: det {det}");
        }
        // det G = -k_F l_V cos(gamma_M) sin(theta) + k_F d_V sin(gamma_F) cos(theta): zero at
        // theta = gamma_F (equal arms), and of one sign on (-gamma_M, gamma_F).
        let at_limit = actuator_matrix(&params, limit).determinant();
        assert!(at_limit.abs() < 1e-12);
        let inside = actuator_matrix(&params, 0.0).determinant();
        let beyond = actuator_matrix(&params, limit + 0.1).determinant();
        assert!(
            inside * beyond < 0.0,
            "the determinant changes sign at gamma_F"
        );
    }

    #[test]
    fn design_drift_matches_the_inertia_matrix_form() {
        // L (l_theta, l_beta) = (0, lambda betadot) + (M g l c, M (g - l s thetadot^2)).
        let params = Params::<f64>::paper();
        let arm = ArmAngle::at(&params, 0.1);
        let (thetadot, betadot, lambda) = (0.7, -0.3, 7.0);
        let drift = design_drift(&params, arm, thetadot, betadot, lambda).unwrap();
        let lhs = inertia_matrix(&params, arm, 0.0) * drift;
        let m = params.mass;
        let l = params.arm_length;
        let rhs = Vec2::new(
            m * params.gravity * l * arm.cos,
            lambda * betadot + m * (params.gravity - l * arm.sin * thetadot * thetadot),
        );
        assert!((lhs.x - rhs.x).abs() < 1e-12 && (lhs.y - rhs.y).abs() < 1e-12);
    }

    #[test]
    fn paper_and_rigid_agree_for_a_massless_static_vehicle() {
        let mut params = Params::<f64>::paper();
        params.inertia = 0.0;
        params.ram_drag = 0.0;
        let state = ContactState {
            theta: 0.08,
            thetadot: 0.0,
            beta: 2.6,
            betadot: 0.0,
        };
        // The static input: zero accelerations, so N must equal F_X exactly.
        let arm = ArmAngle::at(&params, state.theta);
        let hold =
            inputs_from_virtual(&params, state.theta, Vec2::new(0.0, params.gravity)).unwrap();
        let paper = contact_plant(
            &params,
            Fidelity::Paper,
            &state,
            hold,
            Disturbance::default(),
        )
        .unwrap();
        let rigid = contact_plant(
            &params,
            Fidelity::Rigid,
            &state,
            hold,
            Disturbance::default(),
        )
        .unwrap();
        assert!(paper.rate.thetadot.abs() < 1e-12 && paper.rate.betadot.abs() < 1e-12);
        assert!(rigid.rate.thetadot.abs() < 1e-12 && rigid.rate.betadot.abs() < 1e-12);
        assert!(paper.normal_force > 0.0);
        assert!((paper.normal_force - rigid.normal_force).abs() < 1e-12);
        // Other inputs accelerate the vehicle: the accelerations still agree, and the normal
        // forces differ exactly by the inertial reaction M l s thetaddot.
        for input in [
            Input {
                thrust: 14.8,
                flap: 0.02,
            },
            Input {
                thrust: 16.0,
                flap: -0.1,
            },
            Input {
                thrust: 10.0,
                flap: 0.3,
            },
        ] {
            let paper = contact_plant(
                &params,
                Fidelity::Paper,
                &state,
                input,
                Disturbance::default(),
            )
            .unwrap();
            let rigid = contact_plant(
                &params,
                Fidelity::Rigid,
                &state,
                input,
                Disturbance::default(),
            )
            .unwrap();
            let d = (paper.rate.thetadot - rigid.rate.thetadot).abs()
                + (paper.rate.betadot - rigid.rate.betadot).abs();
            assert!(d < 1e-12, "accelerations differ by {d}");
            let inertial = params.mass * params.arm_length * arm.sin * rigid.rate.thetadot;
            assert!(
                (paper.normal_force - inertial - rigid.normal_force).abs() < 1e-12,
                "paper {} rigid {} inertial {}",
                paper.normal_force,
                rigid.normal_force,
                inertial
            );
        }
    }

    /// Sliding down (betadot < 0) at low pitch with a large friction coefficient:
    /// `k = mu sg c / s < -1` (J = 0), Painleve's case.
    fn painleve_case() -> (Params<f64>, ContactState<f64>, Input<f64>) {
        let mut params = Params::<f64>::paper();
        params.inertia = 0.0;
        params.coulomb_friction = 5.0;
        let state = ContactState {
            theta: -0.5,
            thetadot: 0.0,
            beta: 2.0,
            betadot: -1.0,
        };
        let input = Input {
            thrust: 14.7,
            flap: 0.0,
        };
        (params, state, input)
    }

    #[test]
    fn painleve_without_a_consistent_solution_is_reported_not_guessed() {
        // Flap neutral: N_0 > 0 (about 24 N), no consistent solution.
        let (params, state, input) = painleve_case();
        assert_eq!(
            contact_plant(
                &params,
                Fidelity::Rigid,
                &state,
                input,
                Disturbance::default()
            ),
            Err(ContactFault::Painleve)
        );
    }

    #[test]
    fn painleve_with_a_separating_solution_loses_the_contact() {
        // The flap rotating the vehicle off the wall (as the undocking does) makes N_0 <= 0:
        // N = 0 without friction is consistent; the plant reports N_0 < 0, so the release guard
        // fires.
        let (params, state, input) = painleve_case();
        let input = Input {
            flap: -0.5,
            ..input
        };
        let pull = Disturbance::default();
        let flow = contact_plant(&params, Fidelity::Rigid, &state, input, pull).unwrap();
        assert!(flow.normal_force < 0.0, "{flow:?}");
        assert_eq!(flow.coulomb_force, 0.0);
        // No friction: the same accelerations as without Coulomb friction at all.
        let mut frictionless = params;
        frictionless.coulomb_friction = 0.0;
        let free = contact_plant(&frictionless, Fidelity::Rigid, &state, input, pull).unwrap();
        assert_eq!(flow.rate, free.rate);
        assert_eq!(flow.normal_force, free.normal_force);
    }

    #[test]
    fn geometry_limit_is_reported() {
        let params = Params::<f64>::paper();
        let state = ContactState {
            theta: -0.8,
            ..ContactState::default()
        };
        let input = Input {
            thrust: 14.7,
            flap: 0.0,
        };
        assert_eq!(
            contact_plant(
                &params,
                Fidelity::Paper,
                &state,
                input,
                Disturbance::default()
            ),
            Err(ContactFault::GeometryLimit)
        );
    }
}
