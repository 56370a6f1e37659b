//! The homing state file: per joint the homing offset, the turn count and the motor angle, written
//! atomically from a non-RT thread whenever the engine reports a change.
//!
//! - **Where** ([`file`]): by default in the user's or the service's state directory, one file per
//!   instance (`$STATE_DIRECTORY`, `$XDG_STATE_HOME/rtd`, `~/.local/state/rtd`, `<instance>.state.toml`),
//!   never the working directory; `state_file` in the configuration overrides it.
//! - **Trusted only if it is the daemon's**: [`file::check_location`] refuses a file or directory that
//!   another user owns or may write, or a symbolic link; the daemon then does not start (exit 2).
//! - **Keyed**: the file names its instance (a file of another instance is refused, so two instances
//!   sharing a `state_file` cannot home each other) and each joint's record its bus and node ids; a joint
//!   whose bus or boards changed does not inherit the record ([`match_joints`] says why).
//! - **Atomic**: [`file::replace`]: an `O_EXCL|O_NOFOLLOW` temporary, `fsync`, rename, directory `fsync`;
//!   a crash or power loss leaves the old or the new file, never a torn one.
//!
//! The RT thread never touches the file system: it pushes `(joint index, HomingRecord)` into an SPSC
//! ring ([`HomingSink`]) and the [`spawn_writer`] thread does the I/O. Restoring (does the stored motor
//! angle agree with the live reading?) is the engine's rule; this module decides which stored record a
//! joint is offered.
//!
//! Format (TOML, human-readable, versioned):
//! ```toml
//! schema = 2
//! instance = "default"
//! [joint.wrist]
//! bus = "sim0"
//! resolver_node = 1
//! motor_node = 2
//! offset_rad = 0.25
//! turns = 3
//! motor_angle_raw = 12345
//! ```

pub mod file;

use std::collections::BTreeMap;
use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use ringbuf::traits::{Consumer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};
use serde::{Deserialize, Serialize};

use crate::engine::multiturn::HomingRecord;

/// File format version written in `schema` (2: instance and joint identity).
pub const SCHEMA: u32 = 2;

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
    /// The file holds another instance's homing.
    #[error(
        "state file {path} holds the homing of instance '{stored}', not of '{instance}': give each instance its \
         own state_file (or leave the key out: the default is one file per instance)"
    )]
    OtherInstance {
        /// The file.
        path: PathBuf,
        /// The instance in the file.
        stored: String,
        /// This daemon's instance.
        instance: String,
    },
}

/// Which joint a record belongs to: its name, bus and boards. A record is offered only to the joint of
/// the same identity.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JointIdentity {
    /// Joint name (the record's key).
    pub name: String,
    /// Bus name.
    pub bus: String,
    /// Resolver board node id.
    pub resolver_node: u8,
    /// Motor board node id.
    pub motor_node: u8,
}

impl fmt::Display for JointIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "bus {} resolver node {} motor node {}",
            self.bus, self.resolver_node, self.motor_node
        )
    }
}

/// One stored joint: its identity and its homing.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredJoint {
    /// Whose record it is.
    pub identity: JointIdentity,
    /// The homing.
    pub record: HomingRecord,
}

/// The stored records by joint name.
pub type Records = BTreeMap<String, StoredJoint>;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileFormat {
    schema: u32,
    instance: String,
    #[serde(default)]
    joint: BTreeMap<String, StoredRecord>,
}

/// Only the schema, to name an old file's version instead of failing on its missing fields.
#[derive(Deserialize)]
struct SchemaOnly {
    schema: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredRecord {
    bus: String,
    resolver_node: u8,
    motor_node: u8,
    offset_rad: f64,
    turns: i64,
    motor_angle_raw: u16,
}

impl StoredRecord {
    fn new(j: &StoredJoint) -> Self {
        Self {
            bus: j.identity.bus.clone(),
            resolver_node: j.identity.resolver_node,
            motor_node: j.identity.motor_node,
            offset_rad: j.record.offset_rad,
            turns: j.record.turns,
            motor_angle_raw: j.record.motor_angle_raw,
        }
    }

