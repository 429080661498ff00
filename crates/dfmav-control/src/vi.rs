//! The vertical-interaction controller (22)-(23) (SPEC 8).

use dfmav_model::{Attitude, ContactReference, ContactState, Input, Params, Real, Vec2};

/// Gains of the VI controller (23).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGains<T> {
    /// `K_P`, 1/s^2. Paper section 4.3: 100.
    pub stiffness: T,
    /// `K_D`, s. Paper section 4.3: 0.2.
    pub rate_weight: T,
    /// Distance kept from the singular pitches `-gamma_M` and `gamma_F`, rad: outside
    /// `(-gamma_M + margin, gamma_F - margin)` the law does not invert `G` and `L` (SPEC 8).
    /// Default 0.05 rad (2.9 deg).
    pub pitch_margin: T,
}

real_fields!(ContactGains {
    stiffness,
    rate_weight,
    pitch_margin,
});

impl<T: Real> ContactGains<T> {
    /// The paper's gains `(K_P, K_D) = (100, 0.2)` and a 0.05 rad geometry margin.
    #[must_use]
    pub fn standard() -> Self {
        Self {
            stiffness: T::lit(100.0),
            rate_weight: T::lit(0.2),
            pitch_margin: T::lit(0.05),
        }
    }

    /// `true` when every gain is finite and positive.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.to_array()
            .into_iter()
            .all(|g| g.is_finite() && g > T::ZERO)
    }

    /// `true` when `theta` is inside the margin of the contact geometry.
    #[inline]
    #[must_use]
    pub fn pitch_allowed(&self, params: &Params<T>, theta: T) -> bool {
        theta > -params.arm_angle + self.pitch_margin
            && theta < params.flap_arm_angle - self.pitch_margin
    }
}

impl<T: Real> Default for ContactGains<T> {
    fn default() -> Self {
        Self::standard()
    }
}

/// A VI command with the tracking errors it used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOutput<T> {
    /// The command, clamped into the input box.
    pub command: Input<T>,
    /// `(theta~, theta~', beta~, beta~')`.
    pub error: ContactState<T>,
}

/// The VI controller (22)-(23):
///
/// ```text
/// F_1 = F_1* - K_P (theta~ + K_D theta~'),   F_2 = F_2* - K_P (beta~ + K_D beta~')
/// (u_M, u_M u_F) = G^-1(theta) L(theta) (F_1, F_2)
/// ```
///
/// `attitude` is the vehicle at the measured pitch `state.theta`. `None` if the measured pitch
/// is outside the margin of the contact geometry or `G` is singular; the caller then commands
/// its safe fallback.
#[must_use]
pub fn contact_control<T: Real>(
    attitude: &Attitude<'_, T>,
    gains: &ContactGains<T>,
    reference: &ContactReference<T>,
    state: &ContactState<T>,
) -> Option<ContactOutput<T>> {
    let params = attitude.params();
    if !gains.pitch_allowed(params, state.theta) {
        return None;
    }
    let target = &reference.state;
    let error = ContactState {
        theta: state.theta - target.theta,
        thetadot: state.thetadot - target.thetadot,
        beta: state.beta - target.beta,
        betadot: state.betadot - target.betadot,
    };
    let virtual_input = Vec2::new(
        reference.virtual_input.x
            - gains.stiffness * (error.theta + gains.rate_weight * error.thetadot),
        reference.virtual_input.y
            - gains.stiffness * (error.beta + gains.rate_weight * error.betadot),
    );
    let raw = attitude.thrust_and_lift_from_virtual(virtual_input)?;
    // Clamp the thrust first, then the flap so the product u_M u_F is the one the law
    // asked for when the flap is not saturated. A law that asks for negative thrust (large
    // errors) saturates at the lower limit like any other.
    let thrust = raw.x.clamp_to(params.thrust_min, params.thrust_max);
    let flap = (raw.y / thrust).clamp_to(-params.flap_max, params.flap_max);
    Some(ContactOutput {
        command: Input { thrust, flap },
        error,
    })
}
