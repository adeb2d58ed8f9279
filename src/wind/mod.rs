//! Wind profiles: what they are, where they come from, and what the model sees.
//!
//! A [`Profile`] is horizontal wind versus altitude. The model sees its projection onto
//! the vehicle's planes ([`plane_wind`]) as the propagator's input
//! [`PlaneWind`](crate::propagate::PlaneWind): one piecewise-linear function of altitude
//! per model wind input (paper eq. 24's `w`).
//!
//! Where profiles come from: files ([`Profile::read_csv`], layouts in `format`), a
//! `wind_db/` directory ([`WindDb`]), radiosonde archives (University of Wyoming soundings,
//! [`read_text_list`] and [`read_uwyo_csv`]; IGRA 2 station files, [`read_igra`]), synthetic
//! design profiles ([`DesignProfile`]) and stochastic generators ([`StochasticWind`],
//! [`Turbulence`], [`perturb`]). An [`Ensemble`] validated from the `[winds]` config gives
//! every wind by index, the same whatever the order or thread. [`Coverage`] says what is
//! done where a profile does not reach the altitudes flown ([`Extension`] what it invents),
//! and [`SpeedLimit`] refuses a wind no atmosphere blows.

mod checks;
mod coverage;
mod date;
mod db;
mod design;
mod ensemble;
mod format;
mod grid;
mod gust;
mod igra;
mod plane;
mod plausible;
mod profile;
mod sounding;
mod stochastic;
mod turbulence;
mod uwyo;
mod uwyo_csv;

pub use coverage::Coverage;
pub use date::Date;
pub use db::{DbEntry, DbFilter, WindDb, INDEX_FILE};
pub use design::{DesignGust, DesignModel, DesignProfile, Direction};
pub use ensemble::{BaseProfile, DesignSweepConfig, Ensemble, FileConfig, MeasuredConfig, Member, SourceConfig, WindsConfig};
pub use format::{east_north_from, Layout};
pub use grid::AltitudeGrid;
pub use gust::{Gust, GustShape};
pub use igra::{is_igra, parse_igra, read_igra, IgraFile, IgraProfile, IgraSkipped, Selection, SoundingId};
pub use plane::{ensemble_extensions, plane_wind, plane_wind_along, project, Extension, FlightPath, InventedBand};
pub use plausible::{SpeedLimit, DEFAULT_MAX_SPEED_MPS};
pub use profile::{Components, Profile};
pub use stochastic::{perturb, standard_normal_cdf, Dist, GustDist, JetDist, Parameters, StochasticWind};
pub use turbulence::{Turbulence, TurbulenceForm, DRYDEN_SCALE_LENGTH_M, VON_KARMAN_SCALE_LENGTH_M};
pub use sounding::{read_sounding, Sounding};
pub use uwyo::{is_text_list, parse_text_list, read_text_list, UwyoReport, MPS_PER_KNOT};
pub use uwyo_csv::{is_uwyo_csv, parse_uwyo_csv, read_uwyo_csv, CsvSounding};
