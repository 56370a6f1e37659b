//! Where the state file lives by default, whether it may be trusted, and how it is replaced safely.
//!
//! - **Default location** ([`default_path`]): `$STATE_DIRECTORY` (systemd's `StateDirectory=rtd`, i.e.
//!   `/var/lib/rtd`), else `$XDG_STATE_HOME/rtd`, else `$HOME/.local/state/rtd`; the file is
//!   `<instance>.state.toml`, so two instances never share one. A missing per-user directory is created
//!   mode 0700.
//! - **Trust** ([`check_location`]): the directory and the file (if it exists) must belong to this user
//!   (the directory may also be root's), must not be writable by others or by a group other than this
//!   process's, and the file must be a regular file, not a symbolic link. Otherwise another user could
//!   plant a homing (a joint 3 rad off its zero) or swap the file between two starts.
//! - **Atomic replace** ([`replace`]): a temporary `<file>.tmp.<pid>.<n>` made with
//!   `O_CREAT|O_EXCL|O_NOFOLLOW` (mode 0600; a name that exists, e.g. a planted symbolic link, is skipped
//!   for the next `n`), written, `fsync`ed, renamed over the file, then the directory `fsync`ed.
//!
//! The file's content is `persist`'s.

use std::ffi::OsString;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The directory under `$XDG_STATE_HOME` (or `~/.local/state`) that holds rtd's state files.
pub const STATE_DIR_NAME: &str = "rtd";
/// The default state file's name after the instance name.
pub const STATE_FILE_SUFFIX: &str = ".state.toml";

/// Why a state file location is not trusted (or could not be inspected).
#[derive(Debug, thiserror::Error)]
pub enum LocationError {
    /// No state directory is known: none of the environment variables is set.
    #[error(
        "no state directory: none of STATE_DIRECTORY, XDG_STATE_HOME (absolute) and HOME is set; set state_file \
         in the configuration or --state-file"
    )]
    NoDefault,
    /// The path, or its directory, cannot be inspected or created.
    #[error("state file {}: {what}: {error}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The step.
        what: &'static str,
        /// What the OS said.
        error: io::Error,
    },
    /// The file or its directory may be written by someone else, or is not what it should be.
    #[error("state file {}: {kind} {} is {problem} ({facts}); {fix}", path.display(), target.display())]
    Untrusted {
        /// The state file.
        path: PathBuf,
        /// `"directory"` or `"file"`.
        kind: &'static str,
        /// The directory or the file.
        target: PathBuf,
        /// What is wrong.
        problem: &'static str,
        /// Owner, group and mode.
        facts: Facts,
        /// What to do.
        fix: &'static str,
    },
}

/// Owner, group and permission bits of a file, for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Facts {
    /// Owner uid.
    pub uid: u32,
    /// Group gid.
    pub gid: u32,
    /// Permission bits.
    pub mode: u32,
}

impl fmt::Display for Facts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "owner uid {}, group gid {}, mode {:04o}",
            self.uid, self.gid, self.mode
        )
    }
}

impl From<&fs::Metadata> for Facts {
    fn from(m: &fs::Metadata) -> Self {
        Self {
            uid: m.uid(),
            gid: m.gid(),
            mode: m.mode() & 0o7777,
        }
    }
}

/// The state directory from the environment's values (pure; for tests): `STATE_DIRECTORY` (systemd; the
/// first of a colon-separated list), else an absolute `XDG_STATE_HOME` + `rtd`, else `HOME` +
/// `.local/state/rtd`.
pub fn default_dir_from(
    state_directory: Option<OsString>,
    xdg_state_home: Option<OsString>,
    home: Option<OsString>,
) -> Option<PathBuf> {
    let absolute = |v: Option<OsString>| v.map(PathBuf::from).filter(|p| p.is_absolute());
    if let Some(dir) = state_directory.and_then(|v| {
        let first = v.to_string_lossy().split(':').next().map(PathBuf::from);
        first.filter(|p| p.is_absolute())
    }) {
        return Some(dir);
    }
    if let Some(dir) = absolute(xdg_state_home) {
        return Some(dir.join(STATE_DIR_NAME));
    }
    absolute(home).map(|h| h.join(".local/state").join(STATE_DIR_NAME))
}

