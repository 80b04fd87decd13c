//! foxhunt-core: the pure model of a transmitter hunt. Geometry in a local north/east frame, the search
//! grid and its belief (a histogram Bayes filter), sensor models, the vehicle's action set and the
//! planners that choose among actions. No I/O, no clock, no global random state: every stochastic
//! function takes `&mut impl Rng`, and time arrives as arguments.

pub mod antenna;
