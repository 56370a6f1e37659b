//! Where an instance's iceoryx2 files live: the root directory, and the prefix derived from it.
//!
//! iceoryx2 keeps a daemon's metadata (node and service files) under a root directory, and the first
//! process to use a root creates its subdirectories readable by its own user only; its shared memory
//! lives in the one flat `/dev/shm`. So a single machine-wide root (iceoryx2's default `/tmp/iceoryx2`)
//! breaks as soon as two users run rtd, and two users' instances of the same name would share one
//! iceoryx2 domain in `/dev/shm` (its names and its world-writable node counter, `…global_mgmt`; the
//! segments themselves carry node ids, so it is the domain that is shared, not a segment). Each
//! daemon therefore gets a root of its own:
//!
//! | who                         | root                                        | set by                    |
//! |-----------------------------|---------------------------------------------|---------------------------|
//! | anyone, explicitly          | the path given                              | [`IPC_ROOT_ENV`] or code  |
//! | the system service          | [`SYSTEM_IPC_ROOT`] (`/run/rtd`)            | `rtd.service` sets the env|
//! | an ordinary user            | `$XDG_RUNTIME_DIR/rtd`                      | the user's session        |
//! | a user without a session    | `/tmp/rtd-<uid>`, mode 0700, owned by the user | fallback               |
//!
//! and every file and shm name of an instance starts with `rtd_<instance>_<hash of the root>_`, so
//! instances of the same name under different roots never meet in `/dev/shm`.
//!
//! A daemon uses the explicit root if one is set, else its user's ([`IpcRoot::prepare`] creates it
//! and refuses one that another user owns or could write). A client tries, in order, the explicit
//! root only if one is set; else its user's root, then the system service's — the first where a
//! daemon of the instance is running wins (see `rtd_ipc::viewer`).
//!
//! This module does not talk to iceoryx2 beyond building its path and prefix values, and it does not
//! decide which root a client ends up with (that needs a probe of the services, in `rtd_ipc::viewer`).

use std::ffi::OsString;
use std::fmt;
use std::io;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Component, Path, PathBuf};

use rtd_ipc_types::service::{
    FALLBACK_IPC_ROOT_PREFIX, INSTANCE_PREFIX, IPC_ROOT_ENV, MAX_IPC_ROOT_LEN, SYSTEM_IPC_ROOT,
    USER_IPC_ROOT_DIR,
};

/// How a root was chosen; shown in messages so an operator knows which rule applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RootKind {
    /// Set in code with [`crate::IpcConfig::with_root`].
    Explicit,
    /// From the environment variable [`IPC_ROOT_ENV`] (`RTD_IPC_ROOT`).
    Env,
    /// The user's runtime directory, `$XDG_RUNTIME_DIR/rtd`.
    UserRuntime,
    /// The user's fallback directory `/tmp/rtd-<uid>` (no `$XDG_RUNTIME_DIR`).
    UserFallback,
    /// The system service's [`SYSTEM_IPC_ROOT`].
    System,
}

impl RootKind {
    /// True for the roots a user's own processes create ([`RootKind::UserRuntime`],
    /// [`RootKind::UserFallback`]): these must belong to the user and be writable by no one else.
    pub fn is_private(self) -> bool {
        matches!(self, Self::UserRuntime | Self::UserFallback)
    }
}

impl fmt::Display for RootKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Explicit => "set by the program",
            Self::Env => "from RTD_IPC_ROOT",
            Self::UserRuntime => "your runtime dir",
            Self::UserFallback => "your fallback dir",
            Self::System => "the system service's",
        })
    }
}

/// One iceoryx2 root directory and why it was chosen.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct IpcRoot {
    /// Absolute path, lexically normalized (no `.`, no trailing `/`).
    pub path: PathBuf,
    /// The rule that chose it.
    pub kind: RootKind,
}

