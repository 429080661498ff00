//! Property tests of the model: inversion consistency (exact derivatives by dual numbers),
//! energy at resets, the VI <-> FF maps, and f32/f64 agreement.

use core::fmt;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use dfmav_model::{
    ContactShape, ContactState, Disturbance, Fidelity, Input, Params, Real, ReboundModel, State,
    TimeLawSample, Vehicle, contact_design, contact_plant, contact_reference, dock_reset,
    free_flight_design, free_flight_plant, free_flight_reference, min_deformation, rebound_reset,
};
use proptest::prelude::*;

/// A dual number `v + d eps`, `eps^2 = 0`: evaluating a function at `t + eps` gives its value and
/// its exact derivative, so the inversion can be checked against the true time derivative of
/// `xi*(q(t))` rather than a finite difference.
#[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
struct Dual {
    v: f64,
    d: f64,
}

impl Dual {
    const fn new(v: f64, d: f64) -> Self {
        Self { v, d }
    }
}

impl fmt::Display for Dual {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}+{}e", self.v, self.d)
    }
}

impl Add for Dual {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.v + o.v, self.d + o.d)
    }
}
impl Sub for Dual {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.v - o.v, self.d - o.d)
    }
}
impl Mul for Dual {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self::new(self.v * o.v, self.d * o.v + self.v * o.d)
    }
}
impl Div for Dual {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        Self::new(self.v / o.v, (self.d * o.v - self.v * o.d) / (o.v * o.v))
    }
}
impl Neg for Dual {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.v, -self.d)
    }
}
impl AddAssign for Dual {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl SubAssign for Dual {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl MulAssign for Dual {
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}
impl DivAssign for Dual {
    fn div_assign(&mut self, o: Self) {
        *self = *self / o;
    }
}

impl Real for Dual {
    const ZERO: Self = Self::new(0.0, 0.0);
    const ONE: Self = Self::new(1.0, 0.0);
    const TWO: Self = Self::new(2.0, 0.0);
    const HALF: Self = Self::new(0.5, 0.0);
    const PI: Self = Self::new(core::f64::consts::PI, 0.0);
    const EPSILON: Self = Self::new(f64::EPSILON, 0.0);
    const MAX: Self = Self::new(f64::MAX, 0.0);
    fn lit(value: f64) -> Self {
        Self::new(value, 0.0)
    }
    fn to_f64(self) -> f64 {
        self.v
    }
    fn from_nanos(nanos: i64) -> Self {
        Self::new(f64::from_nanos(nanos), 0.0)
    }
    fn sin(self) -> Self {
        Self::new(self.v.sin(), self.d * self.v.cos())
    }
    fn cos(self) -> Self {
        Self::new(self.v.cos(), -self.d * self.v.sin())
    }
    fn tan(self) -> Self {
        let c = self.v.cos();
        Self::new(self.v.tan(), self.d / (c * c))
    }
    fn atan2(self, x: Self) -> Self {
        let r2 = x.v * x.v + self.v * self.v;
        Self::new(self.v.atan2(x.v), (x.v * self.d - self.v * x.d) / r2)
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        Self::new(s, self.d / (2.0 * s))
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        Self::new(e, self.d * e)
    }
    fn ln(self) -> Self {
        Self::new(self.v.ln(), self.d / self.v)
    }
    fn abs(self) -> Self {
        if self.v < 0.0 { -self } else { self }
    }
    fn is_finite(self) -> bool {
        self.v.is_finite() && self.d.is_finite()
    }
}

/// The sample at time `t` of the quintic `sum c_k t^k / k!`, as duals in `t`.
fn quintic(coefficients: [f64; 6], t: f64) -> TimeLawSample<Dual> {
    let t = Dual::new(t, 1.0);
    let eval = |skip: usize| {
        // d^skip/dt^skip of the polynomial, Horner on the remaining coefficients.
        let mut acc = Dual::ZERO;
        let mut factorial = 1.0;
        let count = 6 - skip;
        let mut terms = [Dual::ZERO; 6];
        for k in 0..count {
            if k > 0 {
                factorial *= k as f64;
            }
            terms[k] = Dual::lit(coefficients[k + skip] / factorial);
        }
        for k in (0..count).rev() {
            acc = acc * t + terms[k];
        }
        acc
    };
    TimeLawSample {
        value: eval(0),
        rate: eval(1),
        accel: eval(2),
        jerk: eval(3),
        snap: eval(4),
    }
}

fn params_dual() -> Params<Dual> {
    Params::<f64>::paper().map(Dual::lit)
}

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * (1.0 + b.abs())
}

/// Time-law coefficients inside the paper's bounds (section 4.2: |rho| <= 20 m,
/// |rho'| <= 5 m/s, |rho''| <= 5 m/s^2), with bounded jerk, snap and its derivative.
fn ff_law() -> impl Strategy<Value = [f64; 6]> {
    (
        -20.0..20.0f64,
        -5.0..5.0f64,
        -5.0..5.0f64,
        -3.0..3.0f64,
        -3.0..3.0f64,
        -3.0..3.0f64,
    )
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
}

/// Height laws: near 3 m with small derivatives.
fn z_law() -> impl Strategy<Value = [f64; 6]> {
    (
        0.5..6.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
    )
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// (a) FF: the design model (2) at (xi*, u*) reproduces d/dt xi* to 1e-9.
    #[test]
    fn free_flight_inversion_is_consistent(x in ff_law(), z in z_law(), t in 0.0..0.5f64) {
        let params = params_dual();
        let reference = free_flight_reference(&params, &quintic(x, t), &quintic(z, t)).unwrap();
        let real = Params::<f64>::paper();
        let state = State {
            x: reference.state.x.v,
            xdot: reference.state.xdot.v,
            z: reference.state.z.v,
            zdot: reference.state.zdot.v,
            theta: reference.state.theta.v,
            thetadot: reference.state.thetadot.v,
        };
        let input = Input { thrust: reference.input.thrust.v, flap: reference.input.flap.v };
        let rate = free_flight_design(&real, &state, input);
        let s = reference.state;
        let expected = [s.x.d, s.xdot.d, s.z.d, s.zdot.d, s.theta.d, s.thetadot.d];
        let got = [rate.x, rate.xdot, rate.z, rate.zdot, rate.theta, rate.thetadot];
        for (g, e) in got.iter().zip(expected) {
            prop_assert!(close(*g, e, 1e-9), "design {g} vs d/dt {e}");
        }
        prop_assert!(close(reference.pitch_accel.v, s.thetadot.d, 1e-9));
    }

    /// (a) VI slide: the design model (9) at (xi*, u*) reproduces d/dt xi*.
    #[test]
    fn slide_inversion_is_consistent(
        beta in ff_law(),
        pitch in -0.5..0.6f64,
        t in 0.0..0.5f64,
    ) {
        let mut law = beta;
        // Paper section 4.2 bounds for the slide: |rho'| <= 2 m/s, |rho''| <= 1 m/s^2.
        law[1] = law[1].clamp(-2.0, 2.0);
        law[2] = law[2].clamp(-1.0, 1.0);
        let params = params_dual();
        let shape = ContactShape::Slide { pitch: Dual::lit(pitch) };
        let Some(reference) = contact_reference(&Vehicle::new(&params), shape, &quintic(law, t)) else {
            // A slide that would need negative thrust has no reference; nothing to check.
            return Ok(());
        };
        check_contact(&reference)?;
    }

    /// (a) VI rotate: the design model (9) at (xi*, u*) reproduces d/dt xi*.
    #[test]
    fn rotate_inversion_is_consistent(
        pitch in -0.6..0.6f64,
        rate in -3.0..3.0f64,
        accel in -12.0..12.0f64,
        height in 0.5..5.0f64,
        t in 0.0..0.05f64,
    ) {
        let params = params_dual();
        let shape = ContactShape::Rotate { height: Dual::lit(height) };
        let law = quintic([pitch, rate, accel, 0.0, 0.0, 0.0], t);
        let Some(reference) = contact_reference(&Vehicle::new(&params), shape, &law) else {
            return Ok(());
        };
        check_contact(&reference)?;
    }

    /// (b) No reset increases the kinetic energy.
    #[test]
    fn resets_never_create_energy(
        xdot in 0.0..3.0f64,
        zdot in -1.0..1.0f64,
        theta in -0.7..0.7f64,
        thetadot in -3.0..3.0f64,
        coefficient in 0.0..=1.0f64,
    ) {
        let params = Params::<f64>::paper();
        let state = State { x: 4.6, xdot, z: 3.0, zdot, theta, thetadot };
        prop_assume!(state.contact_point_x_rate(&params) > 0.0);
        let before = state.kinetic_energy(&params);
        let docked = dock_reset(&params, &state);
        prop_assert!(docked.kinetic_energy(&params) <= before * (1.0 + 1e-12));
        for model in [ReboundModel::Translational, ReboundModel::Paper] {
            let (after, _) = rebound_reset(&params, &state, coefficient, model);
            prop_assert!(after.kinetic_energy(&params) <= before * (1.0 + 1e-12));
            let rate = after.contact_point_x_rate(&params);
            prop_assert!(
                (rate + coefficient * state.contact_point_x_rate(&params)).abs() < 1e-9,
                "P_V1 must leave at c_R times its approach speed"
            );
        }
    }

    /// (c) The VI <-> FF maps are inverse to each other.
    #[test]
    fn contact_maps_are_inverse(
        theta in -0.78..0.78f64,
        thetadot in -5.0..5.0f64,
        beta in -10.0..10.0f64,
        betadot in -3.0..3.0f64,
        wall in -10.0..10.0f64,
    ) {
        let params = Params::<f64>::paper();
        let contact = ContactState { theta, thetadot, beta, betadot };
        let free = contact.to_free_flight(&params, wall);
        let back = free.to_contact(&params);
        for (a, b) in [(back.theta, theta), (back.thetadot, thetadot), (back.beta, beta), (back.betadot, betadot)] {
            prop_assert!((a - b).abs() < 1e-12);
        }
        prop_assert!((free.contact_point_x(&params) - wall).abs() < 1e-12);
        let again = back.to_free_flight(&params, wall);
        for (a, b) in [(again.x, free.x), (again.xdot, free.xdot), (again.z, free.z), (again.zdot, free.zdot)] {
            prop_assert!((a - b).abs() < 1e-12);
        }
    }

    /// (d) f32 and f64 agree to 1e-4 (relative, with a floor of 1 for values near zero).
    #[test]
    fn single_and_double_precision_agree(
        x in ff_law(),
        theta in -0.6..0.6f64,
        thetadot in -2.0..2.0f64,
        betadot in -0.5..0.5f64,
        thrust in 5.0..25.0f64,
        flap in -0.5..0.5f64,
        force in -2.0..5.0f64,
        speed in 0.0..2.0f64,
    ) {
        let p64 = Params::<f64>::paper();
        let p32 = Params::<f32>::paper();
        let law64 = TimeLawSample { value: x[0], rate: x[1], accel: x[2], jerk: x[3], snap: x[4] };
        let law32 = TimeLawSample {
            value: x[0] as f32, rate: x[1] as f32, accel: x[2] as f32, jerk: x[3] as f32, snap: x[4] as f32,
        };
        let r64 = free_flight_reference(&p64, &law64, &TimeLawSample::constant(3.0)).unwrap();
        let r32 = free_flight_reference(&p32, &law32, &TimeLawSample::constant(3.0)).unwrap();
        let pairs = [
            (r32.state.theta, r64.state.theta),
            (r32.state.thetadot, r64.state.thetadot),
            (r32.pitch_accel, r64.pitch_accel),
            (r32.input.thrust, r64.input.thrust),
            (r32.input.flap, r64.input.flap),
        ];
        for (a, b) in pairs {
            prop_assert!(close(f64::from(a), b, 1e-4), "{a} vs {b}");
        }

        let state64 = State { x: 1.0, xdot: 0.5, z: 3.0, zdot: 0.1, theta, thetadot };
        let state32 = State { x: 1.0f32, xdot: 0.5, z: 3.0, zdot: 0.1, theta: theta as f32, thetadot: thetadot as f32 };
        let in64 = Input { thrust, flap };
        let in32 = Input { thrust: thrust as f32, flap: flap as f32 };
        let d64 = free_flight_plant(&p64, &state64, in64, Disturbance::default());
        let d32 = free_flight_plant(&p32, &state32, in32, Disturbance::default());
        for (a, b) in [(d32.xdot, d64.xdot), (d32.zdot, d64.zdot), (d32.thetadot, d64.thetadot)] {
            prop_assert!(close(f64::from(a), b, 1e-4), "{a} vs {b}");
        }

        let c64 = ContactState { theta, thetadot, beta: 2.0, betadot };
        let c32 = ContactState { theta: theta as f32, thetadot: thetadot as f32, beta: 2.0, betadot: betadot as f32 };
        for fidelity in [Fidelity::Paper, Fidelity::Rigid] {
            let f64_flow = contact_plant(&p64, fidelity, &c64, in64, Disturbance::default());
            let f32_flow = contact_plant(&p32, fidelity, &c32, in32, Disturbance::default());
            // Near Painleve's paradox (1 + k -> 0) the rigid plant's 1 / (1 + k) amplifies any
            // rounding without bound; compare where the forces are physical.
            let physical = |flow: &dfmav_model::ContactFlow<f64>| {
                flow.normal_force.abs() < 1e3 && flow.rate.thetadot.abs() < 1e3
            };
            if let (Ok(a), Ok(b)) = (f32_flow, f64_flow.ok().filter(physical).ok_or(())) {
                for (x, y) in [(a.rate.thetadot, b.rate.thetadot), (a.rate.betadot, b.rate.betadot), (a.normal_force, b.normal_force)] {
                    prop_assert!(close(f64::from(x), y, 1e-4), "{fidelity:?}: {x} vs {y}");
                }
            }
        }

        let m64 = min_deformation(&p64, force, speed);
        let m32 = min_deformation(&p32, force as f32, speed as f32);
        // Deformations are millimetres: compare on the metre scale with a 1e-4 m floor... of
        // the impact's own scale, speed * window.
        let scale = speed * p64.impact_window + force.abs() / p64.impact_stiffness;
        prop_assert!((f64::from(m32) - m64).abs() <= 1e-4 * scale.max(1e-6), "{m32} vs {m64}");
    }
}

fn check_contact(reference: &dfmav_model::ContactReference<Dual>) -> Result<(), TestCaseError> {
    let real = Params::<f64>::paper();
    let s = reference.state;
    let state = ContactState {
        theta: s.theta.v,
        thetadot: s.thetadot.v,
        beta: s.beta.v,
        betadot: s.betadot.v,
    };
    let input = Input {
        thrust: reference.input.thrust.v,
        flap: reference.input.flap.v,
    };
    let accel = contact_design(&real, &state, input, real.wall_friction).unwrap();
    prop_assert!(close(s.theta.d, s.thetadot.v, 1e-9));
    prop_assert!(close(s.beta.d, s.betadot.v, 1e-9));
    prop_assert!(
        close(accel.x, s.thetadot.d, 1e-9),
        "thetaddot {} vs {}",
        accel.x,
        s.thetadot.d
    );
    prop_assert!(
        close(accel.y, s.betadot.d, 1e-9),
        "betaddot {} vs {}",
        accel.y,
        s.betadot.d
    );
    Ok(())
}
