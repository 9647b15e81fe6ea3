//! Checkpoints of a scene run: the sandbox's data (everything that evolves, the Rapier world
//! included) with what made it (the scene's text, the content hashes of every file it names,
//! the version), written atomically. A run resumed from one ends with the same bytes as the run
//! that was never stopped.
//!
//! File layout: the magic `WSCKPT`, the format version (u16), the SHA-256 of the payload, then
//! the payload (postcard): [`CheckpointMeta`] and [`SandboxData`].

use super::model::SandboxModel;
use super::run::{Sandbox, SandboxData};
use super::scene::Scene;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const MAGIC: &[u8; 6] = b"WSCKPT";
/// The checkpoint format; a checkpoint of another format is refused (4: each strike's own
/// energy balance; 3: the line contact's pairs and results in the sandbox data).
pub const FORMAT: u16 = 4;

/// A file a run read, and its content hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputHash {
    pub path: PathBuf,
    pub sha256: String,
}

/// How a scene run was asked for (so that its resumption writes the same outputs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// Also write the HTML viewer.
    pub view: bool,
    /// Wall time between checkpoints [s] (None: only when stopped by a signal).
    pub checkpoint_every_s: Option<f64>,
}

/// What a checkpoint says of the run it was taken from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub wingstrike: String,
    pub scene_source: String,
    pub scene_text: String,
    pub scene_dir: PathBuf,
    pub scene_file: Option<PathBuf>,
    /// Every file the scene names (the scene's own file first when there is one).
    pub inputs: Vec<InputHash>,
    pub options: RunOptions,
    /// Bytes of the streamed time series written up to the checkpoint (None: not streamed).
    pub timeseries_bytes: Option<u64>,
    pub steps_done: usize,
    pub t: f64,
}

/// SHA-256 of `bytes` in hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The content hash of every file the scene read.
pub fn input_hashes(scene: &Scene) -> Result<Vec<InputHash>> {
    scene
        .input_files()
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p)
                .map_err(|e| Error::file(&p, format!("cannot read to hash it: {e}")))?;
            Ok(InputHash {
                sha256: sha256_hex(&bytes),
                path: std::path::absolute(&p).unwrap_or(p),
            })
        })
        .collect()
}

impl CheckpointMeta {
    /// The meta of sandbox `sb` now.
    pub fn of(sb: &Sandbox, options: RunOptions, timeseries_bytes: Option<u64>) -> Result<Self> {
        let sc = sb.scene();
        Ok(CheckpointMeta {
            wingstrike: env!("CARGO_PKG_VERSION").to_string(),
            scene_source: sc.source.clone(),
            scene_text: sc.text.clone(),
            scene_dir: sc.dir.clone(),
            scene_file: sc.file.clone(),
            inputs: input_hashes(sc)?,
            options,
            timeseries_bytes,
            steps_done: sb.data.steps_done,
            t: sb.data.t,
        })
    }

    /// Refuses a checkpoint of another version, or one whose inputs have changed since (naming
    /// what changed).
    pub fn check(&self, path: &Path) -> Result<()> {
        let now = env!("CARGO_PKG_VERSION");
        if self.wingstrike != now {
            return Err(Error::file(
                path,
                format!(
                    "this checkpoint was written by wingstrike {} and cannot be resumed by {now}: run the scene again",
                    self.wingstrike
                ),
            ));
        }
        for input in &self.inputs {
            let bytes = std::fs::read(&input.path).map_err(|e| {
                Error::file(
                    path,
                    format!(
                        "the run read {}, which cannot be read now ({e}): restore it or run the scene again",
                        input.path.display()
                    ),
                )
            })?;
            if sha256_hex(&bytes) != input.sha256 {
                return Err(Error::file(
                    path,
                    format!(
                        "{} has changed since the checkpoint was taken (its content hash differs): a resumed run would not be the run that was stopped; restore the file or run the scene again",
                        input.path.display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The scene of the run, read again from the checkpoint's text (its files checked).
    pub fn scene(&self) -> Result<Scene> {
        let mut s =
            Scene::from_str_in(&self.scene_text, &self.scene_source, self.scene_dir.clone())?;
        s.file = self.scene_file.clone();
        Ok(s)
    }
}

/// Writes a checkpoint of `sb` to `path` atomically (temporary file, synced, renamed).
pub fn save(path: &Path, meta: &CheckpointMeta, sb: &Sandbox) -> Result<()> {
    let payload = postcard::to_allocvec(&(meta, &sb.data))
        .map_err(|e| Error::file(path, format!("cannot encode the checkpoint: {e}")))?;
    let mut bytes = Vec::with_capacity(payload.len() + 40);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT.to_le_bytes());
    bytes.extend_from_slice(&Sha256::digest(&payload));
    bytes.extend_from_slice(&payload);
    crate::report::write_atomic_synced(path, &bytes)
}

/// Reads a checkpoint: its meta and the sandbox data (refusing a damaged or foreign file).
pub fn load(path: &Path) -> Result<(CheckpointMeta, SandboxData)> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    let bad = |why: &str| Error::file(path, format!("not a wingstrike checkpoint: {why}"));
    if bytes.len() < 40 || &bytes[..6] != MAGIC {
        return Err(bad("no checkpoint header"));
    }
    let format = u16::from_le_bytes([bytes[6], bytes[7]]);
    if format != FORMAT {
        return Err(Error::file(
            path,
            format!("checkpoint format {format}, this wingstrike reads format {FORMAT}: run the scene again"),
        ));
    }
    let (digest, payload) = bytes[8..].split_at(32);
    if Sha256::digest(payload).as_slice() != digest {
        return Err(bad(
            "its content does not match its checksum (a damaged file)",
        ));
    }
    let (meta, data): (CheckpointMeta, SandboxData) =
        postcard::from_bytes(payload).map_err(|e| bad(&format!("cannot decode ({e})")))?;
    Ok((meta, data))
}

/// A sandbox resumed from a checkpoint: the model compiled again from the checkpoint's scene,
/// the data restored (and checked against the model).
pub fn restore(path: &Path, meta: &CheckpointMeta, data: SandboxData) -> Result<Sandbox> {
    meta.check(path)?;
    let model = Arc::new(SandboxModel::compile(meta.scene()?)?);
    let fits = data.world.handles.len() == model.world.obstacles.len()
        && data.world.groups.len() == model.world.groups.len()
        && model.form.accepts(&data.wing).is_ok();
    if !fits {
        return Err(Error::file(
            path,
            "the checkpoint does not fit its scene (another wing or other obstacles)",
        ));
    }
    Ok(Sandbox::from_parts(model, data))
}
