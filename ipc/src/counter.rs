//! The iceoryx2 node counter of an instance: a file in `/dev/shm` that only the daemon's user can write,
//! under a name no one else can guess.
//!
//! # What the file is
//! iceoryx2 0.10 makes every node's id from the pid, the time and a counter that all processes of one
//! prefix share: `GlobalManagementSegment` (`iceoryx2/src/node/global_management_segment.rs`), a 16-byte
//! POSIX shared memory `/dev/shm/<prefix><sha1 of the type name>_node.<version><global_mgmt_suffix>`
//! holding the iceoryx2 version (u64, written last as the "initialized" mark) and an `AtomicU32`. The
//! first node creation of a prefix creates it (`posix_shared_memory::Storage`, `enable_global_access(true)`:
//! mode **0666** set by `fchmod`, so no umask helps, and `has_ownership(false)`: it outlives every process)
//! and every later node creation opens it:
//! - a file of size 0 makes `open_impl` retry `MappingSizeIsZero` in a loop that never checks its timeout:
//!   every node creation of the prefix, so every client call and every daemon start, waits forever;
//! - a version of 0 (zeros) waits `creation_timeout` (1 s), then fails with `UnableToGenerateUniqueNodeId`;
//!   another version (0xff…) fails at once with a version mismatch.
//!
//! With the default suffix the name follows from the instance and the root, so any local user could
//! truncate it while a daemon runs, or plant it before an instance first starts.
//!
//! # What rtd does instead
//! - The suffix holds a random 64-bit key, `.<key>.global_mgmt`, kept in the instance's root directory
//!   (`<root>/rtd_<instance>.counter-key`, created by the daemon with `O_EXCL|O_NOFOLLOW`, mode 0600). The
//!   root is private to the daemon's user (`rtd_ipc::IpcRoot`), so no one else can know the name before the
//!   daemon creates the file.
//! - The daemon creates the counter itself before iceoryx2 touches it: `O_CREAT|O_EXCL|O_NOFOLLOW`, mode
//!   0200 while it writes iceoryx2's layout, then `fchmod` 0600 (iceoryx2 waits while a segment is not
//!   readable, which is its own "being initialized" protocol). `/dev/shm` is sticky: no other user can
//!   remove or replace the file afterwards, and no one else can open it.
//! - A counter that is not the daemon's own regular 0600 file of the right size and version is not used:
//!   the daemon's own broken one is removed and made again; one of another user (planted after its name
//!   became visible in `/dev/shm`, e.g. before a reboot with a persistent `/tmp`) or a symbolic link makes the
//!   daemon draw a new key, with a warning naming the file and its owner. So no file another user can write
//!   decides whether the daemon starts.
//! - A client reads the key and checks the counter the same way (owned by the key's owner, the daemon's
//!   user; not writable by others; 16 bytes; the version) before it creates a node, and refuses a bad one
//!   with [`CounterError`] instead of waiting; node creation itself is bounded anyway
//!   (`services::create_node_within`).
//!
//! Not taken: keeping iceoryx2's name and only refusing a bad file (any user could then stop the daemon
//! from ever starting by planting it), and `chmod`ing iceoryx2's own 0666 file after the fact (a process
//! that opened it in the meantime keeps a writable descriptor).
//!
//! This module does not create nodes and does not decide which root a client uses.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use rtd_ipc_types::service::INSTANCE_PREFIX;

use super::root::euid;

/// Where POSIX shared memory lives on Linux (glibc's `shm_open`).
pub const SHM_DIR: &str = "/dev/shm";
/// The file in the root that holds an instance's key: `rtd_<instance>` followed by this.
pub const KEY_FILE_SUFFIX: &str = ".counter-key";
/// iceoryx2 0.10's name of the segment: `<prefix>` + [`MGMT_TYPE_HASH`] + this + `.<version>` + suffix.
const MGMT_NAME: &str = "_node";
/// SHA-1 (hex) of the segment's type name `iceoryx2::node::global_management_segment::State`, as iceoryx2
/// 0.10 puts it into the name (pinned against iceoryx2 by a test).
const MGMT_TYPE_HASH: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
/// iceoryx2's default `global_mgmt_suffix`, kept at the end of ours.
const MGMT_SUFFIX: &str = ".global_mgmt";
/// The iceoryx2 version the segment is made for (major, minor, patch): in its name and its first word.
const IOX_VERSION: (u16, u16, u16) = (0, 10, 0);
/// Size of the segment: the version (u64) and the counter (u32, padded).
const MGMT_LEN: u64 = 16;
/// How often the daemon draws a new key before it gives up.
const MAX_KEYS: usize = 4;

