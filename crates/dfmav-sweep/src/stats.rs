//! Success rates with Wilson score intervals.

use core::fmt;

/// `z` of a two-sided 95 % normal interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// A count of successes among trials, with its Wilson 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// Successes.
    pub successes: u64,
    /// Trials.
    pub trials: u64,
}

impl Rate {
    /// The observed proportion, or `None` without trials.
    #[must_use]
    pub fn proportion(&self) -> Option<f64> {
        (self.trials > 0).then(|| self.successes as f64 / self.trials as f64)
    }

    /// The Wilson score interval at 95 % (Wilson 1927): `(p + z^2/2n +- z sqrt(p(1-p)/n +
    /// z^2/4n^2)) / (1 + z^2/n)`, which stays inside `[0, 1]` and is sensible at `p = 0` or `1`,
    /// unlike the normal approximation. `None` without trials.
    ///
    /// # Example
    /// ```
    /// use dfmav_sweep::Rate;
    /// let (low, high) = Rate { successes: 95, trials: 100 }.wilson().unwrap();
    /// assert!((low - 0.8883).abs() < 1e-4 && (high - 0.9785).abs() < 1e-4);
    /// ```
    #[must_use]
    pub fn wilson(&self) -> Option<(f64, f64)> {
        let p = self.proportion()?;
        let n = self.trials as f64;
        let z2 = Z_95 * Z_95;
        let denominator = 1.0 + z2 / n;
        let centre = (p + z2 / (2.0 * n)) / denominator;
        let half = Z_95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
        Some(((centre - half).max(0.0), (centre + half).min(1.0)))
    }
}

impl fmt::Display for Rate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.proportion(), self.wilson()) {
            (Some(p), Some((low, high))) => write!(
                f,
                "{}/{} = {:.1} % (95 % CI {:.1}-{:.1} %)",
                self.successes,
                self.trials,
                100.0 * p,
                100.0 * low,
                100.0 * high
            ),
            _ => write!(f, "0/0 (no runs)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Rate;

    #[test]
    fn wilson_matches_reference_values_and_stays_in_the_unit_interval() {
        // Reference values: Newcombe (1998), table I, method 3.
        let (low, high) = Rate {
            successes: 81,
            trials: 263,
        }
        .wilson()
        .unwrap();
        assert!(
            (low - 0.2553).abs() < 1e-4 && (high - 0.3662).abs() < 1e-4,
            "{low} {high}"
        );
        let (low, high) = Rate {
            successes: 0,
            trials: 20,
        }
        .wilson()
        .unwrap();
        assert!(low == 0.0 && (high - 0.1611).abs() < 1e-4, "{low} {high}");
        let (low, high) = Rate {
            successes: 29,
            trials: 29,
        }
        .wilson()
        .unwrap();
        assert!((low - 0.8830).abs() < 1e-4 && high == 1.0, "{low} {high}");
        assert_eq!(
            Rate {
                successes: 0,
                trials: 0
            }
            .wilson(),
            None
        );
    }
}
