//! What a client found in the roots it looked in: [`Found`] per root, [`Looked`], and the list
//! [`LookedIn`] that `ClientError::NotRunning` shows. Pure data and messages; the looking is
//! `rtd_ipc::viewer`'s.

use iceoryx2::service::ServiceDetailsError;

use super::root::IpcRoot;

/// What a client found in one root it looked in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Found {
    /// The directory does not exist: no daemon ever ran there.
    NoDirectory,
    /// The directory exists but holds no command service of this instance.
    NoService,
    /// The instance's command service exists but no daemon serves it (stopped or crashed; the next
    /// daemon on this instance cleans it up).
    NotServed,
    /// A daemon serves commands but has not created all its topics yet (it is starting: try again).
    Starting,
    /// This user may not read the directory or the service's files. iceoryx2 0.10 creates them
    /// readable by their owner only, so a daemon can be reached by its own user and by root.
    PermissionDenied,
    /// The path cannot be an iceoryx2 root (relative, too long, refused characters, not a directory).
    Unusable,
    /// A private root (`/tmp/rtd-<uid>`, `$XDG_RUNTIME_DIR/rtd`) that belongs to another user: not
    /// looked into, since whoever planted it could serve a fake daemon.
    Foreign {
        /// Its owner's uid.
        owner: u32,
    },
    /// A private root that group or others may write: not looked into (`chmod 700` it).
    Insecure {
        /// Its permission bits.
        mode: u32,
    },
    /// The daemon was reached here and has gone away since.
    Stopped,
    /// iceoryx2 failed otherwise (its error's name).
    Failed(&'static str),
}

impl core::fmt::Display for Found {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NoDirectory => f.write_str("no such directory"),
            Self::NoService => f.write_str("no daemon of this instance"),
            Self::NotServed => f.write_str("services left by a daemon that is not running"),
            Self::Starting => f.write_str("a daemon is starting (not all its services are up yet)"),
            Self::PermissionDenied => {
                f.write_str("permission denied (a daemon is reachable by its own user and root only)")
            }
            Self::Unusable => f.write_str("not a usable iceoryx2 root"),
            Self::Foreign { owner } => write!(f, "belongs to uid {owner}, not to you: ignored"),
            Self::Insecure { mode } => write!(f, "mode {mode:04o} lets others write it: ignored"),
            Self::Stopped => f.write_str("the daemon stopped"),
            Self::Failed(detail) => write!(f, "iceoryx2 error {detail}"),
        }
    }
}

/// One root a client looked in, and what it found there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Looked {
    /// The root (as configured, not resolved).
    pub root: IpcRoot,
    /// What was there.
    pub found: Found,
}

impl core::fmt::Display for Looked {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.root, self.found)
    }
}

/// The `looked` list of [`ClientError::NotRunning`], displayed as `a; b; c`.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct LookedIn(pub Vec<Looked>);

impl core::fmt::Display for LookedIn {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        for (i, l) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{l}")?;
        }
        Ok(())
    }
}

pub(crate) fn details_found(e: ServiceDetailsError) -> Found {
    match e {
        ServiceDetailsError::InsufficientPermissions => Found::PermissionDenied,
        ServiceDetailsError::VersionMismatch => Found::Failed("VersionMismatch (another iceoryx2 version)"),
        ServiceDetailsError::FailedToDeserializeStaticServiceInfo => {
            Found::Failed("FailedToDeserializeStaticServiceInfo")
        }
        _ => Found::Failed("ServiceDetailsError"),
    }
}