/// Why a root directory cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RootError {
    /// The path is relative (`RTD_IPC_ROOT` must be absolute).
    #[error("iceoryx2 root {} ({kind}) is not an absolute path", path.display())]
    Relative {
        /// The path as given.
        path: PathBuf,
        /// Where it came from.
        kind: RootKind,
    },
    /// The path is longer than iceoryx2 allows below its 255-byte file paths, or not UTF-8, or holds
    /// characters iceoryx2 refuses (NUL, control characters, `<>"|?*`).
    #[error(
        "iceoryx2 root {} ({kind}) is unusable: use an absolute UTF-8 path of at most {MAX_IPC_ROOT_LEN} bytes \
         without control characters or <>\"|?*",
        path.display()
    )]
    Unusable {
        /// The path.
        path: PathBuf,
        /// Where it came from.
        kind: RootKind,
    },
    /// The directory could not be created or inspected.
    #[error("cannot create or inspect iceoryx2 root {} ({kind}): {error}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// Where it came from.
        kind: RootKind,
        /// What the OS said.
        error: io::ErrorKind,
    },
    /// The path exists and is not a directory (or is a symbolic link, which a private root must not be).
    #[error("iceoryx2 root {} ({kind}) exists and is not a directory (symbolic links are refused)", path.display())]
    NotDirectory {
        /// The path.
        path: PathBuf,
        /// Where it came from.
        kind: RootKind,
    },
    /// A private root belongs to another user: someone may have planted it to read or feed this user's
    /// daemon.
    #[error(
        "iceoryx2 root {} belongs to uid {owner}, not to you (uid {uid}): remove it or set RTD_IPC_ROOT",
        path.display()
    )]
    Owner {
        /// The path.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's effective uid.
        uid: u32,
    },
    /// The instance prefix does not fit an iceoryx2 file name (cannot happen for a validated instance
    /// name; reported rather than unwrapped).
    #[error("the iceoryx2 prefix {prefix} is not a valid file name")]
    Prefix {
        /// The prefix.
        prefix: String,
    },
    /// A private root is writable by group or others.
    #[error("iceoryx2 root {} has mode {mode:04o}, writable by others: run `chmod 700` on it", path.display())]
    Mode {
        /// The path.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
}

/// The effective uid of this process.
pub(crate) fn euid() -> u32 {
    nix::unistd::geteuid().as_raw()
}

impl IpcRoot {
    /// The root named explicitly by [`IPC_ROOT_ENV`], if the variable is set and not empty.
    pub fn from_env() -> Option<Self> {
        std::env::var_os(IPC_ROOT_ENV)
            .filter(|v| !v.is_empty())
            .map(|v| Self::new(v, RootKind::Env))
    }

    /// The current user's root: `$XDG_RUNTIME_DIR/rtd` if that variable holds an absolute path,
    /// else `/tmp/rtd-<euid>`.
    pub fn user() -> Self {
        Self::user_from(std::env::var_os("XDG_RUNTIME_DIR"), euid())
    }

    /// [`IpcRoot::user`] for a given `$XDG_RUNTIME_DIR` value and uid (pure; for tests).
    pub fn user_from(xdg_runtime_dir: Option<OsString>, uid: u32) -> Self {
        // The XDG spec: a relative or empty value is to be ignored.
        match xdg_runtime_dir.map(PathBuf::from).filter(|p| p.is_absolute()) {
            Some(dir) => Self::new(dir.join(USER_IPC_ROOT_DIR), RootKind::UserRuntime),
            None => Self::new(format!("{FALLBACK_IPC_ROOT_PREFIX}{uid}"), RootKind::UserFallback),
        }
    }

    /// The system service's root, [`SYSTEM_IPC_ROOT`].
    pub fn system() -> Self {
        Self::new(SYSTEM_IPC_ROOT, RootKind::System)
    }

    /// A root at `path` (normalized lexically: `.` components and trailing slashes dropped).
    pub fn new(path: impl Into<PathBuf>, kind: RootKind) -> Self {
        Self {
            path: normalize(&path.into()),
            kind,
        }
    }

    /// Checks the path is one iceoryx2 accepts (absolute, UTF-8, short enough, allowed characters).
    ///
    /// # Errors
    /// [`RootError::Relative`] or [`RootError::Unusable`].
    pub fn validate(&self) -> Result<&str, RootError> {
        if !self.path.is_absolute() {
            return Err(RootError::Relative {
                path: self.path.clone(),
                kind: self.kind,
            });
        }
        let unusable = || RootError::Unusable {
            path: self.path.clone(),
            kind: self.kind,
        };
        let text = self.path.to_str().ok_or_else(unusable)?;
        let refused = |b: u8| b < 0x20 || b == 0x7f || b"<>\"|?*".contains(&b);
        if text.len() > MAX_IPC_ROOT_LEN || text.bytes().any(refused) {
            return Err(unusable());
        }
        Ok(text)
    }

