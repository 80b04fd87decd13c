//! The live map: what the hunt believes and where the aircraft is going, in a browser, live and in
//! replay. Its only input is what the hunt loop publishes each tick ([`TickView`]: the belief, the pose,
//! the radio reading and the observation, the verdict) and the events; it knows nothing of MAVLink or
//! radios. The protocol between the server and the page is `docs/dashboard.md`.

mod access;
pub mod basemap;
pub mod frame;
mod hub;
pub mod server;

pub use basemap::{Basemap, BasemapError};
pub use frame::{Radio, Setup, TickView};
pub use hub::{CLOSE_TOO_SLOW, MAX_VIEWER_MESSAGE_BYTES, VIEWER_QUEUE};
pub use server::{DashConfig, DashError, Dashboard, Recording, SEND_BUFFER_BYTES, Stats};
