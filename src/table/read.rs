//! Reading tables from CSV or Parquet files.
//!
//! Every table windload reads (coefficients, station loads, state-space matrices, wind
//! profiles) is a CSV file with a header row, where `#` starts a comment line; a vehicle
//! table may also be a Parquet file with the same columns. Either is read into one
//! [`Table`] — named columns, and for each row where it is in its file — so a model reads
//! both alike and its messages name the line an editor shows, or the row of the Parquet
//! table. Values are checked once, on read: a non-number, NaN or infinity, a null or a
//! Parquet column of the wrong type is an error naming the file, the line or row and the
//! column.

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::builder::LargeStringBuilder;
use arrow_array::cast::AsArray;
use arrow_array::types::{
    ArrowPrimitiveType, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type, UInt32Type,
    UInt64Type,
};
use arrow_array::{Array, ArrayRef, LargeStringArray};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::error::{Error, Result};

/// Where a row of a table is, for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum At {
    /// The line of a CSV file that an editor shows (comment and blank lines counted).
    Line(u64),
    /// A row of a Parquet table, counted from 1.
    Row(u64),
}

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            At::Line(line) => write!(f, "line {line}"),
            At::Row(row) => write!(f, "row {row} of the table"),
        }
    }
}

impl At {
    /// An input error about this row of the table read from `path`.
    pub fn error(self, path: &Path, msg: impl fmt::Display) -> Error {
        Error::Input(format!("{}, {self}: {msg}", path.display()))
    }
}

/// A table read into memory: header names and columns, and where each row came from.
#[derive(Debug, Clone)]
pub struct Table {
    /// Where the table came from (for messages).
    pub path: PathBuf,
    /// Column names (trimmed in a CSV file).
    pub headers: Vec<String>,
    /// One per header.
    columns: Vec<Column>,
    rows: Rows,
}

/// One column as read.
#[derive(Debug, Clone)]
enum Column {
    /// The fields of a CSV column, typed when a model reads the column (as numbers,
    /// indices or names): text has no type of its own.
    Fields(LargeStringArray),
    /// A Parquet column, typed by the file: one array per record batch read.
    Typed(Vec<ArrayRef>),
}

/// Where the rows are in their file.
#[derive(Debug, Clone)]
enum Rows {
    /// The line of each row of a CSV file.
    Lines(Vec<u64>),
    /// This many rows of a Parquet table, named by their count from 1.
    Counted(usize),
}

/// A typed column's values, one per row: `None` for a null, an error for a value the
/// column cannot take.
type Values<'a, T> = Box<dyn Iterator<Item = Option<Result<T, String>>> + 'a>;

