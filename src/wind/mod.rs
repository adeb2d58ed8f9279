//! Wind profiles: what they are, where they come from, and what the model sees.
//!
//! A [`Profile`] is horizontal wind versus altitude. The model sees its projection onto
//! the vehicle's planes as a [`PlaneWind`]: one piecewise-linear function of altitude
//! per model wind input (paper eq. 24's `w`).

mod coverage;
mod db;
mod uwyo;
mod format;
mod profile;

pub use coverage::Coverage;
pub use db::{DbEntry, WindDb, INDEX_FILE};
pub use uwyo::{parse_text_list, read_text_list, UwyoReport, MPS_PER_KNOT};
pub use format::{east_north_from, Layout};
pub use profile::{Components, Plane, PlaneWind, Profile};
