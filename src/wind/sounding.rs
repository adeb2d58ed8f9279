//! One measured profile from a file in any layout windload reads, told apart by its
//! content: an IGRA 2 station file (its `#` header lines), the University of Wyoming's
//! current CSV (a `wind speed` column), its `TEXT:LIST` table (a `PRES`/`HGHT` header),
//! and otherwise windload's own profile CSV (whose reader says what a file that is none of
//! them lacks). Each is read by its own reader, with the same speed limit.
//!
//! An IGRA 2 station file holds many soundings: one is named by its id, as `winds import`
//! names it (`STATION_YYYY-MM-DD_HHz`), or else the latest one (by date and nominal hour,
//! the later in the file on a tie) is taken, since a launch-day file is the station's file
//! as last downloaded.

use std::path::Path;

use crate::error::{Error, Result};

use super::{Profile, Selection, SpeedLimit, is_igra, is_text_list, is_uwyo_csv, parse_igra, parse_text_list, parse_uwyo_csv};

/// A profile read from a sounding file, with what it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Sounding {
    /// The wind.
    pub profile: Profile,
    /// The layout, in words.
    pub layout: &'static str,
    /// The id of the sounding of an IGRA 2 station file that was taken.
    pub id: Option<String>,
}

/// The id `winds import` gives an IGRA 2 sounding: `STATION_YYYY-MM-DD_HHz` (`99z` for an
/// unknown hour).
fn igra_id(id: &super::SoundingId) -> String {
    format!("{}_{}_{}z", id.station, id.date, id.hour.map_or("99".into(), |h| format!("{h:02}")))
}

/// Read the profile of `path` in any layout (see the module documentation), refusing a
/// wind above `limit`; `pick` names the sounding of an IGRA 2 station file to take.
pub fn read_sounding(path: &Path, limit: SpeedLimit, pick: Option<&str>) -> Result<Sounding> {
    let text = crate::io::read_input_text(path)
        .map_err(|e| Error::reading(format_args!("{}: cannot read the wind file", path.display()), e))?;
    if is_igra(&text) {
        let file = parse_igra(path, &text, &Selection::default(), limit)?;
        let ids: Vec<String> = file.profiles.iter().map(|p| igra_id(&p.id)).collect();
        let chosen = match pick {
            Some(name) => ids.iter().position(|id| id == name).ok_or_else(|| {
                let shown = if ids.len() > 5 { format!("{}, ...", ids[ids.len() - 5..].join(", ")) } else { ids.join(", ") };
                Error::in_file(path, None, format!("has no usable sounding `{name}` (it has {}): name one of them", shown))
            })?,
            None => (0..file.profiles.len())
                .max_by_key(|&i| (file.profiles[i].id.date, file.profiles[i].id.hour, i))
                .ok_or_else(|| Error::in_file(path, None, "holds no usable sounding (each has fewer than two levels with wind)"))?,
        };
        let profile = file.profiles.into_iter().nth(chosen).expect("a sounding of the file").profile;
        return Ok(Sounding { profile, layout: "IGRA 2 station file", id: Some(ids[chosen].clone()) });
    }
    if let Some(name) = pick {
        return Err(Error::Input(format!(
            "--sounding {name}: {} is not an IGRA 2 station file but holds one profile; leave out --sounding",
            path.display()
        )));
    }
    let (profile, layout) = if is_uwyo_csv(&text) {
        (parse_uwyo_csv(path, &text, limit)?.profile, "University of Wyoming CSV sounding")
    } else if is_text_list(&text) {
        (parse_text_list(path, &text, limit)?.0, "University of Wyoming TEXT:LIST sounding")
    } else {
        (Profile::parse_csv(path, &text, limit)?, "profile CSV")
    };
    Ok(Sounding { profile, layout, id: None })
}
