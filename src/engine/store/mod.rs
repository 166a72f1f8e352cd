//! The content-addressed store: one immutable object per finished stage, mid-stage
//! checkpoints, and failure records.
//!
//! Layout under the root:
//!
//!     objects/<first 2 hex>/<key>/manifest.json, payload.zst   finished stages
//!     partial/<key>/ckpt-<done steps>.bin                       checkpoints (digest + zstd)
//!     failed/<key>.json                                         why a stage failed
//!     leases/<key>.lease                                        who is computing a stage
//!     tmp/                                                      writes in progress
//!
//! Every write goes to `tmp/` and is renamed into place, so a reader (or a process killed
//! mid-write) never leaves or sees half an object. A missing object means "not computed".
//! An object whose payload fails its digest is moved aside with a warning and recomputed.

use super::checkpoint;
use super::key::Key;
use crate::error::io_err;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

mod files;
pub(crate) use files::write_synced;
pub use files::writer_identity;
use files::{dir_bytes, keys_in, sync_dir, told_apart};

/// zstd level: fast, and positions compress little beyond it.
const ZSTD_LEVEL: i32 = 3;
/// How long another host's write in tmp/ may sit untouched before gc takes it for the
/// leftover of a killed writer (no checkpoint or object takes near this long to write).
const FOREIGN_TMP_AGE: std::time::Duration = std::time::Duration::from_secs(24 * 3600);
/// Checkpoints kept per stage: the newest, and one before it in case the newest is bad.
const CHECKPOINTS_KEPT: usize = 2;

/// What is known about a stored object besides its payload.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub key: String,
    pub kind: String,
    pub version: u32,
    pub label: String,
    /// The canonical text the key is the SHA-256 of.
    pub encoding: String,
    pub params: serde_json::Map<String, serde_json::Value>,
    /// The first parent (the only one of a simulation stage).
    pub parent: Option<String>,
    /// Every parent, in order, when there are several (an analysis stage).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parents: Vec<String>,
    /// SHA-256 of the uncompressed payload.
    pub digest: String,
    pub payload_bytes: u64,
    pub stored_bytes: u64,
    pub particle_steps: u64,
    pub jampipe_version: String,
    pub git_commit: String,
    pub host: String,
    pub started: String,
    pub finished: String,
    pub wall_seconds: f64,
    /// CPU seconds of this attempt: the process's CPU time while the stage ran, split
    /// equally among the stages running at the same time (see `engine::cpu`).
    pub cpu_seconds: f64,
    /// Stages of this process running at the same time, this one included (at its start).
    pub concurrent_stages: usize,
    /// Particle-steps an earlier, interrupted attempt did (resumed from its checkpoint);
    /// their CPU time is not in `cpu_seconds`.
    #[serde(default)]
    pub resumed_particle_steps: u64,
}

impl Manifest {
    /// The CPU seconds of the whole stage: this attempt's, with the work of an earlier
    /// attempt charged at this attempt's rate.
    pub fn stage_cpu_seconds(&self) -> f64 {
        let this = self.particle_steps.saturating_sub(self.resumed_particle_steps);
        if this == 0 || self.resumed_particle_steps == 0 {
            return self.cpu_seconds;
        }
        self.cpu_seconds * self.particle_steps as f64 / this as f64
    }
}

/// How a publication went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Published {
    /// This process put the object in place.
    New,
    /// Another process had published the same key with the same payload digest.
    AlreadyThere,
}

#[derive(Clone, Debug)]
pub struct Store {
    root: PathBuf,
    /// Opened by a command that only reads ([`Store::at`]): a corrupt object is reported
    /// and left in place for the next run to remove and recompute, never removed here.
    read_only: bool,
}

static UNIQUE: AtomicU64 = AtomicU64::new(0);

impl Store {
    /// Opens (creating when needed) the store at `root`.
    ///
    /// Errors: the directories cannot be created.
    pub fn open(root: &Path) -> Result<Store> {
        for sub in ["objects", "partial", "failed", "leases", "tmp"] {
            let d = root.join(sub);
            fs::create_dir_all(&d).map_err(io_err(&d))?;
        }
        Ok(Store {
            root: root.to_owned(),
            read_only: false,
        })
    }

    /// The store at `root` as it is, creating nothing (for commands that only read): a
    /// missing store reads as empty.
    pub fn at(root: &Path) -> Store {
        Store {
            root: root.to_owned(),
            read_only: true,
        }
    }

