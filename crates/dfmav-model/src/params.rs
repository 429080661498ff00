//! Vehicle, wall and impact parameters (SPEC 2) and their validation.

use core::fmt;

use crate::Real;

/// Every physical parameter of the vehicle, the wall and the impact law: one set of values.
///
/// A run holds two sets (SPEC 13): the **true** one, which only the plant uses, and the
/// **nominal** one, which only the controller uses (its configuration, its designs, the link's
/// handshake). Each nominal value defaults to the true one. What the controller is told it does
/// not know exactly, it is given as [`Intervals`](crate::Intervals) around its nominal values.
///
/// Defaults ([`Params::paper`], also [`Default`]) are the true values of the paper's section 4,
/// and [`Params::paper_nominal`] the paper controller's; the two derived values
/// ([`flap_torque_gain`](Params::flap_torque_gain) and [`impact_window`](Params::impact_window))
/// follow from the others as SPEC 2 and 5.3 explain, and [`with_derived`](Params::with_derived)
/// recomputes them after a change.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Params<T> {
    /// `M`, vehicle mass, kg, > 0. Paper section 4: 1.5.
    pub mass: T,
    /// `g`, gravitational acceleration, m/s^2, > 0. Paper section 4: 9.81.
    pub gravity: T,
    /// `J`, pitch moment of inertia about the centre of mass, kg m^2, > 0. Paper section 4: 0.015.
    pub inertia: T,
    /// `l_V`, distance from the centre of mass to the contact point `P_V1`, m, > 0. Paper: 0.5.
    pub arm_length: T,
    /// `d_V`, distance from `P_V1` to the flap's centre of pressure, m, > 0. Paper: 0.5.
    pub flap_arm_length: T,
    /// `gamma_M`, angle of the arm `l_V` from the body x axis, rad, in `(0, pi/2)`. Paper: pi/4.
    pub arm_angle: T,
    /// `gamma_F`, angle of the arm `d_V` from the body x axis, rad, in `(0, pi/2)`. Paper: pi/4.
    pub flap_arm_angle: T,
    /// `k_F`, flap lift per unit thrust and flap angle, 1/rad, > 0. Paper section 4: 1.
    pub flap_lift_gain: T,
    /// `k_tau`, flap torque per unit thrust and flap angle, m/rad, > 0.
    ///
    /// Not given by the paper; derived from the flap geometry (SPEC 2):
    /// `k_F (l_V sin gamma_M + d_V sin gamma_F)` = 0.70711 for the defaults.
    pub flap_torque_gain: T,
    /// `lambda_x`, ram-drag coefficient, N s/m, >= 0. Paper section 4: 1 (the plant's), 0.5
    /// (`lambda_x0`, the controller's).
    pub ram_drag: T,
    /// `lambda_V`, viscous friction of the wall, N s/m, >= 0. Paper section 4: 7 (`lambda_V` and
    /// `lambda_V0` alike).
    pub wall_friction: T,
    /// `mu_c`, Coulomb friction coefficient of the wall, >= 0 (the controller's laws do not use
    /// it). Paper section 4: 0.65.
    pub coulomb_friction: T,
    /// `a`, speed scale of the smoothed Coulomb friction, m/s, > 0. Paper section 4: 0.1.
    pub coulomb_speed: T,
    /// `u_M` lower limit, thrust, N, > 0. Paper section 4: 1.
    pub thrust_min: T,
    /// `u_M` upper limit, thrust, N, > `thrust_min` and > `M g`. Paper section 4: `2 M g` = 29.43
    /// (scenario files derive it from `mass` and `gravity` unless they set it).
    pub thrust_max: T,
    /// `u_F` limit: the flap angle ranges in `[-flap_max, flap_max]`, rad, > 0. Paper: 0.5.
    pub flap_max: T,
    /// `alpha_bar`, horizontal position of the wall, m. Paper section 4.4: 5 (the true wall and
    /// the controller's `alpha_nom` alike; the controller's interval is in
    /// [`Intervals::wall_position`](crate::Intervals::wall_position)).
    pub wall_position: T,
    /// `k_e`, impact stiffness per unit mass, 1/s^2, > 0. Paper section 4.1: 1600.
    pub impact_stiffness: T,
    /// `k_d`, impact damping per unit mass, 1/s, > 0. Paper section 4.1: 50.
    pub impact_damping: T,
    /// `c_R_bar`, coefficient of restitution of an elastic impact, in `(0, 1]`. Paper 4.1: 0.5.
    pub restitution: T,
    /// `c_E`, energy-loss coefficient of the impact resets, in `(0, 1]`. Paper 4.1: 0.5.
    pub energy_loss: T,
    /// `dT_i`, impact window of the restitution test, s, > 0.
    ///
    /// Derived (SPEC 5.3) as the 5 % settling time of the impact dynamics (12):
    /// 0.1289 s for the defaults (the paper rounds it to 0.1 s, which would make every impact
    /// with `F_X >= 0` inelastic).
    pub impact_window: T,
}