/// iceoryx2's `PackageVersion::to_u64` of [`IOX_VERSION`].
const fn version_word() -> u64 {
    ((IOX_VERSION.0 as u64) << 32) | ((IOX_VERSION.1 as u64) << 16) | IOX_VERSION.2 as u64
}

/// An instance's node counter: its key and where its file is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeCounter {
    key: String,
    /// The file in [`SHM_DIR`].
    pub path: PathBuf,
}

impl NodeCounter {
    fn new(prefix: &str, key: String) -> Self {
        let (major, minor, patch) = IOX_VERSION;
        let path = Path::new(SHM_DIR).join(format!(
            "{prefix}{MGMT_TYPE_HASH}{MGMT_NAME}.{major}_{minor}_{patch}.{key}{MGMT_SUFFIX}"
        ));
        Self { key, path }
    }

    /// The `global.node.global_mgmt_suffix` that makes iceoryx2 use this counter.
    pub fn suffix(&self) -> String {
        format!(".{}{MGMT_SUFFIX}", self.key)
    }
}

/// What is wrong with a file (the key or the counter), for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileFacts {
    /// Its owner.
    pub owner: u32,
    /// Its permission bits.
    pub mode: u32,
    /// Its size, bytes.
    pub len: u64,
    /// Why it is refused.
    pub why: &'static str,
}

impl fmt::Display for FileFacts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} (owner uid {}, mode {:04o}, {} bytes)",
            self.why, self.owner, self.mode, self.len
        )
    }
}

/// Why an instance's node counter cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CounterError {
    /// I/O on the key or the counter failed.
    #[error("iceoryx2 node counter: {}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        error: io::Error,
    },
    /// A client found the instance's services but no key: the daemon was started by an rtd without it.
    #[error(
        "no iceoryx2 node-counter key {}: the daemon was started by an older rtd; restart it",
        path.display()
    )]
    KeyMissing {
        /// The key file.
        path: PathBuf,
    },
    /// The key file is not the daemon's (a client's check) or cannot be replaced (the daemon's).
    #[error(
        "iceoryx2 node-counter key {}: {facts}; remove it (the daemon makes a new one) or fix the root's permissions",
        path.display()
    )]
    Key {
        /// The key file.
        path: PathBuf,
        /// What is wrong.
        facts: FileFacts,
    },
    /// A client found a counter that would make it wait or fail (see the module doc).
    #[error(
        "iceoryx2 node counter {} of instance '{instance}': {facts}; a node creation would wait on it forever. \
         Restart the daemon (it makes a new counter) or, as root, remove the file",
        path.display()
    )]
    Counter {
        /// The instance.
        instance: String,
        /// The counter file.
        path: PathBuf,
        /// What is wrong.
        facts: FileFacts,
    },
    /// The daemon drew [`MAX_KEYS`] keys and found each counter taken.
    #[error("no usable iceoryx2 node counter after {MAX_KEYS} keys; the last was {}: {facts}", path.display())]
    Exhausted {
        /// The last counter tried.
        path: PathBuf,
        /// What was wrong with it.
        facts: FileFacts,
    },
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> CounterError + '_ {
    move |error| CounterError::Io {
        path: path.to_owned(),
        error,
    }
}

/// The key file of `instance` in `root`.
pub fn key_path(root: &Path, instance: &str) -> PathBuf {
    root.join(format!("{INSTANCE_PREFIX}{instance}{KEY_FILE_SUFFIX}"))
}

fn facts(meta: &std::fs::Metadata, why: &'static str) -> FileFacts {
    FileFacts {
        owner: meta.uid(),
        mode: meta.mode() & 0o7777,
        len: meta.len(),
        why,
    }
}