impl Table {
    /// Read `path`: a Parquet table when its name ends in `.parquet`, CSV otherwise.
    /// `cannot_read` words the message when the file cannot be opened.
    pub fn read(path: &Path, cannot_read: impl FnOnce(std::io::Error) -> Error) -> Result<Table> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("parquet")) {
            Table::read_parquet(path, crate::io::open_input(path).map_err(cannot_read)?)
        } else {
            Table::parse_csv(path, &crate::io::read_input_text(path).map_err(cannot_read)?)
        }
    }

    /// Parse CSV text. `path` is only used in messages.
    ///
    /// Linear in the size of the text: lines are counted on from the previous record, so a
    /// table of a million rows reads in about a second.
    pub fn parse_csv(path: &Path, text: &str) -> Result<Table> {
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| Error::in_file(path, None, format!("cannot read the header row: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        if headers.is_empty() || headers.iter().all(|h| h.is_empty()) {
            return Err(Error::in_file(path, None, "the file is empty: expected a header row and data rows"));
        }
        check_unique(path, &headers)?;
        let mut lines = LineCounter::new(text);
        let mut fields: Vec<LargeStringBuilder> = headers.iter().map(|_| LargeStringBuilder::new()).collect();
        let mut row_lines = Vec::new();
        let mut record = csv::StringRecord::new();
        loop {
            match reader.read_record(&mut record) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    let line = e.position().map(|p| lines.line_of(p.byte()));
                    return Err(Error::in_file(path, line, format!("malformed CSV row: {e}")));
                }
            }
            if record.iter().all(str::is_empty) {
                continue;
            }
            let line = record.position().map_or(0, |p| lines.line_of(p.byte()));
            if record.len() != headers.len() {
                return Err(Error::in_file(
                    path,
                    Some(line),
                    format!(
                        "{} fields where the header has {} ({}): every row needs one value per column",
                        record.len(),
                        headers.len(),
                        header_text(&headers)
                    ),
                ));
            }
            for (column, field) in fields.iter_mut().zip(&record) {
                column.append_value(field);
            }
            row_lines.push(line);
        }
        if row_lines.is_empty() {
            return Err(Error::in_file(path, None, "the table has a header but no data rows"));
        }
        Ok(Table {
            path: path.to_path_buf(),
            headers,
            columns: fields.iter_mut().map(|f| Column::Fields(f.finish())).collect(),
            rows: Rows::Lines(row_lines),
        })
    }

    /// Read a Parquet table from `file`. `path` is only used in messages.
    pub fn read_parquet(path: &Path, file: File) -> Result<Table> {
        let bad = |e: &dyn fmt::Display| {
            Error::in_file(
                path,
                None,
                format!(
                    "cannot read it as a Parquet table ({e}); windload reads Parquet uncompressed or Snappy-compressed"
                ),
            )
        };
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| bad(&e))?;
        let headers: Vec<String> = builder.schema().fields().iter().map(|f| f.name().clone()).collect();
        if headers.is_empty() {
            return Err(Error::in_file(path, None, "the Parquet table has no columns"));
        }
        check_unique(path, &headers)?;
        let mut columns = vec![Vec::new(); headers.len()];
        let mut rows = 0;
        for batch in builder.build().map_err(|e| bad(&e))? {
            let batch = batch.map_err(|e| bad(&e))?;
            rows += batch.num_rows();
            for (column, array) in columns.iter_mut().zip(batch.columns()) {
                column.push(array.clone());
            }
        }
        if rows == 0 {
            return Err(Error::in_file(path, None, "the Parquet table has columns but no rows"));
        }
        Ok(Table {
            path: path.to_path_buf(),
            headers,
            columns: columns.into_iter().map(Column::Typed).collect(),
            rows: Rows::Counted(rows),
        })
    }

    /// Number of data rows. Reading refuses a table without rows, so there is no
    /// `is_empty`.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        match &self.rows {
            Rows::Lines(lines) => lines.len(),
            Rows::Counted(rows) => *rows,
        }
    }

    /// Where data row `row` (counted from 0) is in the file.
    pub fn at(&self, row: usize) -> At {
        match &self.rows {
            Rows::Lines(lines) => At::Line(lines[row]),
            Rows::Counted(_) => At::Row(row as u64 + 1),
        }
    }

    /// An input error about data row `row`, naming the file and where the row is in it.
    pub fn error(&self, row: usize, msg: impl fmt::Display) -> Error {
        self.at(row).error(&self.path, msg)
    }

    /// Whether the table has a column `name`.
    pub fn has_column(&self, name: &str) -> bool {
        self.headers.iter().any(|h| h == name)
    }

    /// Index of a required column.
    pub fn column_index(&self, name: &str) -> Result<usize> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            Error::in_file(
                &self.path,
                None,
                format!("missing column `{name}` ({})", header_text(&self.headers)),
            )
        })
    }

    /// Refuse columns outside `allowed` (a typo in a header must not be ignored).
    pub fn require_columns(&self, required: &[&str], optional: &[&str]) -> Result<()> {
        let known = || [required, optional].concat().join(", ");
        if let Some(name) = required.iter().find(|name| !self.has_column(name)) {
            return Err(Error::in_file(
                &self.path,
                None,
                format!(
                    "missing column `{name}`: the table needs {} ({})",
                    required.join(", "),
                    header_text(&self.headers)
                ),
            ));
        }
        for h in &self.headers {
            if !required.contains(&h.as_str()) && !optional.contains(&h.as_str()) {
                let what = if is_column_name(h) { format!("unknown column `{h}`") } else { "an unknown column".into() };
                return Err(Error::in_file(
                    &self.path,
                    None,
                    format!("{what}: the columns this table takes are {}", known()),
                ));
            }
        }
        Ok(())
    }

    /// A numeric column, every value finite: CSV fields that parse as numbers, or a
    /// Parquet column of Float64.
    pub fn numeric_column(&self, name: &str) -> Result<Vec<f64>> {
        self.typed(name, "Float64", parse_finite, |chunk| {
            let values = chunk.as_primitive_opt::<Float64Type>()?;
            Some(Box::new(values.iter().map(|v| v.map(|v| finite(v, v)))))
        })
    }

    /// A column of indices (matrix rows and columns): whole numbers counted from 0, in a
    /// Parquet table of any integer type.
    pub fn index_column(&self, name: &str) -> Result<Vec<usize>> {
        let not_whole = |shown: &dyn fmt::Display| format!("`{shown}` is not a whole number counted from 0");
        self.typed(
            name,
            "an integer type (Int8 to Int64 or UInt8 to UInt64)",
            |field| field.parse().map_err(|_| not_whole(&field)),
            |chunk| {
                Some(Box::new(integers(chunk)?.map(move |v| v.map(|v| usize::try_from(v).map_err(|_| not_whole(&v))))))
            },
        )
    }

    /// A column of names: CSV fields as they are, or a Parquet column of strings.
    pub fn text_column(&self, name: &str) -> Result<Vec<&str>> {
        self.typed(name, "a string type (Utf8, LargeUtf8 or Utf8View)", Ok, |chunk| -> Option<Values<'_, &str>> {
            if let Some(a) = chunk.as_string_opt::<i32>() {
                Some(Box::new(a.iter().map(|v| v.map(Ok))))
            } else if let Some(a) = chunk.as_string_opt::<i64>() {
                Some(Box::new(a.iter().map(|v| v.map(Ok))))
            } else {
                Some(Box::new(chunk.as_string_view_opt()?.iter().map(|v| v.map(Ok))))
            }
        })
    }

    /// Column `name` read as `T`: a CSV field through `field`, a Parquet column through
    /// `chunk` (`None` when the column's type is not `expected`). One reader for every type,
    /// so every table names a bad value, a null or a wrong type the same way.
    fn typed<'a, T>(
        &'a self,
        name: &str,
        expected: &str,
        field: impl Fn(&'a str) -> Result<T, String>,
        chunk: impl Fn(&'a dyn Array) -> Option<Values<'a, T>>,
    ) -> Result<Vec<T>> {
        let bad = |row: usize, msg: String| self.error(row, format!("column `{name}`: {msg}"));
        match &self.columns[self.column_index(name)?] {
            Column::Fields(fields) => {
                (0..fields.len()).map(|row| field(fields.value(row)).map_err(|m| bad(row, m))).collect()
            }
            Column::Typed(chunks) => {
                let mut out = Vec::with_capacity(self.len());
                for array in chunks {
                    let values = chunk(array.as_ref()).ok_or_else(|| {
                        Error::in_file(
                            &self.path,
                            None,
                            format!("column `{name}` has type {}; it must be {expected}", array.data_type()),
                        )
                    })?;
                    for value in values {
                        match value {
                            Some(Ok(v)) => out.push(v),
                            Some(Err(m)) => return Err(bad(out.len(), m)),
                            None => return Err(bad(out.len(), "no value (null); every row needs one".into())),
                        }
                    }
                }
                Ok(out)
            }
        }
    }
}