/// What [`Params::validate`] asks of one field on its own (the checks between fields follow).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rule {
    /// `> 0`.
    Positive,
    /// `>= 0`.
    NonNegative,
    /// In `(0, pi/2)`.
    QuarterAngle,
    /// In `(0, 1]`.
    Fraction,
    /// Only the checks between fields (and finiteness).
    Related,
}

impl Rule {
    /// What is wrong with `value` under this rule, if anything.
    fn broken_by<T: Real>(self, value: T, half_pi: T) -> Option<ParamErrorKind> {
        use ParamErrorKind as K;
        match self {
            Self::Positive if value <= T::ZERO => Some(K::NotPositive),
            Self::NonNegative if value < T::ZERO => Some(K::Negative),
            Self::QuarterAngle if value <= T::ZERO || value >= half_pi => {
                Some(K::AngleOutsideQuarter)
            }
            Self::Fraction if value <= T::ZERO || value > T::ONE => Some(K::NotAFraction),
            _ => None,
        }
    }
}

/// The one list of [`Params`]'s fields, with the rule each obeys on its own: it declares
/// [`PARAM_COUNT`], [`PARAM_NAMES`], [`Params::to_array`], [`Params::from_array`] and
/// [`Params::map`], through which validation, the scenario's `[vehicle]` keys and ranges, the
/// link's parameter hash, narrowing to `f32` and the firmware's build see every field. A field
/// added to the struct and not here (or the reverse) does not compile.
macro_rules! fields {
    ($($name:ident: $rule:ident),* $(,)?) => {
        /// How many parameters [`Params`] has.
        pub const PARAM_COUNT: usize = [$(stringify!($name)),*].len();

        /// Every parameter's name, in declaration order: the order of [`Params::to_array`], and
        /// each one's key in a scenario's `[vehicle]` table.
        pub const PARAM_NAMES: [&str; PARAM_COUNT] = [$(stringify!($name)),*];

        const RULES: [Rule; PARAM_COUNT] = [$(Rule::$rule),*];

        impl<T: Copy> Params<T> {
            /// Every parameter, in declaration order ([`PARAM_NAMES`]).
            #[must_use]
            pub fn to_array(&self) -> [T; PARAM_COUNT] {
                [$(self.$name),*]
            }

            /// The parameters of `values`, in declaration order ([`PARAM_NAMES`]).
            #[must_use]
            pub fn from_array(values: [T; PARAM_COUNT]) -> Self {
                let [$($name),*] = values;
                Self { $($name),* }
            }

            /// Every parameter through `f` (a change of precision, say).
            #[must_use]
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Params<U> {
                Params { $($name: f(self.$name)),* }
            }
        }

        /// No parameter given: the set a scenario's `[nominal]` table starts from, each value
        /// then taken from the true set unless the table gives it.
        impl<T> Default for Params<Option<T>> {
            fn default() -> Self {
                Self { $($name: None),* }
            }
        }
    };
}