    /// Make the directory ready for a daemon: validate the path, create it (mode 0700; parents as
    /// needed unless it is private) if missing, then [check](IpcRoot::check) it: for a private root
    /// ([`RootKind::is_private`]) that it is a real directory owned by this user and writable by no one
    /// else. Explicit and system roots may be shared by a group, so only their existence as a directory
    /// is checked.
    ///
    /// # Errors
    /// Any [`RootError`].
    pub fn prepare(&self) -> Result<(), RootError> {
        self.validate()?;
        let io_error = |e: io::Error| RootError::Io {
            path: self.path.clone(),
            kind: self.kind,
            error: e.kind(),
        };
        match std::fs::DirBuilder::new()
            .recursive(!self.kind.is_private())
            .mode(0o700)
            .create(&self.path)
        {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(io_error(e)),
        }
        self.check()
    }

    /// Checks an existing root the way [`IpcRoot::prepare`] does, without creating anything: a
    /// directory, and for a private root a real one (not a symbolic link) that this user owns and no one
    /// else may write. A client uses it so that it never talks to a daemon in a `/tmp/rtd-<uid>` that
    /// someone else planted.
    ///
    /// # Errors
    /// [`RootError::Io`] (e.g. `NotFound`), [`RootError::NotDirectory`], [`RootError::Owner`],
    /// [`RootError::Mode`], or a [validation](IpcRoot::validate) error.
    pub fn check(&self) -> Result<(), RootError> {
        self.validate()?;
        let io_error = |e: io::Error| RootError::Io {
            path: self.path.clone(),
            kind: self.kind,
            error: e.kind(),
        };
        // lstat: a symbolic link in place of a private root is refused, not followed.
        let meta = std::fs::symlink_metadata(&self.path).map_err(io_error)?;
        let is_dir = if self.kind.is_private() {
            meta.file_type().is_dir()
        } else {
            std::fs::metadata(&self.path).map_err(io_error)?.is_dir()
        };
        if !is_dir {
            return Err(RootError::NotDirectory {
                path: self.path.clone(),
                kind: self.kind,
            });
        }
        if self.kind.is_private() {
            let uid = euid();
            if meta.uid() != uid {
                return Err(RootError::Owner {
                    path: self.path.clone(),
                    owner: meta.uid(),
                    uid,
                });
            }
            let mode = meta.mode() & 0o7777;
            if mode & 0o022 != 0 {
                return Err(RootError::Mode {
                    path: self.path.clone(),
                    mode,
                });
            }
        }
        Ok(())
    }

    /// The same root with its path resolved by the file system (symbolic links and `..` followed), so
    /// that two spellings of one directory (`/var/run/rtd`, `/run/rtd`) give one prefix. The directory
    /// must exist.
    ///
    /// # Errors
    /// The OS error of `realpath` (`NotFound`, `PermissionDenied`, ...).
    pub fn resolve(&self) -> io::Result<Self> {
        Ok(Self {
            path: std::fs::canonicalize(&self.path)?,
            kind: self.kind,
        })
    }

    /// The iceoryx2 prefix of `instance` under this root: `rtd_<instance>_<8 hex digits>_`, the hex
    /// digits being a hash (FNV-1a, folded to 32 bits) of the path, which should be
    /// [resolved](IpcRoot::resolve) first. Stable across builds and machines, so a client computes the
    /// daemon's prefix from the root it finds the daemon in.
    pub fn prefix(&self, instance: &str) -> String {
        format!("{INSTANCE_PREFIX}{instance}_{:08x}_", root_hash(&self.path))
    }
}

impl fmt::Display for IpcRoot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.path.display(), self.kind)
    }
}

/// `path` without `.` components and trailing slashes (`..` is kept: resolving it needs the file system).
fn normalize(path: &Path) -> PathBuf {
    path.components().filter(|c| *c != Component::CurDir).collect()
}