    fn into_joint(self, name: String) -> StoredJoint {
        StoredJoint {
            identity: JointIdentity {
                name,
                bus: self.bus,
                resolver_node: self.resolver_node,
                motor_node: self.motor_node,
            },
            record: HomingRecord {
                offset_rad: self.offset_rad,
                turns: self.turns,
                motor_angle_raw: self.motor_angle_raw,
            },
        }
    }
}

/// Loads the records of `instance` from `path` (whose location the caller checked with
/// [`file::check_location`]). A missing file is an empty map (first start).
///
/// # Errors
/// [`PersistError::OtherInstance`]; [`PersistError::Format`] for a file that cannot be parsed, has another
/// schema or a non-finite offset; [`PersistError::Io`].
pub fn load(path: &Path, instance: &str) -> Result<Records, PersistError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(source) => {
            return Err(PersistError::Io {
                path: path.to_owned(),
                source,
            });
        }
    };
    let format = |message: String| PersistError::Format {
        path: path.to_owned(),
        message,
    };
    match toml::from_str::<SchemaOnly>(&text) {
        Ok(s) if s.schema != SCHEMA => {
            return Err(format(format!(
                "schema {} (this rtd reads {SCHEMA}, which names the instance and each joint's bus and nodes)",
                s.schema
            )));
        }
        _ => {}
    }
    let file: FileFormat = toml::from_str(&text).map_err(|e| format(e.to_string()))?;
    if file.instance != instance {
        return Err(PersistError::OtherInstance {
            path: path.to_owned(),
            stored: file.instance,
            instance: instance.to_owned(),
        });
    }
    if let Some((name, _)) = file.joint.iter().find(|(_, r)| !r.offset_rad.is_finite()) {
        return Err(format(format!("joint {name}: offset is not finite")));
    }
    Ok(file
        .joint
        .into_iter()
        .map(|(k, v)| (k.clone(), v.into_joint(k)))
        .collect())
}

