//! Wind profiles: what they are, where they come from, and what the model sees.
//!
//! A [`Profile`] is horizontal wind versus altitude. The model sees its projection onto
//! the vehicle's planes as a [`PlaneWind`]: one piecewise-linear function of altitude
//! per model wind input (paper eq. 24's `w`).

mod checks;
mod coverage;
mod db;
mod design;
mod ensemble;
mod uwyo;
mod format;
mod grid;
mod gust;
mod profile;
mod stochastic;
mod turbulence;

pub use coverage::Coverage;
pub use design::{DesignGust, DesignModel, DesignProfile, Direction};
pub use ensemble::{DesignSweepConfig, Ensemble, FileConfig, MeasuredConfig, Member, SourceConfig, WindsConfig};
pub use db::{DbEntry, WindDb, INDEX_FILE};
pub use uwyo::{parse_text_list, read_text_list, UwyoReport, MPS_PER_KNOT};
pub use grid::AltitudeGrid;
pub use gust::{Gust, GustShape};
pub use format::{east_north_from, Layout};
pub use stochastic::{perturb, standard_normal_cdf, Dist, GustDist, JetDist, Parameters, StochasticWind};
pub use turbulence::{Dryden, DRYDEN_SCALE_LENGTH_M};
pub use profile::{Components, Plane, PlaneWind, Profile};
