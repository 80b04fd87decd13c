//! Monte Carlo runner