/// The values of an integer column of any width, widened (exactly) to `i128`; `None` when
/// `chunk` is not an integer column.
fn integers(chunk: &dyn Array) -> Option<Box<dyn Iterator<Item = Option<i128>> + '_>> {
    fn of<T: ArrowPrimitiveType>(chunk: &dyn Array) -> Box<dyn Iterator<Item = Option<i128>> + '_>
    where
        T::Native: Into<i128>,
    {
        Box::new(chunk.as_primitive::<T>().iter().map(|v| v.map(Into::into)))
    }
    Some(match chunk.data_type() {
        DataType::Int8 => of::<Int8Type>(chunk),
        DataType::Int16 => of::<Int16Type>(chunk),
        DataType::Int32 => of::<Int32Type>(chunk),
        DataType::Int64 => of::<Int64Type>(chunk),
        DataType::UInt8 => of::<UInt8Type>(chunk),
        DataType::UInt16 => of::<UInt16Type>(chunk),
        DataType::UInt32 => of::<UInt32Type>(chunk),
        DataType::UInt64 => of::<UInt64Type>(chunk),
        _ => return None,
    })
}

/// Line numbers of a text at the byte positions of its records, counted on from the
/// previous position: records come in order, so a whole file costs one pass over it
/// (counting from the start for every record made a large table quadratic).
struct LineCounter<'a> {
    text: &'a str,
    /// A byte offset at the start of a line, and that line's number (from 1).
    byte: usize,
    line: u64,
}