    /// Whether a store exists at `root`.
    pub fn exists(root: &Path) -> bool {
        root.join("objects").is_dir()
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn object_dir(&self, key: &Key) -> PathBuf {
        let hex = key.hex();
        self.root.join("objects").join(&hex[..2]).join(hex)
    }

    pub(crate) fn lease_path(&self, key: &Key) -> PathBuf {
        self.root.join("leases").join(format!("{}.lease", key.hex()))
    }

    fn partial_dir(&self, key: &Key) -> PathBuf {
        self.root.join("partial").join(key.hex())
    }

    fn failed_path(&self, key: &Key) -> PathBuf {
        self.root.join("failed").join(format!("{}.json", key.hex()))
    }

    /// A fresh path under tmp/ that no other writer uses.
    /// Named `<what>-<pid>-<counter>@<host>~<machine>` ([`writer_identity`]), so that gc asks
    /// only this machine's pids and judges other writes by age.
    pub(crate) fn temp_path(&self, what: &str) -> PathBuf {
        let n = UNIQUE.fetch_add(1, Ordering::Relaxed);
        self.root
            .join("tmp")
            .join(format!("{what}-{}-{n}@{}", std::process::id(), writer_identity()))
    }

    /// Whether a finished object exists (not verified: see [`Store::load`]).
    pub fn has(&self, key: &Key) -> bool {
        self.object_dir(key).join("manifest.json").is_file()
    }

    /// The manifest of a finished object.
    pub fn manifest(&self, key: &Key) -> Option<Manifest> {
        let text = fs::read_to_string(self.object_dir(key).join("manifest.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// The verified, uncompressed payload of a finished object. A corrupt object is moved
    /// aside with a warning on stderr and reported as missing (None), so it is recomputed.
    pub fn load(&self, key: &Key) -> Option<(Manifest, Vec<u8>)> {
        if !self.has(key) {
            return None;
        }
        match self.read_verified(key) {
            Ok(found) => Some(found),
            Err(why) if self.read_only => {
                eprintln!(
                    "warning: stored object {} is corrupt ({why}); left in place (this command only reads): the next run removes and recomputes it",
                    key.short()
                );
                None
            }
            Err(why) => {
                eprintln!(
                    "warning: stored object {} is corrupt ({why}); it is removed and will be recomputed",
                    key.short()
                );
                self.discard(key);
                None
            }
        }
    }

    fn read_verified(&self, key: &Key) -> std::result::Result<(Manifest, Vec<u8>), String> {
        let dir = self.object_dir(key);
        let text = fs::read_to_string(dir.join("manifest.json")).map_err(|e| format!("manifest: {e}"))?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| format!("manifest: {e}"))?;
        if m.key != key.hex() {
            return Err(format!("manifest names key {}", m.key));
        }
        let packed = fs::read(dir.join("payload.zst")).map_err(|e| format!("payload: {e}"))?;
        let bytes = zstd::decode_all(&packed[..]).map_err(|e| format!("payload does not decompress: {e}"))?;
        let digest = Key::digest(&bytes).hex();
        if digest != m.digest {
            let (found, said) = told_apart(&digest, &m.digest);
            return Err(format!("payload digest {found} but manifest says {said}"));
        }
        Ok((m, bytes))
    }

    /// Removes an object whose payload could not be decoded (written by another version
    /// of jampipe with the same key: a stage version that should have been bumped), with
    /// a warning, so that it is recomputed.
    pub fn quarantine(&self, key: &Key, why: &str) {
        if self.read_only {
            eprintln!(
                "warning: stored object {} is unreadable ({why}); left in place (this command only reads)",
                key.short()
            );
            return;
        }
        eprintln!(
            "warning: stored object {} is unreadable ({why}); it is removed and will be recomputed",
            key.short()
        );
        self.discard(key);
    }

    /// Moves an object out of the way (to tmp/, then deletes it).
    fn discard(&self, key: &Key) {
        let aside = self.temp_path("corrupt");
        if fs::rename(self.object_dir(key), &aside).is_ok() {
            // A directory as written, or a stray file in its place.
            let _ = fs::remove_dir_all(&aside).or_else(|_| fs::remove_file(&aside));
        }
    }

    /// Publishes a finished stage: payload and manifest are written under tmp/ and the
    /// directory renamed into place in one step.
    ///
    /// Errors: I/O; or an object of this key already exists with another payload digest
    /// ([`Error::Determinism`]: same inputs gave different bytes).
    pub fn publish(&self, mut manifest: Manifest, payload: &[u8]) -> Result<Published> {
        let key = Key::from_hex(&manifest.key).expect("manifests carry full keys");
        let packed = zstd::encode_all(payload, ZSTD_LEVEL).map_err(io_err(&self.root))?;
        manifest.digest = Key::digest(payload).hex();
        manifest.payload_bytes = payload.len() as u64;
        manifest.stored_bytes = packed.len() as u64;
        let tmp = self.temp_path(&key.short());
        let json = serde_json::to_string_pretty(&manifest).expect("manifests serialize") + "\n";
        let written = fs::create_dir_all(&tmp).map_err(io_err(&tmp)).and_then(|_| {
            write_synced(&tmp.join("payload.zst"), &packed)?;
            write_synced(&tmp.join("manifest.json"), json.as_bytes())
        });
        if let Err(e) = written {
            // A full disk: nothing of this write is left for gc.
            let _ = fs::remove_dir_all(&tmp);
            return Err(e);
        }
        let dest = self.object_dir(&key);
        let parent = dest.parent().expect("objects/<xx>");
        fs::create_dir_all(parent).map_err(io_err(parent))?;
        let renamed = fs::rename(&tmp, &dest);
        if renamed.is_ok() {
            sync_dir(parent);
            return Ok(Published::New);
        }
        let _ = fs::remove_dir_all(&tmp);
        if !dest.exists() {
            // Not a race with another publisher: the rename itself failed.
            return renamed.map(|_| Published::New).map_err(io_err(&dest));
        }
        // The key exists already: another process finished the same stage.
        match self.read_verified(&key) {
            Ok((theirs, _)) if theirs.digest == manifest.digest => Ok(Published::AlreadyThere),
            Ok((theirs, _)) => {
                let (here, there) = told_apart(&manifest.digest, &theirs.digest);
                Err(Error::Determinism(format!(
                    "determinism bug: stage {} ({}) was computed twice with different results: payload digest {here} here, {there} in the store",
                    key.short(),
                    manifest.label,
                )))
            }
            Err(why) => {
                eprintln!("warning: replacing corrupt object {} ({why})", key.short());
                self.discard(&key);
                if dest.exists() {
                    return Err(Error::Io {
                        path: dest,
                        source: std::io::Error::other("a corrupt object cannot be moved aside"),
                    });
                }
                self.publish(manifest, payload)
            }
        }
    }

    /// Saves a checkpoint of a running stage, keeping the newest few.
    pub fn save_checkpoint(&self, key: &Key, done_steps: u64, bytes: &[u8]) -> Result<()> {
        let dir = self.partial_dir(key);
        fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let framed = checkpoint::frame(key, done_steps, bytes, ZSTD_LEVEL).map_err(io_err(&dir))?;
        let tmp = self.temp_path("ckpt");
        write_synced(&tmp, &framed)?;
        let dest = dir.join(format!("ckpt-{done_steps:020}.bin"));
        if let Err(e) = fs::rename(&tmp, &dest) {
            let _ = fs::remove_file(&tmp);
            // Another process published the stage meanwhile and cleared its checkpoints:
            // this one is moot, and losing it costs nothing.
            if self.has(key) {
                return Ok(());
            }
            return Err(io_err(&dest)(e));
        }
        sync_dir(&dir);
        for (_, old) in self.checkpoint_files(key).into_iter().rev().skip(CHECKPOINTS_KEPT) {
            let _ = fs::remove_file(old);
        }
        Ok(())
    }

    /// Checkpoint files of a stage, oldest first.
    fn checkpoint_files(&self, key: &Key) -> Vec<(u64, PathBuf)> {
        let Ok(dir) = fs::read_dir(self.partial_dir(key)) else {
            return Vec::new();
        };
        let mut found: Vec<(u64, PathBuf)> = dir
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                let done = name.strip_prefix("ckpt-")?.strip_suffix(".bin")?.parse().ok()?;
                Some((done, e.path()))
            })
            .collect();
        found.sort();
        found
    }

    /// Steps done by the newest checkpoint (not verified), for progress reports.
    pub fn checkpoint_progress(&self, key: &Key) -> Option<u64> {
        self.checkpoint_files(key).last().map(|(done, _)| *done)
    }

    /// The newest checkpoint of this stage that passes its checks (its header names this
    /// key and the step count of its file name, and its digest holds), as (steps done,
    /// bytes). Others (another stage's, renamed, corrupt, or of an older format) are
    /// removed with a warning.
    pub fn load_checkpoint(&self, key: &Key) -> Option<(u64, Vec<u8>)> {
        for (done, path) in self.checkpoint_files(key).into_iter().rev() {
            match fs::read(&path)
                .map_err(|e| e.to_string())
                .and_then(|framed| checkpoint::unframe(&framed, key, done))
            {
                Ok(bytes) => return Some((done, bytes)),
                Err(why) => {
                    eprintln!("warning: checkpoint {} is unusable ({why}); removed", path.display());
                    let _ = fs::remove_file(&path);
                }
            }
        }
        None
    }

    /// Removes the checkpoints of a stage (after it is published).
    pub fn clear_checkpoints(&self, key: &Key) {
        let _ = fs::remove_dir_all(self.partial_dir(key));
    }

    pub fn mark_failed(&self, key: &Key, label: &str, message: &str) -> Result<()> {
        let json = serde_json::json!({ "key": key.hex(), "label": label, "error": message });
        let tmp = self.temp_path("failed");
        write_synced(&tmp, (json.to_string() + "\n").as_bytes())?;
        let dest = self.failed_path(key);
        let renamed = fs::rename(&tmp, &dest);
        if renamed.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        renamed.map_err(io_err(&dest))
    }

    /// Why a stage failed, when it did.
    pub fn failure(&self, key: &Key) -> Option<String> {
        let text = fs::read_to_string(self.failed_path(key)).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        Some(v["error"].as_str().unwrap_or("unknown error").to_string())
    }

    pub fn clear_failure(&self, key: &Key) {
        let _ = fs::remove_file(self.failed_path(key));
    }

    /// Keys of every finished object.
    pub fn object_keys(&self) -> Vec<Key> {
        keys_in(&self.root.join("objects"), true)
    }

    /// Keys of every stage with checkpoints.
    pub fn partial_keys(&self) -> Vec<Key> {
        keys_in(&self.root.join("partial"), false)
    }

    /// Keys of every failure record.
    pub fn failed_keys(&self) -> Vec<Key> {
        let Ok(dir) = fs::read_dir(self.root.join("failed")) else {
            return Vec::new();
        };
        let mut keys: Vec<Key> = dir
            .filter_map(|e| Key::from_hex(e.ok()?.file_name().to_str()?.strip_suffix(".json")?))
            .collect();
        keys.sort();
        keys
    }

    /// Bytes on disk of an object, a stage's checkpoints, or a failure record.
    pub fn bytes_of(&self, key: &Key) -> u64 {
        dir_bytes(&self.object_dir(key)) + dir_bytes(&self.partial_dir(key)) + dir_bytes(&self.failed_path(key))
    }

    /// Bytes of a stage's checkpoints.
    pub fn checkpoint_bytes(&self, key: &Key) -> u64 {
        dir_bytes(&self.partial_dir(key))
    }

    /// Removes everything stored for a key.
    pub fn remove(&self, key: &Key) {
        self.discard(key);
        self.clear_checkpoints(key);
        self.clear_failure(key);
    }

    /// Removes leftovers in tmp/ of writers that no longer run (a kill mid-write leaves
    /// them; nothing reads them): of this machine (host, boot and PID namespace), those
    /// whose process is gone; of another, whose processes cannot be asked, those untouched
    /// for [`FOREIGN_TMP_AGE`].
    /// Returns (entries, bytes) removed (or, with `dry_run`, that would be) and the
    /// entries that could not be removed.
    pub fn clean_tmp(&self, dry_run: bool) -> (usize, u64, usize) {
        let (mut count, mut bytes, mut stuck) = (0, 0, 0);
        let Ok(dir) = fs::read_dir(self.root.join("tmp")) else {
            return (0, 0, 0);
        };
        let here = writer_identity();
        for e in dir.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            // Names are <what>-<pid>-<counter>@<host>~<machine> (see [`writer_identity`]);
            // older names (@<host> alone, or nothing) cannot say which PID namespace
            // their pid belongs to, and are judged by age like another host's.
            let (stem, identity) = name.rsplit_once('@').unwrap_or((&name, ""));
            let pid = stem.rsplit('-').nth(1).and_then(|p| p.parse::<u32>().ok());
            let dead = if identity == here {
                pid.is_some_and(|p| !super::sysinfo::process_alive(p))
            } else {
                let age = e
                    .metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok());
                age.is_some_and(|a| a > FOREIGN_TMP_AGE)
            };
            if !dead {
                continue;
            }
            let size = dir_bytes(&e.path());
            if !dry_run
                && fs::remove_dir_all(e.path())
                    .or_else(|_| fs::remove_file(e.path()))
                    .is_err()
            {
                stuck += 1;
                continue;
            }
            bytes += size;
            count += 1;
        }
        (count, bytes, stuck)
    }

    /// Bytes on disk of the whole store.
    pub fn total_bytes(&self) -> u64 {
        dir_bytes(&self.root)
    }
}