fields!(
    mass: Positive,
    gravity: Positive,
    inertia: Positive,
    arm_length: Positive,
    flap_arm_length: Positive,
    arm_angle: QuarterAngle,
    flap_arm_angle: QuarterAngle,
    flap_lift_gain: Positive,
    flap_torque_gain: Positive,
    ram_drag: NonNegative,
    wall_friction: NonNegative,
    coulomb_friction: NonNegative,
    coulomb_speed: Positive,
    thrust_min: Positive,
    thrust_max: Related,
    flap_max: Positive,
    wall_position: Related,
    impact_stiffness: Positive,
    impact_damping: Positive,
    restitution: Fraction,
    energy_loss: Fraction,
    impact_window: Positive,
);

impl<T: Real> Default for Params<T> {
    fn default() -> Self {
        Self::paper()
    }
}

/// The band that defines the settling time of the impact dynamics (SPEC 5.3): 5 %.
pub const SETTLING_BAND: f64 = 0.05;

impl<T: Real> Params<T> {
    /// The paper controller's nominal values (section 4): the true ones of [`Params::paper`]
    /// but the ram drag, `lambda_x0` = 0.5 N s/m.
    #[must_use]
    pub fn paper_nominal() -> Self {
        Self {
            ram_drag: T::HALF,
            ..Self::paper()
        }
    }

    /// The true parameters of the paper's section 4, with the derived values computed.
    #[must_use]
    pub fn paper() -> Self {
        let mass = T::lit(1.5);
        let gravity = T::lit(9.81);
        let quarter_pi = T::lit(core::f64::consts::FRAC_PI_4);
        let base = Self {
            mass,
            gravity,
            inertia: T::lit(0.015),
            arm_length: T::lit(0.5),
            flap_arm_length: T::lit(0.5),
            arm_angle: quarter_pi,
            flap_arm_angle: quarter_pi,
            flap_lift_gain: T::ONE,
            flap_torque_gain: T::ZERO,
            ram_drag: T::ONE,
            wall_friction: T::lit(7.0),
            coulomb_friction: T::lit(0.65),
            coulomb_speed: T::lit(0.1),
            thrust_min: T::ONE,
            thrust_max: T::TWO * mass * gravity,
            flap_max: T::HALF,
            wall_position: T::lit(5.0),
            impact_stiffness: T::lit(1600.0),
            impact_damping: T::lit(50.0),
            restitution: T::HALF,
            energy_loss: T::HALF,
            impact_window: T::ZERO,
        };
        base.with_derived()
    }

    /// Returns a copy with [`flap_torque_gain`](Self::flap_torque_gain) and
    /// [`impact_window`](Self::impact_window) recomputed from the other parameters.
    ///
    /// If the impact dynamics have no settling time (non-positive or non-finite stiffness or
    /// damping) the window is left as it was; [`validate`](Self::validate) reports the cause.
    #[must_use]
    pub fn with_derived(self) -> Self {
        Self {
            flap_torque_gain: self.derived_flap_torque_gain(),
            impact_window: self.derived_impact_window().unwrap_or(self.impact_window),
            ..self
        }
    }

    /// `k_F d` with `d = l_V sin(gamma_M) + d_V sin(gamma_F)`, the flap's lever arm below the
    /// centre of mass (SPEC 2).
    #[must_use]
    pub fn derived_flap_torque_gain(&self) -> T {
        self.flap_lift_gain
            * (self.arm_length * self.arm_angle.sin()
                + self.flap_arm_length * self.flap_arm_angle.sin())
    }

    /// The 5 % settling time of the impact dynamics (12), see [`settling_time`].
    #[must_use]
    pub fn derived_impact_window(&self) -> Option<T> {
        settling_time(
            self.impact_stiffness,
            self.impact_damping,
            T::lit(SETTLING_BAND),
        )
    }

