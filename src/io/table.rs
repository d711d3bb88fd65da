//! Numeric CSV tables: append-only writing that a resumed run cuts back to its checkpointed
//! length, and typed reading (serde rows through the `csv` crate, by column name).

use crate::error::Error;
use serde::de::DeserializeOwned;
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

/// An append-only CSV table of numbers that can be cut back to a checkpointed length.
pub struct Table {
    w: csv::Writer<File>,
    path: PathBuf,
}

impl Table {
    /// Open `path`: fresh (truncated, header written) or resumed (cut back to `len` bytes).
    pub fn open(path: PathBuf, columns: &[&str], fresh: bool, len: u64) -> Result<Self, Error> {
        let file = open_at(&path, fresh, len)?;
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(file);
        if fresh {
            w.write_record(columns).map_err(|e| csv_err(&path, e))?;
        }
        Ok(Self { w, path })
    }

    /// One row, numbers in shortest round-trip form.
    pub fn row(&mut self, values: &[f64]) -> Result<(), Error> {
        self.w
            .write_record(values.iter().map(|v| format!("{v:e}")))
            .map_err(|e| csv_err(&self.path, e))
    }

    /// Flush and sync to disk (a checkpoint that records the length must never point past
    /// what a crash leaves), and return the file length.
    pub fn flush(&mut self) -> Result<u64, Error> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))?;
        let f = self.w.get_ref();
        f.sync_data().map_err(|e| Error::io(&self.path, e))?;
        Ok(f.metadata().map_err(|e| Error::io(&self.path, e))?.len())
    }
}

/// Open for appending: fresh files are truncated, resumed ones cut back to `len` bytes. A
/// resumed file shorter than `len` (cut, deleted, or lost in a crash) is refused: padding it
/// would fill the gap with NUL bytes.
pub fn open_at(path: &Path, fresh: bool, len: u64) -> Result<File, Error> {
    if !fresh {
        let have = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        if have < len {
            return Err(Error::Format {
                path: path.display().to_string(),
                what: format!(
                    "holds {have} bytes, fewer than the {len} its checkpoint recorded (cut or \
                     lost); delete the run directory to start it again"
                ),
            });
        }
    }
    let mut f = OpenOptions::new()
        .create(true)
        .write(true)
        .truncate(fresh)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    if !fresh {
        f.set_len(len).map_err(|e| Error::io(path, e))?;
    }
    std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map_err(|e| Error::io(path, e))?;
    Ok(f)
}

pub fn csv_err(path: &Path, e: csv::Error) -> Error {
    Error::Format { path: path.display().to_string(), what: e.to_string() }
}

/// Every row of the CSV file `path` as a `T`, matched by column name (extra columns are
/// ignored, so a reader names only the columns it needs).
pub fn read_rows<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, Error> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    read_rows_from(file, path)
}

/// [`read_rows`] from any reader (a decompressed file), `path` naming it in errors.
pub fn read_rows_from<T: DeserializeOwned>(
    r: impl std::io::Read,
    path: &Path,
) -> Result<Vec<T>, Error> {
    csv::Reader::from_reader(r)
        .deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(|e| csv_err(path, e))
}

/// A shear run's time series in its directory (columns: `run::SERIES_COLUMNS`).
pub const SERIES: &str = "timeseries.csv";

/// One row of a shear run's `timeseries.csv` as read back for figures and P(sigma): the
/// columns named here (the file has more; see `run::SERIES_COLUMNS`).
#[derive(Clone, Copy, Debug, serde::Deserialize)]
pub struct SeriesRow {
    pub strain: f64,
    pub sigma_el: f64,
    pub z: f64,
}

/// The series of the run directory `dir`: `timeseries.csv`, or else `timeseries.csv.gz` (the
/// gzipped form committed for finished campaign tasks, which may keep only the columns of
/// [`SeriesRow`]).
/// Whether `dir` holds a time series, plain or gzipped, for [`read_series`].
pub fn has_series(dir: &Path) -> bool {
    dir.join(SERIES).exists() || dir.join(format!("{}.gz", SERIES)).exists()
}

pub fn read_series(dir: &Path) -> Result<Vec<SeriesRow>, Error> {
    let plain = dir.join(SERIES);
    if plain.exists() {
        return read_rows(&plain);
    }
    let gz = dir.join(format!("{}.gz", SERIES));
    let file = File::open(&gz).map_err(|_| Error::Format {
        path: plain.display().to_string(),
        what: "missing (and no timeseries.csv.gz beside it)".into(),
    })?;
    read_rows_from(flate2::read::GzDecoder::new(file), &gz)
}