/// The default state file of `instance` (see the module doc); `None` if no directory is known.
pub fn default_path(instance: &str) -> Option<PathBuf> {
    default_dir_from(
        std::env::var_os("STATE_DIRECTORY"),
        std::env::var_os("XDG_STATE_HOME"),
        std::env::var_os("HOME"),
    )
    .map(|d| d.join(format!("{instance}{STATE_FILE_SUFFIX}")))
}

/// Creates the default directory of `path` if it is missing (mode 0700, parents as needed).
///
/// # Errors
/// [`LocationError::Io`].
pub fn create_default_dir(path: &Path) -> Result<(), LocationError> {
    let dir = parent(path);
    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(&dir)
        .map_err(|error| LocationError::Io {
            path: path.to_owned(),
            what: "creating its directory",
            error,
        })
}

fn parent(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    }
}

fn ids() -> (u32, u32) {
    (nix::unistd::geteuid().as_raw(), nix::unistd::getegid().as_raw())
}

/// Checks that `path`'s directory and `path` itself (if it exists) may be trusted (see the module doc).
///
/// # Errors
/// [`LocationError::Untrusted`] naming the directory or file, its owner and mode, and the fix;
/// [`LocationError::Io`] if they cannot be inspected.
pub fn check_location(path: &Path) -> Result<(), LocationError> {
    let (uid, gid) = ids();
    let dir = parent(path);
    let io = |what, error| LocationError::Io {
        path: path.to_owned(),
        what,
        error,
    };
    let untrusted = |kind, target: &Path, problem, meta: &fs::Metadata, fix| LocationError::Untrusted {
        path: path.to_owned(),
        kind,
        target: target.to_owned(),
        problem,
        facts: Facts::from(meta),
        fix,
    };
    let foreign_write = |m: &fs::Metadata| m.mode() & 0o002 != 0 || (m.mode() & 0o020 != 0 && m.gid() != gid);
    let d = fs::metadata(&dir).map_err(|e| io("inspecting its directory", e))?;
    if d.uid() != uid && d.uid() != 0 {
        return Err(untrusted(
            "directory",
            &dir,
            "owned by another user",
            &d,
            "put state_file in a directory of your own (or leave the key out for the per-user default)",
        ));
    }
    if foreign_write(&d) {
        return Err(untrusted(
            "directory",
            &dir,
            "writable by others",
            &d,
            "another user could plant or swap the file there: put state_file in a directory only you can write \
             (or leave the key out for the per-user default)",
        ));
    }
    match fs::symlink_metadata(path) {
        Ok(f) if f.file_type().is_symlink() => Err(untrusted(
            "file",
            path,
            "a symbolic link",
            &f,
            "remove the link; the daemon writes a regular file there",
        )),
        Ok(f) if !f.file_type().is_file() => Err(untrusted(
            "file",
            path,
            "not a regular file",
            &f,
            "state_file must name a file",
        )),
        Ok(f) if f.uid() != uid => Err(untrusted(
            "file",
            path,
            "owned by another user",
            &f,
            "someone else wrote this homing: remove the file (the joints start unhomed) or chown it",
        )),
        Ok(f) if foreign_write(&f) => Err(untrusted(
            "file",
            path,
            "writable by others",
            &f,
            "run `chmod 600` on it, or remove it (the joints start unhomed)",
        )),
        Ok(_) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io("inspecting it", e)),
    }
}