impl<'a> LineCounter<'a> {
    fn new(text: &'a str) -> LineCounter<'a> {
        LineCounter { text, byte: 0, line: 1 }
    }

    /// The line of the record whose position the csv crate gives as `byte`. The crate does
    /// not count comment lines, and its position may point at comment or blank lines before
    /// the record: they are skipped, so the line is the one an editor shows.
    fn line_of(&mut self, byte: u64) -> u64 {
        let bytes = self.text.as_bytes();
        let mut start = (byte as usize).min(bytes.len());
        loop {
            let end = bytes[start..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| start + i);
            let content = self.text[start..end].trim();
            if end >= bytes.len() || !(content.is_empty() || content.starts_with('#')) {
                break;
            }
            start = end + 1;
        }
        let newlines = |from: usize, to: usize| bytes[from..to].iter().filter(|&&b| b == b'\n').count() as u64;
        // Positions only increase; a position behind the last is counted back all the same.
        if start >= self.byte {
            self.line += newlines(self.byte, start);
        } else {
            self.line -= newlines(start, self.byte);
        }
        self.byte = start;
        self.line
    }
}

/// Parse one CSV field as a finite `f64`, or say what is wrong with it.
fn parse_finite(field: &str) -> Result<f64, String> {
    let v: f64 = field.parse().map_err(|_| format!("`{field}` is not a number"))?;
    finite(v, field)
}

/// `v` if it is finite; `shown` is how the value is written in the file.
fn finite(v: f64, shown: impl fmt::Display) -> Result<f64, String> {
    if v.is_finite() { Ok(v) } else { Err(format!("{shown} is not a finite number (NaN and infinities are refused)")) }
}

/// Check that an abscissa column is strictly increasing; name the first offending row.
/// `at` says where each value's row is in the file.
pub fn check_increasing(path: &Path, column: &str, values: &[f64], at: impl Fn(usize) -> At) -> Result<()> {
    for i in 1..values.len() {
        if values[i] <= values[i - 1] {
            let what = if values[i] == values[i - 1] { "repeats" } else { "decreases" };
            return Err(at(i).error(
                path,
                format!(
                    "column `{column}` {what}: {} after {} on {}; it must be strictly increasing",
                    values[i],
                    values[i - 1],
                    at(i - 1)
                ),
            ));
        }
    }
    Ok(())
}

/// Whether `name` reads as a column name: short, and of letters, digits and the few marks
/// names and units use. The first line of a file that is no table (`/etc/passwd`, a
/// binary) does not, and messages then do not quote it.
fn is_column_name(name: &str) -> bool {
    name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || " _-.()[]/%".contains(c))
}

/// The header for a message: `the header has: a, b, c` when it looks like a CSV header (a
/// few [`is_column_name`] names), else that the first line is not one, so that a message
/// never echoes a file's content.
pub fn header_text(headers: &[String]) -> String {
    if headers.len() <= 64 && headers.iter().all(|h| is_column_name(h)) {
        format!("the header has: {}", headers.join(", "))
    } else {
        "the first line is not a CSV header".into()
    }
}

