//! Output: CSV tables and time series, JSON, and aligned text tables.
//!
//! A command's `--out DIR` is written into a fresh staging directory `DIR.partial` beside it,
//! locked while the command runs (a second command into the same DIR is refused, naming the
//! lock), and renamed to DIR only when the command has finished: a killed run leaves DIR as it
//! was (and its partial outputs, with a checkpoint where it wrote one, in `DIR.partial`). Every
//! file is written whole to a temporary name and renamed, so no half-written file is left
//! behind. Every output directory carries `manifest.json`: `"incomplete"` while the command
//! runs, then `"complete"` (or `"failed"`) with exactly the files of this command.
//! Directories that several commands share (an ensemble's, which holds its shards) are written
//! in place instead.

pub mod figures;
pub mod viewer;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// An output directory.
#[derive(Debug, Clone)]
pub struct OutDir {
    /// Where the files go now: the staging directory, or the directory itself (in place).
    pub path: PathBuf,
    /// The directory a staged command publishes to when it finishes.
    publish_to: Option<PathBuf>,
    /// When this command opened it (in place: files modified since are this command's).
    opened: std::time::SystemTime,
    /// The staging directory's lock, held while the command runs.
    _lock: Option<std::sync::Arc<std::fs::File>>,
}

/// The lock file inside a staging directory.
pub const LOCK: &str = ".lock";
/// Files of a staging directory that are not outputs.
const NOT_OUTPUTS: [&str; 3] = [MANIFEST, LOCK, crate::report::CHECKPOINT];
/// A checkpoint of a run, in its staging directory.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// The staging directory of output directory `path`: `path.partial` beside it.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| std::ffi::OsString::from("out"));
    name.push(".partial");
    path.with_file_name(name)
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

/// Writes the final manifest of every directory this command opened, and publishes the staged
/// ones.
pub fn finish_outputs(status: OutputStatus) -> Result<()> {
    let dirs = OPEN.with(|o| std::mem::take(&mut *o.borrow_mut()));
    for d in dirs {
        d.write_manifest(status)?;
        d.publish()?;
    }
    Ok(())
}

/// Leaves every directory this command opened as it is (a run stopped to be resumed: its
/// staging directory keeps the partial outputs and the checkpoint, the published directory
/// what it had).
pub fn abandon_outputs() {
    OPEN.with(|o| o.borrow_mut().clear());
}

/// A command that failed before its outputs were whole: its staging directories go (but one
/// holding a checkpoint, which a resumption needs), the published directories keep what they
/// had; a directory written in place gets a `failed` manifest.
pub fn discard_outputs() -> Result<()> {
    let dirs = OPEN.with(|o| std::mem::take(&mut *o.borrow_mut()));
    for d in dirs {
        match &d.publish_to {
            None => d.write_manifest(OutputStatus::Failed)?,
            Some(_) if d.path.join(CHECKPOINT).exists() => {}
            Some(_) => {
                let _ = std::fs::remove_dir_all(&d.path);
            }
        }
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

    /// A fresh output directory for `path`, staged (see the module's text).
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        Self::staged(path.as_ref(), false)
    }

    /// The staging directory of `path` as a stopped run left it (to resume that run).
    pub fn resume(path: impl AsRef<Path>) -> Result<Self> {
        Self::staged(path.as_ref(), true)
    }

    fn staged(path: &Path, keep: bool) -> Result<Self> {
        let path = path.to_path_buf();
        if path.exists() && !path.is_dir() {
            return Err(Error::file(
                &path,
                "output path exists and is not a directory",
            ));
        }
        let staging = partial_path(&path);
        if keep && !staging.is_dir() {
            return Err(Error::file(
                &staging,
                "no stopped run to resume here (no staging directory)",
            ));
        }
        std::fs::create_dir_all(&staging)
            .map_err(|e| Error::file(&staging, format!("cannot create output directory: {e}")))?;
        let lock = lock_dir(&staging, &path)?;
        if !keep {
            clear_dir(&staging)?;
        }
        let dir = OutDir {
            path: staging,
            publish_to: Some(path),
            opened: std::time::SystemTime::now(),
            _lock: Some(std::sync::Arc::new(lock)),
        };
        dir.write_manifest(OutputStatus::Incomplete)?;
        OPEN.with(|o| o.borrow_mut().push(dir.clone()));
        Ok(dir)
    }

    /// An output directory written in place (one that several commands share).
    pub fn in_place(path: impl AsRef<Path>) -> Result<Self> {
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
            publish_to: None,
            opened: std::time::SystemTime::now(),
            _lock: None,
        };
        dir.write_manifest(OutputStatus::Incomplete)?;
        OPEN.with(|o| o.borrow_mut().push(dir.clone()));
        Ok(dir)
    }

    /// A staged directory goes to its place: the old directory there (a former run's) is
    /// replaced whole.
    fn publish(&self) -> Result<()> {
        let Some(target) = &self.publish_to else {
            return Ok(());
        };
        let err =
            |e: std::io::Error| Error::file(target, format!("cannot publish the outputs: {e}"));
        let _ = std::fs::remove_file(self.path.join(CHECKPOINT));
        let _ = std::fs::remove_file(self.path.join(LOCK));
        if target.exists() {
            let mut old = target.as_os_str().to_os_string();
            old.push(format!(".old-{}", std::process::id()));
            let old = PathBuf::from(old);
            std::fs::rename(target, &old).map_err(err)?;
            std::fs::rename(&self.path, target).map_err(err)?;
            std::fs::remove_dir_all(&old).map_err(err)?;
        } else {
            std::fs::rename(&self.path, target).map_err(err)?;
        }
        Ok(())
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

    /// The files of this command (sorted), the manifest aside: every output of a staged
    /// directory (fresh when the command began), the files written since it opened in place.
    fn files_of_this_run(&self) -> Vec<String> {
        let staged = self.publish_to.is_some();
        let mut v: Vec<String> = std::fs::read_dir(&self.path)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter(|e| {
                staged
                    || e.metadata()
                        .and_then(|m| m.modified())
                        .is_ok_and(|t| t >= self.opened)
            })
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|n| !NOT_OUTPUTS.contains(&n.as_str()) && !n.ends_with(".tmp"))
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

    /// The stream of `name` a stopped run left, cut back to `bytes` (see [`CsvStream::resume`]).
    pub fn resume_csv(&self, name: &str, bytes: u64) -> Result<CsvStream> {
        CsvStream::resume(self.join(name), bytes)
    }

    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<()> {
        let text = serde_json::to_string_pretty(value).map_err(|e| Error::Other(e.to_string()))?;
        self.write_text(name, &text)
    }
}