    /// The thrust that balances gravity, `M g`, N.
    #[inline]
    #[must_use]
    pub fn hover_thrust(&self) -> T {
        self.mass * self.gravity
    }

    /// Checks that every value is finite and physically meaningful.
    ///
    /// # Errors
    /// The first offending parameter, by its field name (which is also its key in scenario
    /// files), and what is wrong with it.
    pub fn validate(&self) -> Result<(), ParamError> {
        use ParamErrorKind as K;
        let values = self.to_array();
        for (field, value) in PARAM_NAMES.into_iter().zip(values) {
            if !value.is_finite() {
                return Err(ParamError::new(field, K::NotFinite));
            }
        }
        let half_pi = T::HALF * T::PI;
        // One pass per rule, in this order, so that of two bad fields the one named does not
        // depend on where they are in the struct.
        for pass in [
            Rule::Positive,
            Rule::NonNegative,
            Rule::QuarterAngle,
            Rule::Fraction,
        ] {
            for ((field, value), rule) in PARAM_NAMES.into_iter().zip(values).zip(RULES) {
                if rule == pass
                    && let Some(kind) = rule.broken_by(value, half_pi)
                {
                    return Err(ParamError::new(field, kind));
                }
            }
        }
        if self.flap_max >= half_pi {
            return Err(ParamError::new("flap_max", K::AngleOutsideQuarter));
        }
        if self.thrust_max <= self.thrust_min {
            return Err(ParamError::new("thrust_max", K::NotAbove("thrust_min")));
        }
        if self.thrust_max <= self.hover_thrust() {
            return Err(ParamError::new("thrust_max", K::CannotHover));
        }
        Ok(())
    }
}

/// A parameter that [`Params::validate`] rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamError {
    /// The field name, which is also the key in a scenario's `[vehicle]` table.
    pub field: &'static str,
    /// What is wrong with it.
    pub kind: ParamErrorKind,
}

impl ParamError {
    const fn new(field: &'static str, kind: ParamErrorKind) -> Self {
        Self { field, kind }
    }
}

