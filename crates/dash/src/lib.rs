//! The live map: what the hunt believes and where the aircraft is going, in a browser, live and in
//! replay. Its only input is what the hunt loop publishes each tick ([`TickView`]: the belief, the pose,
//! the radio reading and the observation, the verdict) and the events; it knows nothing of MAVLink or
//! radios. The protocol between the server and the page is `docs/dashboard.md`.

pub mod basemap;
pub mod frame;
pub mod server;

pub use basemap::{Basemap, BasemapError};
pub use frame::{Radio, Setup, TickView};
pub use server::{DashConfig, DashError, Dashboard, Recording, Stats};