/// Distinguishes temporaries of one process.
static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Replaces `path` with `content` atomically (see the module doc). The old file is untouched on error.
///
/// # Errors
/// The OS error of the step that failed.
pub fn replace(path: &Path, content: &[u8]) -> io::Result<()> {
    let dir = parent(path);
    let name = path.file_name().unwrap_or_default();
    let (tmp, mut f) = loop {
        let mut tmp_name = name.to_owned();
        let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        tmp_name.push(format!(".tmp.{}.{n}", std::process::id()));
        let tmp = dir.join(tmp_name);
        match OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&tmp)
        {
            Ok(f) => break (tmp, f),
            // Someone's file or link at that name: not ours to touch, take the next.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && n < 1_000_000 => {}
            Err(e) => return Err(e),
        }
    };
    let result = (|| {
        f.write_all(content)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        File::open(&dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rtd-persist-file-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        fs::set_permissions(&d, fs::Permissions::from_mode(0o755)).unwrap();
        d
    }

    #[test]
    fn the_default_is_the_service_dir_else_xdg_else_home_and_never_the_working_dir() {
        let some = |s: &str| Some(OsString::from(s));
        assert_eq!(
            default_dir_from(some("/var/lib/rtd"), some("/x"), some("/home/a")),
            Some(PathBuf::from("/var/lib/rtd"))
        );
        assert_eq!(
            default_dir_from(some("/var/lib/rtd:/var/lib/other"), None, None),
            Some(PathBuf::from("/var/lib/rtd"))
        );
        assert_eq!(
            default_dir_from(None, some("/home/a/.state"), some("/home/a")),
            Some(PathBuf::from("/home/a/.state/rtd"))
        );
        assert_eq!(
            default_dir_from(some("rel"), some("relative"), some("/home/a")),
            Some(PathBuf::from("/home/a/.local/state/rtd"))
        );
        assert_eq!(default_dir_from(None, None, some("rel")), None);
        assert_eq!(default_dir_from(None, None, None), None);
    }

    #[test]
    fn a_directory_others_can_write_is_refused_with_its_mode_and_the_fix() {
        let d = scratch("worldwritable");
        fs::set_permissions(&d, fs::Permissions::from_mode(0o1777)).unwrap();
        let err = check_location(&d.join("s.toml")).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("writable by others") && text.contains("mode 1777"),
            "{text}"
        );
        assert!(text.contains(d.to_str().unwrap()), "{text}");
        fs::set_permissions(&d, fs::Permissions::from_mode(0o755)).unwrap();
        check_location(&d.join("s.toml")).unwrap();
        fs::write(d.join("s.toml"), "x").unwrap();
        fs::set_permissions(d.join("s.toml"), fs::Permissions::from_mode(0o666)).unwrap();
        assert!(
            check_location(&d.join("s.toml"))
                .unwrap_err()
                .to_string()
                .contains("chmod 600")
        );
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_link_in_place_of_the_file_is_refused() {
        let d = scratch("link");
        std::os::unix::fs::symlink("/etc/passwd", d.join("s.toml")).unwrap();
        let err = check_location(&d.join("s.toml")).unwrap_err();
        assert!(err.to_string().contains("symbolic link"), "{err}");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn replace_skips_a_planted_temporary_link_and_never_writes_through_it() {
        // A link planted at every name this process would try next: replace must not follow any of them.
        let d = scratch("tmplink");
        let victim = d.join("victim");
        fs::write(&victim, "precious").unwrap();
        let next = TMP_COUNTER.load(Ordering::Relaxed);
        for n in next..next + 8 {
            std::os::unix::fs::symlink(&victim, d.join(format!("s.toml.tmp.{}.{n}", std::process::id())))
                .unwrap();
        }
        replace(&d.join("s.toml"), b"new").unwrap();
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(fs::read_to_string(d.join("s.toml")).unwrap(), "new");
        assert_eq!(
            fs::metadata(d.join("s.toml")).unwrap().permissions().mode() & 0o777,
            0o600
        );
        let _ = fs::remove_dir_all(&d);
    }
}