/// What is wrong with a parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParamErrorKind {
    /// `NaN` or infinite.
    NotFinite,
    /// Must be strictly positive.
    NotPositive,
    /// Must not be negative.
    Negative,
    /// An angle that must lie strictly between 0 and pi/2.
    AngleOutsideQuarter,
    /// A coefficient that must lie in `(0, 1]`.
    NotAFraction,
    /// Must be strictly greater than the named parameter (and this one is not).
    NotAbove(&'static str),
    /// Must not be less than the named parameter (and this one is).
    NotBelow(&'static str),
    /// Must not exceed the named parameter (and this one does).
    Exceeds(&'static str),
    /// The thrust limit is at or below the weight `M g`: the vehicle cannot hover.
    CannotHover,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let field = self.field;
        match self.kind {
            ParamErrorKind::NotFinite => write!(f, "`{field}` must be a finite number"),
            ParamErrorKind::NotPositive => write!(f, "`{field}` must be greater than 0"),
            ParamErrorKind::Negative => write!(f, "`{field}` must not be negative"),
            ParamErrorKind::AngleOutsideQuarter => {
                write!(
                    f,
                    "`{field}` must be an angle strictly between 0 and pi/2 rad"
                )
            }
            ParamErrorKind::NotAFraction => {
                write!(f, "`{field}` must lie in (0, 1]")
            }
            ParamErrorKind::NotAbove(other) => {
                write!(f, "`{field}` must be greater than `{other}`")
            }
            ParamErrorKind::NotBelow(other) => {
                write!(f, "`{field}` must not be less than `{other}`")
            }
            ParamErrorKind::Exceeds(other) => {
                write!(f, "`{field}` must not exceed `{other}`")
            }
            ParamErrorKind::CannotHover => write!(
                f,
                "`{field}` must exceed the weight `mass * gravity`, or the vehicle cannot hover"
            ),
        }
    }
}

/// The settling time of the step response of `nu'' + k_d nu' + k_e nu = k_e`: the last time the
/// response is outside `[1 - band, 1 + band]` (SPEC 5.3), s.
///
/// Exact for the under-, critically and over-damped cases: the interval that holds the answer is
/// found in closed form (between two consecutive extrema of the step response, where it is
/// monotone) and the crossing is then bisected a fixed 80 times, so the cost is bounded.
/// Returns `None` when `k_e` or `k_d` is not positive and finite, or `band` is not in `(0, 1)`.
///
/// # Example
/// ```
/// let window: f64 = dfmav_model::settling_time(1600.0, 50.0, 0.05).unwrap();
/// assert!((window - 0.1289).abs() < 5e-5);
/// ```
#[must_use]
pub fn settling_time<T: Real>(stiffness: T, damping: T, band: T) -> Option<T> {
    let finite = stiffness.is_finite() && damping.is_finite() && band.is_finite();
    if !finite || stiffness <= T::ZERO || damping <= T::ZERO || band <= T::ZERO || band >= T::ONE {
        return None;
    }
    let natural = stiffness.sqrt();
    let decay = T::HALF * damping;
    // `error(t) = 1 - y(t)`; the settling time is the last root of `|error| = band`.
    let (low, high, error): (T, T, ErrorFn<T>) = if decay < natural {
        let damped = (stiffness - decay * decay).sqrt();
        // Extrema of y at k pi / damped with |error| = exp(-decay k pi / damped); the last one
        // outside the band starts the bracket.
        let period = T::PI / damped;
        let peaks = (T::ONE / band).ln() / (decay * period);
        let last = floor_nonnegative(peaks);
        let low = last * period;
        (low, low + period, underdamped_error)
    } else {
        // Monotone response: |error| <= 2 exp(-decay_slow t) gives an upper bound.
        let spread = (decay * decay - stiffness).max(T::ZERO).sqrt();
        let slow = decay - spread;
        let high = (T::lit(2.0) / band).ln() / slow * T::lit(2.0);
        (T::ZERO, high, monotone_error)
    };
    let mut low = low;
    let mut high = high;
    let sign_low = error(low, stiffness, decay).sign();
    for _ in 0..80 {
        let middle = T::HALF * (low + high);
        let outside = error(middle, stiffness, decay) * sign_low > band;
        if outside {
            low = middle;
        } else {
            high = middle;
        }
    }
    Some(T::HALF * (low + high))
}

/// `1 - y(t)` of the step response, as a function of `(t, k_e, k_d / 2)`.
type ErrorFn<T> = fn(T, T, T) -> T;

/// `floor(x)` for finite `x >= 0` without `std` (values here are small counts of periods).
fn floor_nonnegative<T: Real>(x: T) -> T {
    let whole = libm::floor(x.to_f64());
    T::lit(whole)
}

fn underdamped_error<T: Real>(t: T, stiffness: T, decay: T) -> T {
    let damped = (stiffness - decay * decay).sqrt();
    let (sin, cos) = (damped * t).sin_cos();
    (-decay * t).exp() * (cos + decay / damped * sin)
}

fn monotone_error<T: Real>(t: T, stiffness: T, decay: T) -> T {
    let spread = (decay * decay - stiffness).max(T::ZERO).sqrt();
    if spread <= T::EPSILON * decay {
        // Critically damped: (1 + w t) exp(-w t).
        (T::ONE + decay * t) * (-decay * t).exp()
    } else {
        let fast = decay + spread;
        let slow = decay - spread;
        (fast * (-slow * t).exp() - slow * (-fast * t).exp()) / (fast - slow)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        assert_eq!(Params::<f64>::paper().validate(), Ok(()));
        assert_eq!(Params::<f32>::paper().validate(), Ok(()));
    }

    #[test]
    #[allow(
        clippy::approx_constant,
        reason = "the hand-checked value, to 5 digits"
    )]
    fn flap_torque_gain_matches_the_geometry() {
        let params = Params::<f64>::paper();
        assert!((params.flap_torque_gain - 0.70711).abs() < 5e-6);
    }

    #[test]
    fn impact_window_is_the_exact_settling_time() {
        let params = Params::<f64>::paper();
        assert!(
            (params.impact_window - 0.1289).abs() < 5e-5,
            "{}",
            params.impact_window
        );
    }

    #[test]
    fn settling_time_of_monotone_responses() {
        // Critically damped, w = 10: (1 + 10 t) exp(-10 t) = 0.05 at t = 0.4744 s.
        let critical: f64 = settling_time(100.0, 20.0, 0.05).unwrap();
        assert!((critical - 0.47439).abs() < 1e-4, "{critical}");
        // Over-damped, poles 1 and 100: error = (100 e^-t - e^-100t)/99.
        let over: f64 = settling_time(100.0, 101.0, 0.05).unwrap();
        let expected = (100.0_f64 / 99.0 / 0.05).ln();
        assert!((over - expected).abs() < 1e-6, "{over} vs {expected}");
    }

    #[test]
    fn settling_time_rejects_impossible_parameters() {
        assert_eq!(settling_time(0.0_f64, 50.0, 0.05), None);
        assert_eq!(settling_time(1600.0_f64, 0.0, 0.05), None);
        assert_eq!(settling_time(f64::NAN, 50.0, 0.05), None);
        assert_eq!(settling_time(1600.0_f64, 50.0, 1.0), None);
    }

    #[test]
    fn the_field_list_round_trips_every_field_in_declaration_order() {
        // Each field a distinct value, so that a field listed twice or out of order shows.
        let values: [f64; PARAM_COUNT] = core::array::from_fn(|i| i as f64 + 0.5);
        let params = Params::from_array(values);
        assert_eq!(params.to_array(), values);
        assert_eq!(params.mass, 0.5);
        assert_eq!(params.impact_window, PARAM_COUNT as f64 - 0.5);
        assert_eq!(PARAM_NAMES[0], "mass");
        assert_eq!(PARAM_NAMES[PARAM_COUNT - 1], "impact_window");
        assert_eq!(params.map(|v| v * 2.0).to_array(), values.map(|v| v * 2.0));
        for (k, name) in PARAM_NAMES.iter().enumerate() {
            assert!(
                PARAM_NAMES[k + 1..].iter().all(|n| n != name),
                "{name} twice"
            );
        }
        // Every field of the paper's set passes its own rule.
        let paper = Params::<f64>::paper();
        for ((name, value), rule) in PARAM_NAMES.into_iter().zip(paper.to_array()).zip(RULES) {
            assert_eq!(
                rule.broken_by(value, core::f64::consts::FRAC_PI_2),
                None,
                "{name}"
            );
        }
    }

    #[test]
    fn validate_names_the_offending_field() {
        let mut params = Params::<f64>::paper();
        params.mass = -1.0;
        let error = params.validate().unwrap_err();
        assert_eq!(error.field, "mass");
        assert_eq!(error.kind, ParamErrorKind::NotPositive);

        let mut params = Params::<f64>::paper();
        params.thrust_min = 40.0;
        assert_eq!(params.validate().unwrap_err().field, "thrust_max");

        let mut params = Params::<f64>::paper();
        params.thrust_max = 10.0;
        assert_eq!(
            params.validate().unwrap_err().kind,
            ParamErrorKind::CannotHover
        );

        let mut params = Params::<f64>::paper();
        params.ram_drag = f64::INFINITY;
        assert_eq!(
            params.validate().unwrap_err().kind,
            ParamErrorKind::NotFinite
        );

        let mut params = Params::<f64>::paper();
        params.restitution = 1.5;
        assert_eq!(params.validate().unwrap_err().field, "restitution");
    }
}
