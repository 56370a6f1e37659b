//! The homing state file: per joint the homing offset, the turn count and the motor angle, written
//! atomically from a non-RT thread whenever the engine reports a change.
//!
//! Atomic means a crash or power loss leaves either the old or the new file, never a torn one: the
//! writer writes a temporary file in the same directory, `fsync`s it, renames it over the old file and
//! `fsync`s the directory. The RT thread never touches the file system: it pushes
//! `(joint index, HomingRecord)` into an SPSC ring ([`HomingSink`]) and the [`spawn_writer`] thread does
//! the I/O. Restoring (does the stored motor angle agree with the live reading?) is the engine's rule;
//! this module only loads what was stored, keyed by joint name so reordering joints in the config is safe.
//!
//! Format (TOML, human-readable, versioned):
//! ```toml
//! schema = 1
//! [joint.wrist]
//! offset_rad = 0.25
//! turns = 3
//! motor_angle_raw = 12345
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use ringbuf::traits::{Consumer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};
use serde::{Deserialize, Serialize};

use crate::engine::unwrap::HomingRecord;

/// File format version written in `schema`.
pub const SCHEMA: u32 = 1;

/// Why the state file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum PersistError {
    /// I/O on the file or its directory.
    #[error("state file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// The file exists but is not a state file of this version.
    #[error("state file {path} is not valid: {message}; delete it to start unhomed")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileFormat {
    schema: u32,
    #[serde(default)]
    joint: BTreeMap<String, StoredRecord>,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredRecord {
    offset_rad: f64,
    turns: i64,
    motor_angle_raw: u16,
}

impl From<HomingRecord> for StoredRecord {
    fn from(r: HomingRecord) -> Self {
        Self {
            offset_rad: r.offset_rad,
            turns: r.turns,
            motor_angle_raw: r.motor_angle_raw,
        }
    }
}

impl From<StoredRecord> for HomingRecord {
    fn from(r: StoredRecord) -> Self {
        Self {
            offset_rad: r.offset_rad,
            turns: r.turns,
            motor_angle_raw: r.motor_angle_raw,
        }
    }
}

/// Loads the stored records by joint name. A missing file is an empty map (first start).
///
/// # Errors
/// The file exists but cannot be read or parsed, or has another schema.
pub fn load(path: &Path) -> Result<BTreeMap<String, HomingRecord>, PersistError> {
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(source) => {
            return Err(PersistError::Io {
                path: path.to_owned(),
                source,
            });
        }
    };
    let file: FileFormat = toml::from_str(&text).map_err(|e| PersistError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    if file.schema != SCHEMA {
        return Err(PersistError::Format {
            path: path.to_owned(),
            message: format!("schema {} (this rtd reads {SCHEMA})", file.schema),
        });
    }
    if let Some((name, _)) = file.joint.iter().find(|(_, r)| !r.offset_rad.is_finite()) {
        return Err(PersistError::Format {
            path: path.to_owned(),
            message: format!("joint {name}: offset is not finite"),
        });
    }
    Ok(file.joint.into_iter().map(|(k, v)| (k, v.into())).collect())
}

