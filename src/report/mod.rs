//! Output: CSV tables and time series, JSON, and aligned text tables.
//! Files are written whole to a temporary name and renamed, so a failed run leaves no
//! half-written file behind. Every output directory carries `manifest.json`, written first as
//! `"status": "incomplete"` and last as `"complete"` (or `"failed"`) with the files of this run:
//! a killed run, or one that wrote into a directory holding an older run, is marked.

pub mod figures;
pub mod viewer;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// An output directory.
#[derive(Debug, Clone)]
pub struct OutDir {
    pub path: PathBuf,
    /// When this run opened it: files modified since are this run's (for the manifest).
    opened: std::time::SystemTime,
}

/// Name of the manifest in every output directory.
pub const MANIFEST: &str = "manifest.json";

/// How the run that wrote a directory ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputStatus {
    Incomplete,
    Complete,
    Failed,
}

#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    pub status: OutputStatus,
    pub wingstrike: String,
    pub files: Vec<String>,
}

thread_local! {
    /// The output directories opened by this command, finished by [`finish_outputs`].
    static OPEN: std::cell::RefCell<Vec<OutDir>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Writes the final manifest of every directory this command opened.
pub fn finish_outputs(status: OutputStatus) -> Result<()> {
    let dirs = OPEN.with(|o| std::mem::take(&mut *o.borrow_mut()));
    for d in dirs {
        d.write_manifest(status)?;
    }
    Ok(())
}

/// The manifest of a directory, if it has one.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>> {
    let p = dir.join(MANIFEST);
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::file(&p, e.to_string()))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::file(&p, format!("not a manifest: {e}")))
}

impl OutDir {
    /// Finds `--out` problems before a long run: a path that is a file, or whose nearest
    /// existing ancestor is not a writable directory.
    pub fn check(path: &Path) -> Result<()> {
        if path.exists() {
            if !path.is_dir() {
                return Err(Error::file(
                    path,
                    "output path exists and is not a directory",
                ));
            }
            return Ok(());
        }
        let mut a = path.parent();
        while let Some(p) = a {
            if p.as_os_str().is_empty() || p.exists() {
                let p = if p.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    p
                };
                let writable =
                    p.is_dir() && std::fs::metadata(p).is_ok_and(|m| !m.permissions().readonly());
                if !writable {
                    return Err(Error::file(
                        path,
                        format!("cannot create the output directory under {}", p.display()),
                    ));
                }
                return Ok(());
            }
            a = p.parent();
        }
        Ok(())
    }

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
        let dir = OutDir {
            path,
            // a little earlier than now: file times may be coarser than the clock
            opened: std::time::SystemTime::now() - std::time::Duration::from_secs(1),
        };
        dir.write_manifest(OutputStatus::Incomplete)?;
        OPEN.with(|o| o.borrow_mut().push(dir.clone()));
        Ok(dir)
    }

    fn write_manifest(&self, status: OutputStatus) -> Result<()> {
        let m = Manifest {
            status,
            wingstrike: env!("CARGO_PKG_VERSION").to_string(),
            files: self.files_of_this_run(),
        };
        let text = serde_json::to_string_pretty(&m).map_err(|e| Error::Other(e.to_string()))?;
        write_atomic(&self.join(MANIFEST), text.as_bytes())
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `bytes` to `name` atomically (temporary file, then rename).
    pub fn write_bytes(&self, name: &str, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.join(name), bytes)
    }

    /// The files of the directory written since it was opened (sorted), the manifest aside.
    fn files_of_this_run(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.path)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| {
                e.metadata()
                    .and_then(|m| m.modified())
                    .is_ok_and(|t| t >= self.opened)
            })
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|n| n != MANIFEST)
            .collect();
        v.sort();
        v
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

    /// A CSV file of numbers streamed row by row (see [`CsvStream`]).
    pub fn stream_csv(&self, name: &str, header: &[String]) -> Result<CsvStream> {
        CsvStream::create(self.join(name), header)
    }

    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<()> {
        let text = serde_json::to_string_pretty(value).map_err(|e| Error::Other(e.to_string()))?;
        self.write_text(name, &text)
    }
}

/// Where a run's rows go as they are made (a streamed time series).
pub trait RowSink: Send {
    fn push(&mut self, row: &[f64]) -> Result<()>;
    /// The last row is in: make the output final.
    fn finish(&mut self) -> Result<()>;
}

/// A CSV file written row by row into a temporary file beside it, renamed into place by
/// `finish`; dropped unfinished (or after a write error) it leaves no file behind.
pub struct CsvStream {
    path: PathBuf,
    tmp: PathBuf,
    w: Option<std::io::BufWriter<std::fs::File>>,
    line: String,
}

impl CsvStream {
    fn create(path: PathBuf, header: &[String]) -> Result<Self> {
        let tmp = tmp_path(&path);
        let f = std::fs::File::create(&tmp)
            .map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
        let mut s = CsvStream {
            path,
            tmp,
            w: Some(std::io::BufWriter::with_capacity(1 << 16, f)),
            line: String::new(),
        };
        // the header through the csv writer, which quotes a name that needs it
        let mut h = csv::Writer::from_writer(vec![]);
        h.write_record(header)
            .map_err(|e| Error::file(&s.path, e.to_string()))?;
        let bytes = h
            .into_inner()
            .map_err(|e| Error::file(&s.path, e.to_string()))?;
        let text = String::from_utf8_lossy(&bytes);
        s.write_line(text.trim_end())?;
        Ok(s)
    }

    fn write_line(&mut self, line: &str) -> Result<()> {
        use std::io::Write;
        let w = self
            .w
            .as_mut()
            .ok_or_else(|| Error::file(&self.path, "written after a failed write"))?;
        let r = w
            .write_all(line.as_bytes())
            .and_then(|_| w.write_all(b"\n"));
        r.map_err(|e| {
            self.abandon();
            Error::file(&self.path, format!("cannot write: {e}"))
        })
    }

    fn abandon(&mut self) {
        self.w = None;
        let _ = std::fs::remove_file(&self.tmp);
    }
}

impl RowSink for CsvStream {
    fn push(&mut self, row: &[f64]) -> Result<()> {
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&format_number(*v));
        }
        let r = self.write_line(&line);
        self.line = line;
        r
    }

    fn finish(&mut self) -> Result<()> {
        use std::io::Write;
        let Some(w) = self.w.take() else {
            return Err(Error::file(&self.path, "finished after a failed write"));
        };
        let done = w
            .into_inner()
            .map_err(|e| e.into_error())
            .and_then(|mut f| f.flush().and_then(|_| f.sync_data()))
            .and_then(|_| std::fs::rename(&self.tmp, &self.path));
        done.map_err(|e| {
            let _ = std::fs::remove_file(&self.tmp);
            Error::file(&self.path, format!("cannot write: {e}"))
        })
    }
}

impl Drop for CsvStream {
    fn drop(&mut self) {
        if self.w.is_some() {
            self.abandon();
        }
    }
}

fn tmp_path(path: &Path) -> PathBuf {
    path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ))
}

pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = tmp_path(path);
    std::fs::write(&tmp, bytes).map_err(|e| {
        // a full disk leaves a partial temporary file: remove it
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot write: {e}"))
    })?;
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