/// Takes the lock of staging directory `staging` (for output directory `path`), or says who
/// holds it.
fn lock_dir(staging: &Path, path: &Path) -> Result<std::fs::File> {
    let lp = staging.join(LOCK);
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lp)
        .map_err(|e| Error::file(&lp, format!("cannot create the lock: {e}")))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::file(
            path,
            format!(
                "another wingstrike command is writing this output directory (it holds the lock {}): wait for it, or choose another --out",
                lp.display()
            ),
        )),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(Error::file(&lp, format!("cannot take the lock: {e}")))
        }
    }
}

/// Removes every entry of a staging directory but its lock (a fresh command's start).
fn clear_dir(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::file(dir, e.to_string()))?;
    for e in entries.flatten() {
        if e.file_name() == LOCK {
            continue;
        }
        let p = e.path();
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| Error::file(&p, format!("cannot clear the staging directory: {e}")))?;
    }
    Ok(())
}

/// Where a run's rows go as they are made (a streamed time series).
pub trait RowSink: Send {
    fn push(&mut self, row: &[f64]) -> Result<()>;
    /// The last row is in: make the output final.
    fn finish(&mut self) -> Result<()>;
    /// Everything pushed so far is on the disk: its length [bytes] (a checkpoint's mark). A
    /// sink that cannot say refuses a checkpoint.
    fn sync(&mut self) -> Result<u64> {
        Err(Error::Other(
            "this time-series sink cannot be checkpointed".into(),
        ))
    }
    /// The run stops to be resumed: keep what was written (a file sink leaves its partial file).
    fn keep_for_resume(&mut self) {}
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
    /// The stream a stopped run left, cut back to the `bytes` its checkpoint counted, to go on.
    pub fn resume(path: PathBuf, bytes: u64) -> Result<Self> {
        use std::io::{Seek, SeekFrom};
        let tmp = tmp_path(&path);
        let err =
            |e: std::io::Error| Error::file(&tmp, format!("cannot resume the time series: {e}"));
        // stopped after the stream was finished (renamed into place) but before the outputs
        // were published: take it back
        if !tmp.exists() && path.exists() {
            std::fs::rename(&path, &tmp).map_err(err)?;
        }
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(&tmp)
            .map_err(err)?;
        let len = f.metadata().map_err(err)?.len();
        if len < bytes {
            return Err(Error::file(
                &tmp,
                format!("the time series has {len} bytes, fewer than the {bytes} its checkpoint counted"),
            ));
        }
        f.set_len(bytes).map_err(err)?;
        f.seek(SeekFrom::End(0)).map_err(err)?;
        Ok(CsvStream {
            path,
            tmp,
            w: Some(std::io::BufWriter::with_capacity(1 << 16, f)),
            line: String::new(),
        })
    }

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

impl CsvStream {
    /// Closes the stream keeping its temporary file (a run stopped to be resumed).
    pub fn keep_for_resume(&mut self) {
        use std::io::Write;
        if let Some(mut w) = self.w.take() {
            let _ = w.flush();
        }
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

    fn sync(&mut self) -> Result<u64> {
        use std::io::{Seek, Write};
        let w = self
            .w
            .as_mut()
            .ok_or_else(|| Error::file(&self.path, "synced after a failed write"))?;
        let r = w.flush().and_then(|_| {
            let f = w.get_mut();
            f.sync_data()?;
            f.stream_position()
        });
        r.map_err(|e| Error::file(&self.path, format!("cannot write: {e}")))
    }

    fn keep_for_resume(&mut self) {
        CsvStream::keep_for_resume(self)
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

/// [`write_atomic`], the data synced to the disk before the rename (a checkpoint must be whole
/// whenever it is there).
pub fn write_atomic_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = tmp_path(path);
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    let done = written.and_then(|_| std::fs::rename(&tmp, path));
    done.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot write: {e}"))
    })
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
