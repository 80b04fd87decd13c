//! The standard normal distribution function, one definition for every model that needs it (the
//! calibrated bit's likelihood, the soft sensor's bins, the simulated world's Gaussian copula).

/// Φ(x), the standard normal distribution function, through `erfc` so that it keeps full relative
/// precision far into the lower tail.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(normal_cdf(0.0), 0.5);
        assert!((normal_cdf(1.0) - 0.841_344_746_068_542_9).abs() < 1e-15);
        assert!((normal_cdf(-1.0) + normal_cdf(1.0) - 1.0).abs() < 1e-15);
        // The lower tail keeps its relative precision: Φ(−10) = 7.619853e−24.
        assert!((normal_cdf(-10.0) / 7.619_853_024_160_527e-24 - 1.0).abs() < 1e-12);
    }
}
