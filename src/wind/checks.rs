//! Checks of config numbers, with messages that name the key and the value.

use crate::error::{Error, Result};

/// `key.name = value` must be finite and > 0.
pub(crate) fn positive(key: &str, name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::Input(format!("{key}.{name} = {value}: must be a positive number")))
    }
}

/// `key.name = value` must be finite and ≥ 0.
pub(crate) fn non_negative(key: &str, name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::Input(format!("{key}.{name} = {value}: must be a finite number ≥ 0")))
    }
}

/// `key.name = value` must be finite.
pub(crate) fn finite(key: &str, name: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::Input(format!("{key}.{name} = {value}: must be a finite number")))
    }
}
