//! Two-by-two matrices in closed form.
//!
//! The vertical-interaction model needs `G(theta)`, `L(theta)`, their product and inverse at every
//! controller tick. A closed-form 2x2 type costs a handful of flops and has no failure mode
//! besides a singular matrix, which [`Mat2::try_inverse`] reports.

use core::ops::Mul;

use crate::Real;

/// A 2-vector.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2<T> {
    /// First component.
    pub x: T,
    /// Second component.
    pub y: T,
}

impl<T> Vec2<T> {
    /// Builds a vector.
    #[inline]
    pub const fn new(x: T, y: T) -> Self {
        Self { x, y }
    }
}

/// A 2x2 matrix, row major: `[[m11, m12], [m21, m22]]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Mat2<T> {
    /// Row 1, column 1.
    pub m11: T,
    /// Row 1, column 2.
    pub m12: T,
    /// Row 2, column 1.
    pub m21: T,
    /// Row 2, column 2.
    pub m22: T,
}

impl<T: Real> Mat2<T> {
    /// Builds a matrix from its rows.
    #[inline]
    pub const fn new(m11: T, m12: T, m21: T, m22: T) -> Self {
        Self { m11, m12, m21, m22 }
    }

    /// The determinant.
    #[inline]
    #[must_use]
    pub fn determinant(&self) -> T {
        self.m11 * self.m22 - self.m12 * self.m21
    }

    /// The inverse, or `None` if the determinant is zero or not finite.
    ///
    /// # Example
    /// ```
    /// use dfmav_model::Mat2;
    /// let m = Mat2::new(2.0_f64, 0.0, 0.0, 4.0);
    /// assert_eq!(m.try_inverse(), Some(Mat2::new(0.5, 0.0, 0.0, 0.25)));
    /// assert_eq!(Mat2::new(1.0_f64, 2.0, 2.0, 4.0).try_inverse(), None);
    /// ```
    #[must_use]
    pub fn try_inverse(&self) -> Option<Self> {
        let det = self.determinant();
        if det == T::ZERO || !det.is_finite() {
            return None;
        }
        let inv = T::ONE / det;
        Some(Self::new(
            self.m22 * inv,
            -self.m12 * inv,
            -self.m21 * inv,
            self.m11 * inv,
        ))
    }

    /// Solves `self * v = rhs`, or `None` if the matrix is singular.
    #[must_use]
    pub fn try_solve(&self, rhs: Vec2<T>) -> Option<Vec2<T>> {
        let det = self.determinant();
        if det == T::ZERO || !det.is_finite() {
            return None;
        }
        Some(Vec2::new(
            (self.m22 * rhs.x - self.m12 * rhs.y) / det,
            (self.m11 * rhs.y - self.m21 * rhs.x) / det,
        ))
    }
}

impl<T: Real> Mul<Vec2<T>> for Mat2<T> {
    type Output = Vec2<T>;
    #[inline]
    fn mul(self, v: Vec2<T>) -> Vec2<T> {
        Vec2::new(
            self.m11 * v.x + self.m12 * v.y,
            self.m21 * v.x + self.m22 * v.y,
        )
    }
}

impl<T: Real> Mul for Mat2<T> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.m11 * o.m11 + self.m12 * o.m21,
            self.m11 * o.m12 + self.m12 * o.m22,
            self.m21 * o.m11 + self.m22 * o.m21,
            self.m21 * o.m12 + self.m22 * o.m22,
        )
    }
}