/// A column named twice would be read from one of its copies and the other silently
/// ignored: refused, naming both positions.
fn check_unique(path: &Path, headers: &[String]) -> Result<()> {
    for (j, name) in headers.iter().enumerate() {
        if let Some(i) = headers[..j].iter().position(|h| h == name) {
            let what = if is_column_name(name) { format!("column `{name}`") } else { "a column".into() };
            return Err(Error::in_file(
                path,
                None,
                format!("the header names {what} twice (columns {} and {}); keep one", i + 1, j + 1),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> PathBuf {
        PathBuf::from("t.csv")
    }

    #[test]
    fn parses_comments_and_reports_lines() {
        let t = Table::parse_csv(&p(), "# c\nx,y\n1,2\n# mid\n3,oops\n").unwrap();
        assert_eq!(t.numeric_column("x").unwrap(), vec![1.0, 3.0]);
        let e = t.numeric_column("y").unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("oops"), "{e}");
    }

    #[test]
    fn refuses_nan_and_unknown_columns() {
        let t = Table::parse_csv(&p(), "x,y\n1,NaN\n").unwrap();
        assert!(t.numeric_column("y").unwrap_err().to_string().contains("NaN"));
        let e = t.require_columns(&["x"], &[]).unwrap_err().to_string();
        assert!(e.contains("unknown column `y`"), "{e}");
    }

    #[test]
    fn refuses_empty_and_ragged() {
        assert!(Table::parse_csv(&p(), "").is_err());
        assert!(Table::parse_csv(&p(), "x,y\n").unwrap_err().to_string().contains("no data rows"));
        let e = Table::parse_csv(&p(), "x,y\n1,2\n3\n").unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }

    #[test]
    fn increasing_check_names_the_line() {
        let e = check_increasing(&p(), "t_s", &[0.0, 1.0, 1.0], |i| At::Line(i as u64 + 2)).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("repeats") && e.contains("after 1 on line 3"), "{e}");
        let e = check_increasing(&p(), "t_s", &[0.0, -1.0], |i| At::Row(i as u64 + 1)).unwrap_err().to_string();
        assert!(e.contains("t.csv, row 2 of the table: column `t_s` decreases") && e.contains("on row 1 of"), "{e}");
    }

    #[test]
    fn lines_after_comments_blank_lines_and_quoted_newlines() {
        let text = "# a comment\n\nx,name\n1,\"two\nlines\"\n# mid\n   \n\n2,\"a, b\"\n3,c\n4,\"x\n\ny\"\n5,oops\n";
        let t = Table::parse_csv(&p(), text).unwrap();
        let lines: Vec<At> = (0..t.len()).map(|i| t.at(i)).collect();
        assert_eq!(lines, [4, 9, 10, 11, 14].map(At::Line));
        assert_eq!(t.text_column("name").unwrap(), ["two\nlines", "a, b", "c", "x\n\ny", "oops"]);
        assert_eq!(t.index_column("x").unwrap(), [1, 2, 3, 4, 5]);
        let e = t.numeric_column("name").unwrap_err().to_string();
        assert!(e.contains("t.csv, line 4: column `name`: `two\nlines` is not a number"), "{e}");
        // A ragged row after the same kinds of lines.
        let e = Table::parse_csv(&p(), &format!("{text}# end\n\n6\n")).unwrap_err().to_string();
        assert!(e.contains("t.csv, line 17: 1 fields where the header has 2"), "{e}");
    }

    #[test]
    fn lines_with_crlf_endings() {
        let t = Table::parse_csv(&p(), "# c\r\nx\r\n1\r\n\r\n# d\r\n2\r\n").unwrap();
        assert_eq!((t.at(0), t.at(1)), (At::Line(3), At::Line(6)));
    }

    /// `columns` written as a Parquet file (row groups of 1,000 rows) in a fresh folder.
    fn parquet(columns: Vec<(&str, ArrayRef)>) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        let batch = arrow_array::RecordBatch::try_from_iter(columns).unwrap();
        let props =
            parquet::file::properties::WriterProperties::builder().set_max_row_group_row_count(Some(1000)).build();
        let mut writer =
            parquet::arrow::ArrowWriter::try_new(File::create(&path).unwrap(), batch.schema(), Some(props)).unwrap();
        writer.write(&batch).unwrap();
        writer.close().unwrap();
        (dir, path)
    }

    fn read(path: &Path) -> Result<Table> {
        Table::read(path, |e| panic!("cannot open: {e}"))
    }

    #[test]
    fn parquet_columns_read_as_csv_fields_do() {
        use arrow_array::{Float64Array, Int32Array, StringArray, UInt8Array};
        use std::sync::Arc;
        let (_dir, path) = parquet(vec![
            ("t_s", Arc::new(Float64Array::from(vec![0.0, 0.1, 0.2])) as ArrayRef),
            ("matrix", Arc::new(StringArray::from(vec!["A", "B", "C"]))),
            ("row", Arc::new(Int32Array::from(vec![0, 7, 2]))),
            ("col", Arc::new(UInt8Array::from(vec![1, 0, 255]))),
        ]);
        let t = read(&path).unwrap();
        assert_eq!((t.headers.join(","), t.len(), t.at(2)), ("t_s,matrix,row,col".into(), 3, At::Row(3)));
        assert_eq!(t.numeric_column("t_s").unwrap(), [0.0, 0.1, 0.2]);
        assert_eq!(t.text_column("matrix").unwrap(), ["A", "B", "C"]);
        assert_eq!(t.index_column("row").unwrap(), [0, 7, 2]);
        assert_eq!(t.index_column("col").unwrap(), [1, 0, 255]);
        let e = t.numeric_column("matrix").unwrap_err().to_string();
        assert!(e.ends_with("t.parquet: column `matrix` has type Utf8; it must be Float64"), "{e}");
        let e = t.index_column("t_s").unwrap_err().to_string();
        assert!(e.contains("column `t_s` has type Float64; it must be an integer type"), "{e}");
        let e = t.text_column("row").unwrap_err().to_string();
        assert!(e.contains("column `row` has type Int32; it must be a string type (Utf8, "), "{e}");
    }

    #[test]
    fn parquet_rows_are_named_across_row_groups() {
        use arrow_array::{Float64Array, Int64Array, StringArray};
        use std::sync::Arc;
        let mut values: Vec<Option<f64>> = (0..3000).map(|i| Some(i as f64)).collect();
        values[2499] = None;
        let mut rows: Vec<i64> = vec![0; 3000];
        rows[1700] = -1;
        let mut x: Vec<f64> = vec![1.0; 3000];
        x[2999] = f64::NAN;
        let (_dir, path) = parquet(vec![
            ("value", Arc::new(Float64Array::from(values)) as ArrayRef),
            ("row", Arc::new(Int64Array::from(rows))),
            ("x", Arc::new(Float64Array::from(x))),
            ("name", Arc::new(StringArray::from(vec![Some("A"); 3000]))),
        ]);
        let t = read(&path).unwrap();
        let e = t.numeric_column("value").unwrap_err().to_string();
        assert!(e.contains("t.parquet, row 2500 of the table: column `value`: no value (null)"), "{e}");
        let e = t.index_column("row").unwrap_err().to_string();
        assert!(e.contains("row 1701 of the table: column `row`: `-1` is not a whole number counted from 0"), "{e}");
        let e = t.numeric_column("x").unwrap_err().to_string();
        assert!(e.contains("row 3000 of the table: column `x`: NaN is not a finite number"), "{e}");
        assert_eq!(t.text_column("name").unwrap().len(), 3000);
    }

    #[test]
    fn a_parquet_name_on_other_bytes_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        std::fs::write(&path, "t_s,altitude_m\n0,0\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("t.parquet: cannot read it as a Parquet table"), "{e}");
        // The extension picks the reader, in any case.
        let csv = dir.path().join("t.CSV");
        std::fs::write(&csv, "t_s\n1\n").unwrap();
        assert_eq!(read(&csv).unwrap().numeric_column("t_s").unwrap(), [1.0]);
    }
}