/// Open `path` without following a symbolic link.
fn open_nofollow(path: &Path, write: bool) -> io::Result<File> {
    OpenOptions::new()
        .read(true)
        .write(write)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

/// The facts of a file that could not be opened (`lstat`), or a generic record.
fn facts_of_unopenable(path: &Path, why: &'static str) -> FileFacts {
    std::fs::symlink_metadata(path).map_or(
        FileFacts {
            owner: u32::MAX,
            mode: 0,
            len: 0,
            why,
        },
        |m| facts(&m, why),
    )
}

/// Reads the key at `path` if its owner passes `trusted` and no one else may write it.
/// `Ok(Err(facts))`: the file is there but refused; `Err`: I/O (e.g. `NotFound`).
fn read_key(path: &Path, trusted: impl Fn(u32) -> bool) -> io::Result<Result<(String, u32), FileFacts>> {
    let mut f = match open_nofollow(path, false) {
        Ok(f) => f,
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
            return Ok(Err(facts_of_unopenable(path, "a symbolic link")));
        }
        Err(e) => return Err(e),
    };
    let meta = f.metadata()?;
    if !meta.file_type().is_file() {
        return Ok(Err(facts(&meta, "not a regular file")));
    }
    if !trusted(meta.uid()) {
        return Ok(Err(facts(&meta, "owned by another user")));
    }
    if meta.mode() & 0o022 != 0 {
        return Ok(Err(facts(&meta, "writable by others")));
    }
    let mut text = String::new();
    // A key is 17 bytes; anything longer is not one.
    Read::by_ref(&mut f).take(64).read_to_string(&mut text).ok();
    let key = text.trim_end_matches('\n');
    if key.len() != 16
        || !key
            .bytes()
            .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
    {
        return Ok(Err(facts(&meta, "not a key (16 lowercase hex digits)")));
    }
    Ok(Ok((key.to_owned(), meta.uid())))
}

/// A fresh random key, 16 hex digits.
fn new_key() -> io::Result<String> {
    let mut bytes = [0u8; 8];
    File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(format!("{:016x}", u64::from_ne_bytes(bytes)))
}

/// Writes `key` to `path`: a temporary file made with `O_EXCL|O_NOFOLLOW` (mode 0600), fsynced, renamed
/// over the old key.
fn write_key(path: &Path, key: &str) -> Result<(), CounterError> {
    let tmp = path.with_extension(format!("tmp.{}", key));
    let result = (|| {
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&tmp)?;
        f.write_all(key.as_bytes())?;
        f.write_all(b"\n")?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_err(path))
}

/// Checks an open counter: a regular file of `owner`, not writable by others, of iceoryx2's size and version.
fn check_counter(f: &mut File, owner: u32) -> io::Result<Result<(), FileFacts>> {
    let meta = f.metadata()?;
    let refuse = |why| Ok(Err(facts(&meta, why)));
    if !meta.file_type().is_file() {
        return refuse("not a regular file");
    }
    if meta.uid() != owner {
        return refuse("owned by another user than the daemon's");
    }
    if meta.mode() & 0o022 != 0 {
        return refuse("writable by others");
    }
    if meta.len() != MGMT_LEN {
        return refuse("not 16 bytes long (truncated or not iceoryx2's)");
    }
    let mut word = [0u8; 8];
    f.read_exact(&mut word)?;
    if u64::from_ne_bytes(word) != version_word() {
        return refuse("not marked as initialized by iceoryx2 0.10 (overwritten?)");
    }
    Ok(Ok(()))
}

/// The daemon's side: makes sure its own counter exists at `path`. `Ok(Err(facts))`: the name is taken by
/// a file the daemon must not use (another user's, a link); the caller draws a new key.
fn ensure_own_counter(path: &Path) -> Result<Result<(), FileFacts>, CounterError> {
    let uid = euid();
    // Two rounds: a broken file of our own is removed and made again.
    for _ in 0..2 {
        match open_nofollow(path, false) {
            Ok(mut f) => match check_counter(&mut f, uid).map_err(io_err(path))? {
                Ok(()) => return Ok(Ok(())),
                Err(facts) if facts.owner == uid => {
                    tracing::warn!(
                        "iceoryx2 node counter {}: {facts}; removing it and making a new one",
                        path.display()
                    );
                    std::fs::remove_file(path).map_err(io_err(path))?;
                }
                Err(facts) => return Ok(Err(facts)),
            },
            Err(e) if e.kind() == io::ErrorKind::NotFound => match create_counter(path) {
                Ok(()) => return Ok(Ok(())),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io_err(path)(e)),
            },
            Err(e) if matches!(e.raw_os_error(), Some(libc::ELOOP | libc::EACCES | libc::EPERM)) => {
                return Ok(Err(facts_of_unopenable(path, "not ours to open")));
            }
            Err(e) => return Err(io_err(path)(e)),
        }
    }
    Ok(Err(facts_of_unopenable(path, "keeps coming back after removal")))
}

