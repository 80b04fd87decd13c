//! A first-order Gauss–Markov (Ornstein–Uhlenbeck) process on the north/east plane: the one shape of
//! coloured noise the simulated copter needs, for wind gusts and for GPS wander.

use foxhunt_core::Ne;
use rand::Rng;
use rand_distr::StandardNormal;

/// Zero-mean noise with a stationary standard deviation per axis and an exponential autocorrelation
/// `exp(-lag / correlation_s)`. Advanced with the exact discretisation, so the statistics do not depend
/// on the step size.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GaussMarkov {
    sd: f64,
    correlation_s: f64,
    value: Ne,
}

impl GaussMarkov {
    /// Starts in the stationary distribution, so the statistics hold from the first step. A zero `sd`
    /// draws nothing, here or later, so a noiseless model leaves the caller's random stream untouched.
    pub(crate) fn stationary(sd: f64, correlation_s: f64, rng: &mut impl Rng) -> Self {
        let value = if sd == 0.0 { Ne::default() } else { normal_ne(rng) * sd };
        Self { sd, correlation_s, value }
    }

    pub(crate) fn value(&self) -> Ne {
        self.value
    }

    pub(crate) fn advance(&mut self, dt_s: f64, rng: &mut impl Rng) {
        if self.sd == 0.0 {
            return;
        }
        let rho = (-dt_s / self.correlation_s).exp();
        let innovation_sd = self.sd * (1.0 - rho * rho).sqrt();
        self.value = self.value * rho + normal_ne(rng) * innovation_sd;
    }
}

/// Two independent standard normal draws, north then east.
pub(crate) fn normal_ne(rng: &mut impl Rng) -> Ne {
    let north_m: f64 = rng.sample(StandardNormal);
    let east_m: f64 = rng.sample(StandardNormal);
    Ne::new(north_m, east_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn stationary_sd_and_correlation_do_not_depend_on_the_step() {
        for dt_s in [0.02_f64, 0.5] {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let mut p = GaussMarkov::stationary(2.0, 1.0, &mut rng);
            let (mut sum_sq, mut sum_lag, mut n) = (0.0, 0.0, 0usize);
            let lag_steps = (1.0 / dt_s).round() as usize;
            let mut history = Vec::new();
            for _ in 0..(2000.0 / dt_s) as usize {
                history.push(p.value().north_m);
                p.advance(dt_s, &mut rng);
            }
            for i in lag_steps..history.len() {
                sum_sq += history[i] * history[i];
                sum_lag += history[i] * history[i - lag_steps];
                n += 1;
            }
            let sd = (sum_sq / n as f64).sqrt();
            let corr_1s = sum_lag / sum_sq;
            assert!((sd - 2.0).abs() < 0.1, "dt {dt_s}: sd {sd}");
            // exp(-1) = 0.368 at one correlation time.
            assert!((corr_1s - (-1.0f64).exp()).abs() < 0.06, "dt {dt_s}: corr {corr_1s}");
        }
    }

    #[test]
    fn zero_sd_stays_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut p = GaussMarkov::stationary(0.0, 1.0, &mut rng);
        p.advance(0.1, &mut rng);
        assert_eq!(p.value(), Ne::default());
    }
}
