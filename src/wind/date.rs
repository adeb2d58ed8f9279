//! Calendar dates of measured profiles: what `--from`/`--to` and a `measured` source's
//! `from`/`to` compare, and how the wind_db index writes a sounding's day.
//!
//! Dates are written `YYYY-MM-DD` (ISO 8601), so the index sorts and reads the same in any
//! locale; a date column may go on after the day (`2016-05-20T00Z`), and only its first ten
//! characters are the date.

use std::fmt;

/// A day of the proleptic Gregorian calendar; ordered by time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Date {
    /// Year, 1 to 9999.
    pub year: u16,
    /// Month, 1 to 12.
    pub month: u8,
    /// Day of the month, 1 to its length.
    pub day: u8,
}

/// Whether `year` has a 29 February.
fn is_leap(year: u16) -> bool {
    (year.is_multiple_of(4) && !year.is_multiple_of(100)) || year.is_multiple_of(400)
}

impl Date {
    /// The date, when it exists (30 February does not).
    pub fn new(year: u16, month: u8, day: u8) -> Option<Date> {
        let days = match month {
            1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
            4 | 6 | 9 | 11 => 30,
            2 if is_leap(year) => 29,
            2 => 28,
            _ => return None,
        };
        (year >= 1 && (1..=days).contains(&day)).then_some(Date { year, month, day })
    }

    /// The date `YYYY-MM-DD` that `text` starts with (what follows, such as `T00Z`, is
    /// not read).
    pub fn parse_prefix(text: &str) -> Option<Date> {
        let b = text.as_bytes();
        if b.len() < 10 || b[4] != b'-' || b[7] != b'-' {
            return None;
        }
        let number = |r: std::ops::Range<usize>| -> Option<u16> {
            b[r].iter().try_fold(0u16, |n, &c| c.is_ascii_digit().then(|| n * 10 + u16::from(c - b'0')))
        };
        Date::new(number(0..4)?, u8::try_from(number(5..7)?).ok()?, u8::try_from(number(8..10)?).ok()?)
    }

    /// Exactly `YYYY-MM-DD`, for a command-line or config value (`what` names it in the
    /// message).
    pub fn parse(what: &str, text: &str) -> Result<Date, String> {
        Date::parse_prefix(text).filter(|_| text.len() == 10).ok_or_else(|| {
            format!("{what} = {text:?} is not a date: write it YYYY-MM-DD (e.g. 1995-12-01), a day that exists")
        })
    }
}

impl fmt::Display for Date {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_real_days_only() {
        assert_eq!(Date::parse_prefix("2016-05-20T00Z"), Date::new(2016, 5, 20));
        assert_eq!(Date::parse("d", "2000-02-29").unwrap().to_string(), "2000-02-29");
        for bad in ["1900-02-29", "2023-13-01", "2023-04-31", "2023-4-1", "20230401", "", "2023-04-01x", "0000-01-01"] {
            assert!(Date::parse("d", bad).is_err(), "{bad}");
        }
        assert!(Date::new(1969, 12, 31) < Date::new(1970, 1, 1));
    }
}