/// Writes `records` to `path` atomically (temp file + fsync + rename + directory fsync).
///
/// # Errors
/// Any I/O step failed; the old file is then untouched.
pub fn save(path: &Path, records: &BTreeMap<String, HomingRecord>) -> Result<(), PersistError> {
    let io_err = |source| PersistError::Io {
        path: path.to_owned(),
        source,
    };
    let file = FileFormat {
        schema: SCHEMA,
        joint: records.iter().map(|(k, v)| (k.clone(), (*v).into())).collect(),
    };
    let text = toml::to_string(&file).map_err(|e| PersistError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let mut tmp_name = path.file_name().unwrap_or_default().to_owned();
    tmp_name.push(format!(".tmp.{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(
            b"# rtd homing state: written by rtd on every homing change; do not edit while it runs.\n",
        )?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        File::open(&dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(io_err)
}

/// The RT thread's end: hands homing changes to the writer thread without blocking or allocating.
pub struct HomingSink {
    prod: HeapProd<(usize, HomingRecord)>,
    dropped: Arc<AtomicU64>,
}

impl fmt::Debug for HomingSink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("HomingSink")
            .field("dropped", &self.dropped.load(Ordering::Relaxed))
            .finish()
    }
}

impl HomingSink {
    /// Queues a change of joint `joint`'s homing. Returns false (and counts it) if the queue is full; the
    /// next change of that joint will carry the latest record anyway.
    pub fn push(&mut self, joint: usize, record: HomingRecord) -> bool {
        let ok = self.prod.try_push((joint, record)).is_ok();
        if !ok {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }
}

/// What the writer thread did, returned when it stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriterStats {
    /// Successful atomic writes.
    pub writes: u64,
    /// Failed writes (each logged with `tracing`).
    pub failures: u64,
}

/// Spawns the writer: it keeps the current records (starting from `initial`, keyed by joint name;
/// `names[i]` is joint `i`), and after each batch of changes rewrites the file. Stops when `stop` is set,
/// after writing any change still queued.
///
/// # Errors
/// The thread could not be spawned.
pub fn spawn_writer(
    path: PathBuf,
    names: Vec<String>,
    initial: BTreeMap<String, HomingRecord>,
    stop: Arc<AtomicBool>,
) -> io::Result<(HomingSink, JoinHandle<WriterStats>)> {
    let (prod, cons) = HeapRb::<(usize, HomingRecord)>::new(64).split();
    let dropped = Arc::new(AtomicU64::new(0));
    let handle = std::thread::Builder::new()
        .name("rtd-persist".into())
        .stack_size(256 * 1024)
        .spawn(move || writer_loop(&path, &names, initial, cons, &stop))?;
    Ok((HomingSink { prod, dropped }, handle))
}

fn writer_loop(
    path: &Path,
    names: &[String],
    mut records: BTreeMap<String, HomingRecord>,
    mut cons: HeapCons<(usize, HomingRecord)>,
    stop: &AtomicBool,
) -> WriterStats {
    let mut stats = WriterStats::default();
    loop {
        let stopping = stop.load(Ordering::Acquire);
        let mut changed = false;
        while let Some((joint, record)) = cons.try_pop() {
            if let Some(name) = names.get(joint) {
                records.insert(name.clone(), record);
                changed = true;
            }
        }
        if changed {
            match save(path, &records) {
                Ok(()) => stats.writes += 1,
                Err(e) => {
                    stats.failures += 1;
                    tracing::error!("homing not saved: {e}");
                }
            }
        }
        if stopping {
            return stats;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rtd-persist-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn rec(offset_rad: f64, turns: i64, motor_angle_raw: u16) -> HomingRecord {
        HomingRecord {
            offset_rad,
            turns,
            motor_angle_raw,
        }
    }

    #[test]
    fn a_missing_file_is_no_records() {
        assert!(load(&temp_dir("missing").join("state.toml")).unwrap().is_empty());
    }

    #[test]
    fn save_then_load_round_trips_exactly() {
        let path = temp_dir("roundtrip").join("state.toml");
        let mut m = BTreeMap::new();
        m.insert("wrist".to_owned(), rec(0.1 + 0.2, -3, 65535));
        m.insert("elbow".to_owned(), rec(-1.0e-17, 123_456, 0));
        save(&path, &m).unwrap();
        let back = load(&path).unwrap();
        assert_eq!(back, m);
        // No temporary file is left behind.
        let left: Vec<_> = fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1);
    }

    #[test]
    fn a_corrupt_or_foreign_file_is_a_format_error() {
        let path = temp_dir("corrupt").join("state.toml");
        fs::write(&path, "schema = 1\n[joint.wrist]\noffset_rad = 0.5\n").unwrap();
        assert!(matches!(load(&path), Err(PersistError::Format { .. })));
        fs::write(&path, "schema = 2\n").unwrap();
        assert!(matches!(load(&path), Err(PersistError::Format { .. })));
    }

    #[test]
    fn a_failed_write_leaves_the_old_file() {
        let dir = temp_dir("failed");
        let path = dir.join("state.toml");
        let mut m = BTreeMap::new();
        m.insert("wrist".to_owned(), rec(1.0, 1, 1));
        save(&path, &m).unwrap();
        // A directory in the way of the rename target's temp file makes the write fail.
        let bad = dir.join("no-such-dir").join("state.toml");
        assert!(save(&bad, &m).is_err());
        assert_eq!(load(&path).unwrap(), m);
    }

    #[test]
    fn the_writer_persists_changes_pushed_from_the_rt_side() {
        let path = temp_dir("writer").join("state.toml");
        let stop = Arc::new(AtomicBool::new(false));
        let mut initial = BTreeMap::new();
        initial.insert("other".to_owned(), rec(2.0, 0, 7));
        let (mut sink, h) = spawn_writer(
            path.clone(),
            vec!["wrist".into(), "elbow".into()],
            initial,
            Arc::clone(&stop),
        )
        .unwrap();
        assert!(sink.push(0, rec(0.5, 2, 100)));
        assert!(sink.push(0, rec(0.75, 2, 100)));
        assert!(
            sink.push(9, rec(9.0, 9, 9)),
            "an unknown index is accepted and ignored"
        );
        stop.store(true, Ordering::Release);
        let stats = h.join().unwrap();
        assert!(stats.writes >= 1 && stats.failures == 0);
        let back = load(&path).unwrap();
        assert_eq!(back.get("wrist"), Some(&rec(0.75, 2, 100)));
        assert_eq!(
            back.get("other"),
            Some(&rec(2.0, 0, 7)),
            "records of joints not in this config are kept"
        );
        assert_eq!(back.len(), 2);
    }
}