/// Writes the records of `instance` to `path` atomically ([`file::replace`]).
///
/// # Errors
/// Any I/O step failed; the old file is then untouched.
pub fn save(path: &Path, instance: &str, records: &Records) -> Result<(), PersistError> {
    let file = FileFormat {
        schema: SCHEMA,
        instance: instance.to_owned(),
        joint: records
            .iter()
            .map(|(k, v)| (k.clone(), StoredRecord::new(v)))
            .collect(),
    };
    let text = toml::to_string(&file).map_err(|e| PersistError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let mut content =
        b"# rtd homing state: written by rtd on every homing change; do not edit while it runs.\n".to_vec();
    content.extend_from_slice(text.as_bytes());
    file::replace(path, &content).map_err(|source| PersistError::Io {
        path: path.to_owned(),
        source,
    })
}

/// For each joint of `joints` (in order), the stored record it is offered, if any, and for every stored
/// record that is not offered to its joint the reason, for the log.
pub fn match_joints(stored: &Records, joints: &[JointIdentity]) -> (Vec<Option<HomingRecord>>, Vec<String>) {
    let mut why = Vec::new();
    let offered = joints
        .iter()
        .map(|j| match stored.get(&j.name) {
            Some(s) if s.identity == *j => Some(s.record),
            Some(s) => {
                why.push(format!(
                    "joint {}: stored homing discarded: it was taken on {}, the joint is now on {}; home it again",
                    j.name, s.identity, j
                ));
                None
            }
            None => None,
        })
        .collect();
    (offered, why)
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

/// Where the writer writes and for which instance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Target {
    /// The state file.
    pub path: PathBuf,
    /// The instance named in it.
    pub instance: String,
}

/// Spawns the writer: it keeps the current records (starting from `initial`, keyed by joint name, which
/// keeps the records of joints not in this config; `joints[i]` is joint `i`), and after each batch of
/// changes rewrites the file. Stops when `stop` is set, after writing any change still queued.
///
/// # Errors
/// The thread could not be spawned.
pub fn spawn_writer(
    target: Target,
    joints: Vec<JointIdentity>,
    initial: Records,
    stop: Arc<AtomicBool>,
) -> io::Result<(HomingSink, JoinHandle<WriterStats>)> {
    let (prod, cons) = HeapRb::<(usize, HomingRecord)>::new(64).split();
    let dropped = Arc::new(AtomicU64::new(0));
    let handle = std::thread::Builder::new()
        .name("rtd-persist".into())
        .stack_size(256 * 1024)
        .spawn(move || writer_loop(&target, &joints, initial, cons, &stop))?;
    Ok((HomingSink { prod, dropped }, handle))
}

fn writer_loop(
    target: &Target,
    joints: &[JointIdentity],
    mut records: Records,
    mut cons: HeapCons<(usize, HomingRecord)>,
    stop: &AtomicBool,
) -> WriterStats {
    let mut stats = WriterStats::default();
    loop {
        let stopping = stop.load(Ordering::Acquire);
        let mut changed = false;
        while let Some((joint, record)) = cons.try_pop() {
            if let Some(identity) = joints.get(joint) {
                let stored = StoredJoint {
                    identity: identity.clone(),
                    record,
                };
                records.insert(identity.name.clone(), stored);
                changed = true;
            }
        }
        if changed {
            match save(&target.path, &target.instance, &records) {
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
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn id(name: &str, bus: &str, resolver_node: u8, motor_node: u8) -> JointIdentity {
        JointIdentity {
            name: name.into(),
            bus: bus.into(),
            resolver_node,
            motor_node,
        }
    }

    fn joint(name: &str, offset_rad: f64, turns: i64, motor_angle_raw: u16) -> (String, StoredJoint) {
        (
            name.to_owned(),
            StoredJoint {
                identity: id(name, "can0", 1, 2),
                record: HomingRecord {
                    offset_rad,
                    turns,
                    motor_angle_raw,
                },
            },
        )
    }

    #[test]
    fn a_missing_file_is_no_records() {
        assert!(
            load(&temp_dir("missing").join("state.toml"), "a")
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn save_then_load_round_trips_exactly() {
        let path = temp_dir("roundtrip").join("state.toml");
        let m: Records = [
            joint("wrist", 0.1 + 0.2, -3, 65535),
            joint("elbow", -1.0e-17, 123_456, 0),
        ]
        .into();
        save(&path, "a", &m).unwrap();
        assert_eq!(load(&path, "a").unwrap(), m);
        // No temporary file is left behind.
        let left: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1);
    }

    #[test]
    fn another_instances_file_is_refused_so_two_instances_cannot_share_a_homing() {
        // Before: two instances in one directory shared ./rtd-state.toml and one came up at the other's offset.
        let path = temp_dir("instance").join("state.toml");
        save(&path, "b", &[joint("wrist", 3.0, 0, 100)].into()).unwrap();
        let err = load(&path, "a").unwrap_err();
        assert!(matches!(err, PersistError::OtherInstance { .. }), "{err:?}");
        assert!(
            err.to_string().contains("'b'") && err.to_string().contains("own state_file"),
            "{err}"
        );
    }

    #[test]
    fn a_joint_on_other_boards_does_not_inherit_the_homing() {
        let stored: Records = [joint("wrist", 0.5, 1, 10), joint("elbow", 0.25, 0, 20)].into();
        let live = [
            id("wrist", "can0", 1, 2),
            id("elbow", "can1", 1, 2),
            id("new", "can0", 5, 6),
        ];
        let (offered, why) = match_joints(&stored, &live);
        assert_eq!(offered[0], Some(stored["wrist"].record));
        assert_eq!(offered[1], None);
        assert_eq!(offered[2], None);
        assert_eq!(why.len(), 1);
        assert!(
            why[0].contains("joint elbow") && why[0].contains("bus can0") && why[0].contains("bus can1"),
            "{}",
            why[0]
        );
    }

    #[test]
    fn a_corrupt_old_or_foreign_file_is_a_format_error() {
        let path = temp_dir("corrupt").join("state.toml");
        std::fs::write(
            &path,
            "schema = 2\ninstance = \"a\"\n[joint.wrist]\noffset_rad = 0.5\n",
        )
        .unwrap();
        assert!(matches!(load(&path, "a"), Err(PersistError::Format { .. })));
        std::fs::write(
            &path,
            "schema = 1\n[joint.wrist]\noffset_rad = 0.5\nturns = 0\nmotor_angle_raw = 1\n",
        )
        .unwrap();
        let err = load(&path, "a").unwrap_err();
        assert!(err.to_string().contains("schema 1"), "{err}");
    }

    #[test]
    fn a_failed_write_leaves_the_old_file() {
        let dir = temp_dir("failed");
        let path = dir.join("state.toml");
        let m: Records = [joint("wrist", 1.0, 1, 1)].into();
        save(&path, "a", &m).unwrap();
        let bad = dir.join("no-such-dir").join("state.toml");
        assert!(save(&bad, "a", &m).is_err());
        assert_eq!(load(&path, "a").unwrap(), m);
    }

    #[test]
    fn the_writer_persists_changes_pushed_from_the_rt_side() {
        let path = temp_dir("writer").join("state.toml");
        let stop = Arc::new(AtomicBool::new(false));
        let initial: Records = [joint("other", 2.0, 0, 7)].into();
        let target = Target {
            path: path.clone(),
            instance: "a".into(),
        };
        let joints = vec![id("wrist", "can0", 1, 2), id("elbow", "can0", 3, 4)];
        let (mut sink, h) = spawn_writer(target, joints, initial.clone(), Arc::clone(&stop)).unwrap();
        let rec = |offset_rad, turns, motor_angle_raw| HomingRecord {
            offset_rad,
            turns,
            motor_angle_raw,
        };
        assert!(sink.push(0, rec(0.5, 2, 100)));
        assert!(sink.push(0, rec(0.75, 2, 100)));
        assert!(
            sink.push(9, rec(9.0, 9, 9)),
            "an unknown index is accepted and ignored"
        );
        stop.store(true, Ordering::Release);
        let stats = h.join().unwrap();
        assert!(stats.writes >= 1 && stats.failures == 0);
        let back = load(&path, "a").unwrap();
        assert_eq!(back["wrist"].record, rec(0.75, 2, 100));
        assert_eq!(back["wrist"].identity, id("wrist", "can0", 1, 2));
        assert_eq!(
            back.get("other"),
            initial.get("other"),
            "records of joints not in this config are kept"
        );
        assert_eq!(back.len(), 2);
    }
}