/// Creates the counter with iceoryx2's layout and its initialization protocol: not readable while written.
fn create_counter(path: &Path) -> io::Result<()> {
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o200)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)?;
    let mut bytes = [0u8; MGMT_LEN as usize];
    bytes[..8].copy_from_slice(&version_word().to_ne_bytes());
    f.write_all(&bytes)?;
    f.set_permissions(std::fs::Permissions::from_mode(0o600))
}

/// The daemon's counter for `instance` with iceoryx2 prefix `prefix` in its (resolved, checked) root:
/// reads or makes the key, then makes sure the counter is the daemon's own (see the module doc).
///
/// # Errors
/// [`CounterError::Io`] (the root not writable, `/dev/shm` missing), [`CounterError::Exhausted`].
pub fn prepare_daemon(root: &Path, instance: &str, prefix: &str) -> Result<NodeCounter, CounterError> {
    let uid = euid();
    let key_file = key_path(root, instance);
    let mut key = match read_key(&key_file, |owner| owner == uid) {
        Ok(Ok((key, _))) => Some(key),
        Ok(Err(facts)) => {
            tracing::warn!(
                "iceoryx2 node-counter key {}: {facts}; making a new one",
                key_file.display()
            );
            None
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => None,
        Err(e) => return Err(io_err(&key_file)(e)),
    };
    let mut last = None;
    for _ in 0..MAX_KEYS {
        let k = match key.take() {
            Some(k) => k,
            None => {
                let k = new_key().map_err(io_err(&key_file))?;
                write_key(&key_file, &k)?;
                k
            }
        };
        let counter = NodeCounter::new(prefix, k);
        match ensure_own_counter(&counter.path)? {
            Ok(()) => return Ok(counter),
            Err(facts) => {
                tracing::warn!(
                    "iceoryx2 node counter {}: {facts}; not used, drawing a new key",
                    counter.path.display()
                );
                last = Some((counter.path, facts));
            }
        }
    }
    let (path, facts) = last.unwrap_or_else(|| (key_file, facts_of_unopenable(Path::new(SHM_DIR), "none")));
    Err(CounterError::Exhausted { path, facts })
}

/// A client's check of the counter of `instance` in the (resolved) root `root`, whose owner is the
/// daemon's user: the key must be that user's (or this process's), the counter that user's regular
/// 16-byte file, not writable by others, marked initialized.
///
/// # Errors
/// [`CounterError::KeyMissing`], [`CounterError::Key`], [`CounterError::Counter`], [`CounterError::Io`]
/// (`PermissionDenied` when this user may not read the key).
pub fn check_client(root: &Path, instance: &str, prefix: &str) -> Result<NodeCounter, CounterError> {
    let uid = euid();
    let root_owner = std::fs::metadata(root).map_err(io_err(root))?.uid();
    let key_file = key_path(root, instance);
    let (key, owner) = match read_key(&key_file, |owner| owner == uid || owner == root_owner) {
        Ok(Ok(k)) => k,
        Ok(Err(facts)) => {
            return Err(CounterError::Key {
                path: key_file,
                facts,
            });
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(CounterError::KeyMissing { path: key_file });
        }
        Err(e) => return Err(io_err(&key_file)(e)),
    };
    let counter = NodeCounter::new(prefix, key);
    let refused = |facts| CounterError::Counter {
        instance: instance.to_owned(),
        path: counter.path.clone(),
        facts,
    };
    let mut f = match open_nofollow(&counter.path, false) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(refused(FileFacts {
                owner,
                mode: 0,
                len: 0,
                why: "missing (removed while the daemon runs?)",
            }));
        }
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
            return Err(refused(facts_of_unopenable(&counter.path, "a symbolic link")));
        }
        Err(e) => return Err(io_err(&counter.path)(e)),
    };
    match check_counter(&mut f, owner).map_err(io_err(&counter.path))? {
        Ok(()) => Ok(counter),
        Err(facts) => Err(refused(facts)),
    }
}

/// The facts of the file at `path` now, for a message after a timeout.
pub fn describe(path: &Path) -> String {
    match std::fs::symlink_metadata(path) {
        Ok(m) => format!(
            "owner uid {}, mode {:04o}, {} bytes",
            m.uid(),
            m.mode() & 0o7777,
            m.len()
        ),
        Err(e) => format!("{e}"),
    }
}

#[cfg(test)]
#[path = "counter_tests.rs"]
mod tests;