/// FNV-1a over the path's bytes, the 64-bit result folded to 32 bits.
fn root_hash(path: &Path) -> u32 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let h = path
        .as_os_str()
        .as_bytes()
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME));
    // Truncation is the point: the upper half is folded into the lower.
    #[allow(clippy::cast_possible_truncation)]
    let folded = (h ^ (h >> 32)) as u32;
    folded
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn the_user_root_follows_xdg_and_falls_back_per_uid() {
        let r = IpcRoot::user_from(Some("/run/user/1000".into()), 1000);
        assert_eq!(r.path, Path::new("/run/user/1000/rtd"));
        assert_eq!(r.kind, RootKind::UserRuntime);
        for xdg in [None, Some(OsString::new()), Some("relative/dir".into())] {
            let r = IpcRoot::user_from(xdg, 65534);
            assert_eq!(r.path, Path::new("/tmp/rtd-65534"));
            assert_eq!(r.kind, RootKind::UserFallback);
        }
    }

    #[test]
    fn prefixes_differ_by_root_and_instance_and_ignore_spelling() {
        let a = IpcRoot::new("/tmp/rtd-0", RootKind::UserFallback);
        let b = IpcRoot::new("/tmp/rtd-65534", RootKind::UserFallback);
        let a_again = IpcRoot::new("/tmp/./rtd-0/", RootKind::Env);
        assert_eq!(a.prefix("default"), a_again.prefix("default"));
        assert_ne!(a.prefix("default"), b.prefix("default"));
        assert_ne!(a.prefix("default"), a.prefix("other"));
        let p = a.prefix("default");
        assert!(p.starts_with("rtd_default_") && p.ends_with('_'), "{p}");
        assert_eq!(p.len(), "rtd_default_".len() + 9);
        // Pinned (computed independently with Python's FNV-1a): a client built later must compute the
        // same prefix as today's daemon.
        assert_eq!(IpcRoot::system().prefix("default"), "rtd_default_6ea733ce_");
        assert_eq!(root_hash(Path::new("")), 0xcbf2_9ce4 ^ 0x8422_2325);
    }

    #[test]
    fn paths_iceoryx2_would_refuse_are_refused() {
        assert!(matches!(
            IpcRoot::new("rel/dir", RootKind::Env).validate(),
            Err(RootError::Relative { .. })
        ));
        let long = format!("/{}", "x".repeat(MAX_IPC_ROOT_LEN));
        for bad in [long.as_str(), "/tmp/a|b", "/tmp/a\nb"] {
            assert!(
                matches!(
                    IpcRoot::new(bad, RootKind::Env).validate(),
                    Err(RootError::Unusable { .. })
                ),
                "{bad:?}"
            );
        }
        assert_eq!(IpcRoot::system().validate().unwrap(), "/run/rtd");
    }

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rtd-root-test-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_private_root_is_created_0700_and_must_stay_private() {
        let dir = scratch("private");
        let root = IpcRoot::new(&dir, RootKind::UserFallback);
        root.prepare().unwrap();
        let meta = std::fs::metadata(&dir).unwrap();
        assert_eq!(meta.permissions().mode() & 0o777, 0o700);
        root.prepare().unwrap(); // idempotent
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(matches!(root.prepare(), Err(RootError::Mode { mode: 0o777, .. })));
        std::fs::remove_dir(&dir).unwrap();
        // A symlink (to a directory we own) in place of the root is refused.
        let target = scratch("target");
        std::fs::create_dir(&target).unwrap();
        std::os::unix::fs::symlink(&target, &dir).unwrap();
        assert!(matches!(root.prepare(), Err(RootError::NotDirectory { .. })));
        std::fs::remove_file(&dir).unwrap();
        std::fs::remove_dir(&target).unwrap();
        // A private root is created as one directory: its parent must exist.
        let nested = IpcRoot::new(scratch("missing-parent").join("rtd"), RootKind::UserRuntime);
        assert!(matches!(
            nested.prepare(),
            Err(RootError::Io {
                error: io::ErrorKind::NotFound,
                ..
            })
        ));
    }

    #[test]
    fn an_explicit_root_may_be_nested_and_shared() {
        let base = scratch("explicit");
        let root = IpcRoot::new(base.join("a/b"), RootKind::Env);
        root.prepare().unwrap();
        // Group-writable is the owner's choice for an explicit root.
        std::fs::set_permissions(&root.path, std::fs::Permissions::from_mode(0o770)).unwrap();
        root.prepare().unwrap();
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn check_creates_nothing() {
        let dir = scratch("check");
        let root = IpcRoot::new(&dir, RootKind::UserFallback);
        assert!(matches!(
            root.check(),
            Err(RootError::Io {
                error: io::ErrorKind::NotFound,
                ..
            })
        ));
        assert!(!dir.exists());
        root.prepare().unwrap();
        root.check().unwrap();
        std::fs::remove_dir(&dir).unwrap();
    }

    #[test]
    fn a_private_root_of_another_user_is_refused() {
        if euid() != 0 {
            rtd_test_support::skip(
                "a_private_root_of_another_user_is_refused",
                "needs root to chown a directory to another user",
            );
            return;
        }
        let dir = scratch("foreign");
        std::fs::create_dir(&dir).unwrap();
        std::os::unix::fs::chown(&dir, Some(65534), None).unwrap();
        let err = IpcRoot::new(&dir, RootKind::UserFallback).prepare().unwrap_err();
        assert!(
            matches!(
                err,
                RootError::Owner {
                    owner: 65534,
                    uid: 0,
                    ..
                }
            ),
            "{err:?}"
        );
        std::fs::remove_dir(&dir).unwrap();
    }
}
