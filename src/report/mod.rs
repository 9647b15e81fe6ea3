//! Output: CSV tables and time series, JSON, and aligned text tables.
//! Files are written whole to a temporary name and renamed, so a failed run leaves no
//! half-written file behind.

pub mod figures;
pub mod viewer;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// An output directory.
#[derive(Debug, Clone)]
pub struct OutDir {
    pub path: PathBuf,
}

impl OutDir {
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if path.exists() && !path.is_dir() {
            return Err(Error::file(
                &path,
                "output path exists and is not a directory",
            ));
        }
        std::fs::create_dir_all(&path)
            .map_err(|e| Error::file(&path, format!("cannot create output directory: {e}")))?;
        Ok(OutDir { path })
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `bytes` to `name` atomically (temporary file, then rename).
    pub fn write_bytes(&self, name: &str, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.join(name), bytes)
    }

    pub fn write_text(&self, name: &str, text: &str) -> Result<()> {
        self.write_bytes(name, text.as_bytes())
    }

    /// A CSV file with one header line and rows of numbers.
    pub fn write_csv(
        &self,
        name: &str,
        header: &[&str],
        rows: impl IntoIterator<Item = Vec<f64>>,
    ) -> Result<()> {
        self.write_csv_strings(
            name,
            header,
            rows.into_iter()
                .map(|r| r.iter().map(|v| format_number(*v)).collect()),
        )
    }

    /// A CSV file whose cells are already strings.
    pub fn write_csv_strings(
        &self,
        name: &str,
        header: &[&str],
        rows: impl IntoIterator<Item = Vec<String>>,
    ) -> Result<()> {
        let mut w = csv::Writer::from_writer(vec![]);
        let err = |e: csv::Error| Error::file(self.join(name), e.to_string());
        w.write_record(header).map_err(err)?;
        for r in rows {
            w.write_record(&r).map_err(err)?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| Error::file(self.join(name), e.to_string()))?;
        self.write_bytes(name, &bytes)
    }

    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<()> {
        let text = serde_json::to_string_pretty(value).map_err(|e| Error::Other(e.to_string()))?;
        self.write_text(name, &text)
    }
}

pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    std::fs::write(&tmp, bytes).map_err(|e| Error::file(path, format!("cannot write: {e}")))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot write: {e}"))
    })
}

/// Shortest round-trip text of a number (CSV/JSON cells).
pub fn format_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        "nan".into()
    }
}

/// A text table with aligned columns.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(header: &[&str]) -> Self {
        Table {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: vec![],
        }
    }
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }
    pub fn render(&self) -> String {
        let n = self.header.len();
        let mut w = vec![0; n];
        for r in std::iter::once(&self.header).chain(&self.rows) {
            for (i, c) in r.iter().enumerate().take(n) {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let line = |r: &Vec<String>| {
            r.iter()
                .enumerate()
                .map(|(i, c)| {
                    // numbers right-aligned, text left-aligned
                    let numeric = c
                        .trim_start_matches(['-', '+', 'x'])
                        .starts_with(|ch: char| ch.is_ascii_digit());
                    if numeric {
                        format!("{:>width$}", c, width = w[i.min(n - 1)])
                    } else {
                        format!("{:<width$}", c, width = w[i.min(n - 1)])
                    }
                })
                .collect::<Vec<_>>()
                .join("  ")
        };
        let mut out = line(&self.header);
        out.push('\n');
        out.push_str(
            &w.iter()
                .map(|k| "-".repeat(*k))
                .collect::<Vec<_>>()
                .join("  "),
        );
        out.push('\n');
        for r in &self.rows {
            out.push_str(line(r).trim_end());
            out.push('\n');
        }
        out
    }
}

/// Relative error (a − b)/|b|.
pub fn rel_err(a: f64, b: f64) -> f64 {
    (a - b) / b.abs()
}
