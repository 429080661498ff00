//! Fault kinds and the sticky fault flags reported in telemetry.

use core::fmt;

/// What went wrong. Every fault sends the supervisor to a safe phase (SPEC 9) and is latched in
/// [`FaultFlags`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FaultKind {
    /// A measurement was `NaN`, infinite or outside its plausible range.
    InvalidMeasurement,
    /// In contact, the pitch left the margin inside `(-gamma_M, gamma_F)` (SPEC 8).
    GeometryLimit,
    /// The reference or the control law could not be evaluated (singular inversion).
    Singular,
    /// Too many rebounds in a row without docking (SPEC 9).
    RepeatedRebounds,
    /// Contact lost while sliding or holding: a failed docking (SPEC 9).
    ContactLost,
    /// Contact made where the plan did not expect it.
    UnplannedContact,
    /// The undocking rotation reached its limit while still in contact (SPEC 10).
    UndockFailed,
    /// A tick arrived off the periodic grid or time went backwards (flag only, no phase change).
    Timing,
    /// A docking approach went past the far end of the wall interval without a contact: the
    /// wall is not where the plan was designed for.
    WallNotFound,
    /// The state estimator diverged (its fixes rejected in a run, or its covariance out of
    /// bounds); it restarts from the next position fix.
    EstimatorDiverged,
}

impl FaultKind {
    /// Every kind, in bit order.
    pub const ALL: [Self; 10] = [
        Self::InvalidMeasurement,
        Self::GeometryLimit,
        Self::Singular,
        Self::RepeatedRebounds,
        Self::ContactLost,
        Self::UnplannedContact,
        Self::UndockFailed,
        Self::Timing,
        Self::WallNotFound,
        Self::EstimatorDiverged,
    ];

    /// A stable `snake_case` name for logs.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::InvalidMeasurement => "invalid_measurement",
            Self::GeometryLimit => "geometry_limit",
            Self::Singular => "singular",
            Self::RepeatedRebounds => "repeated_rebounds",
            Self::ContactLost => "contact_lost",
            Self::UnplannedContact => "unplanned_contact",
            Self::UndockFailed => "undock_failed",
            Self::Timing => "timing",
            Self::WallNotFound => "wall_not_found",
            Self::EstimatorDiverged => "estimator_diverged",
        }
    }

    const fn bit(self) -> u16 {
        1 << (self as u16)
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::InvalidMeasurement => "a measurement was not finite or out of range",
            Self::GeometryLimit => "pitch at the limit of the wall-contact geometry",
            Self::Singular => "singular reference or control inversion",
            Self::RepeatedRebounds => "repeated rebounds without docking",
            Self::ContactLost => "contact lost while sliding or holding (failed docking)",
            Self::UnplannedContact => "contact where the plan expected free flight",
            Self::UndockFailed => "undocking rotation reached its limit in contact",
            Self::Timing => "tick off the periodic grid",
            Self::WallNotFound => "no wall within the designed approach's reach",
            Self::EstimatorDiverged => "the state estimator diverged",
        })
    }
}

/// A set of [`FaultKind`]s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct FaultFlags(u16);

impl FaultFlags {
    /// No fault.
    pub const NONE: Self = Self(0);

    /// Adds a fault.
    #[inline]
    pub fn insert(&mut self, kind: FaultKind) {
        self.0 |= kind.bit();
    }

    /// `true` if `kind` is in the set.
    #[inline]
    #[must_use]
    pub const fn contains(self, kind: FaultKind) -> bool {
        self.0 & kind.bit() != 0
    }

    /// `true` if the set is empty.
    #[inline]
    #[must_use]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The raw bits (bit `i` is `FaultKind::ALL[i]`).
    #[inline]
    #[must_use]
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// The faults in the set, in bit order.
    pub fn iter(self) -> impl Iterator<Item = FaultKind> {
        FaultKind::ALL
            .into_iter()
            .filter(move |k| self.contains(*k))
    }
}
