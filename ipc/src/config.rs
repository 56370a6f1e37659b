//! Which daemon instance to talk to, where its iceoryx2 files live, and how long node creation and the
//! statistics thread's poll may take.
//!
//! An instance is a name; a daemon of it keeps its iceoryx2 metadata under a root directory and names
//! its files and shared memory `rtd_<instance>_<root hash>_` (see [`crate::IpcRoot`] for the
//! roots and why), so several daemons, users and test runs coexist on one machine without seeing each
//! other. The service names inside an instance are always the same (`rtd_ipc_types::service`).
//!
//! The root is chosen when the daemon starts or a client connects, not when the config is made: an
//! explicit [`IpcConfig::with_root`], else the environment variable `RTD_IPC_ROOT`, else the daemon
//! uses its user's root and a client searches its user's root and then the system service's
//! (`/run/rtd`).

use std::path::PathBuf;

use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, Path as IoxPath, SemanticString};
use rtd_ipc_types::service::{self, MAX_INSTANCE_LEN};

use super::counter::{self, CounterError, NodeCounter};
use super::root::{IpcRoot, RootError, RootKind};

/// An instance name that is not `1..=MAX_INSTANCE_LEN` of `[A-Za-z0-9_-]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid instance name ({len} bytes): use 1..={MAX_INSTANCE_LEN} of ASCII letters, digits, '-' and '_'"
)]
pub struct InstanceNameError {
    /// Length of the rejected name, bytes.
    pub len: usize,
}

/// IPC settings shared by the daemon side ([`crate::DaemonSetup`]) and the clients ([`crate::Viewer`], [`crate::Client`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IpcConfig {
    instance: String,
    /// Root set in code; wins over `RTD_IPC_ROOT`.
    root: Option<PathBuf>,
    /// How long the daemon's statistics thread sleeps between polls of its ring (statistics come a few
    /// times a second; the state and the commands do not pass through it). Default 10 ms.
    pub poll_interval: Duration,
    /// How long creating the iceoryx2 node may take, in the daemon ([`crate::DaemonSetup`],
    /// [`crate::RtPorts::create`]) and in [`crate::Viewer::connect`], before either gives up naming the node
    /// counter (see [`crate::counter`]). Default 5 s; `jog` sets its `--timeout`.
    pub node_timeout: Duration,
}

impl IpcConfig {
    /// Default [`IpcConfig::poll_interval`].
    pub const DEFAULT_POLL_INTERVAL: Duration = Duration::from_millis(10);
    /// Default [`IpcConfig::node_timeout`].
    pub const DEFAULT_NODE_TIMEOUT: Duration = Duration::from_secs(5);

    /// Settings for `instance` with the default intervals and no explicit root.
    ///
    /// # Errors
    /// [`InstanceNameError`] unless `service::is_valid_instance(instance)`.
    pub fn new(instance: &str) -> Result<Self, InstanceNameError> {
        if !service::is_valid_instance(instance) {
            return Err(InstanceNameError { len: instance.len() });
        }
        Ok(Self {
            instance: instance.to_owned(),
            root: None,
            poll_interval: Self::DEFAULT_POLL_INTERVAL,
            node_timeout: Self::DEFAULT_NODE_TIMEOUT,
        })
    }

    /// The instance named by the environment variable `RTD_INSTANCE`, else `default`.
    ///
    /// # Errors
    /// [`InstanceNameError`] if the variable holds an invalid name.
    pub fn from_env() -> Result<Self, InstanceNameError> {
        match std::env::var(service::INSTANCE_ENV) {
            Ok(name) => Self::new(&name),
            Err(_) => Self::new(service::DEFAULT_INSTANCE),
        }
    }

    /// The same settings with an explicit iceoryx2 root directory (an absolute path, checked when the
    /// daemon starts or a client connects). It wins over `RTD_IPC_ROOT` and disables the client's search.
    #[must_use]
    pub fn with_root(mut self, path: impl Into<PathBuf>) -> Self {
        self.root = Some(path.into());
        self
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The explicit root: [`IpcConfig::with_root`]'s, else `RTD_IPC_ROOT`'s (read now), else none.
    pub fn root_override(&self) -> Option<IpcRoot> {
        match &self.root {
            Some(path) => Some(IpcRoot::new(path.clone(), RootKind::Explicit)),
            None => IpcRoot::from_env(),
        }
    }

    /// The root a daemon of this config uses: the explicit one, else the user's
    /// (`$XDG_RUNTIME_DIR/rtd`, else `/tmp/rtd-<uid>`). The system service gets `/run/rtd` by setting
    /// `RTD_IPC_ROOT` in its unit.
    pub fn daemon_root(&self) -> IpcRoot {
        self.root_override().unwrap_or_else(IpcRoot::user)
    }

    /// The roots a client tries, in order: only the explicit one if there is one; else the user's own
    /// root, then the system service's (`/run/rtd`).
    pub fn client_roots(&self) -> Vec<IpcRoot> {
        if let Some(root) = self.root_override() {
            return vec![root];
        }
        let (user, system) = (IpcRoot::user(), IpcRoot::system());
        if user.path == system.path {
            vec![system]
        } else {
            vec![user, system]
        }
    }

    /// The iceoryx2 resource prefix of this instance under `root`, `rtd_<instance>_<root hash>_`
    /// ([`IpcRoot::prefix`]; `root` should be resolved).
    pub fn prefix_at(&self, root: &IpcRoot) -> String {
        root.prefix(&self.instance)
    }

    /// Prepare the daemon's root ([`IpcRoot::prepare`]: create, check ownership) and its node counter
    /// ([`crate::counter`]: the daemon's own file under a secret name), and return the iceoryx2
    /// configuration that uses both, the resolved root and the counter.
    pub(crate) fn daemon_iceoryx_config(&self) -> Result<(Config, IpcRoot, NodeCounter), DaemonSetupError> {
        let root = self.daemon_root();
        root.prepare()?;
        let resolved = root.resolve().map_err(|e| RootError::Io {
            path: root.path.clone(),
            kind: root.kind,
            error: e.kind(),
        })?;
        let mut config = self.iceoryx_config_at(&resolved)?;
        let counter = counter::prepare_daemon(&resolved.path, &self.instance, &self.prefix_at(&resolved))?;
        use_counter(&mut config, &counter)?;
        Ok((config, resolved, counter))
    }

    /// The iceoryx2 configuration of this instance under `root` (which should be resolved):
    /// iceoryx2's built-in defaults (no config file is read, so nothing on the machine changes
    /// behaviour) with the root path and the instance prefix.
    pub(crate) fn iceoryx_config_at(&self, root: &IpcRoot) -> Result<Config, RootError> {
        let text = root.validate()?;
        let path = IoxPath::new(text.as_bytes()).map_err(|_| RootError::Unusable {
            path: root.path.clone(),
            kind: root.kind,
        })?;
        let prefix = self.prefix_at(root);
        let mut config = Config::default();
        config.global.set_root_path(&path);
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| RootError::Prefix { prefix })?;
        Ok(config)
    }
}

/// Why the daemon's iceoryx2 configuration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DaemonSetupError {
    /// The root directory.
    #[error(transparent)]
    Root(#[from] RootError),
    /// The node counter.
    #[error(transparent)]
    Counter(#[from] CounterError),
}

/// Make `config` use `counter` as its node counter (its `global_mgmt_suffix`).
pub(crate) fn use_counter(config: &mut Config, counter: &NodeCounter) -> Result<(), RootError> {
    let suffix = counter.suffix();
    config.global.node.global_mgmt_suffix =
        FileName::new(suffix.as_bytes()).map_err(|_| RootError::Prefix { prefix: suffix })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_carries_root_and_prefix() {
        let a = IpcConfig::new("a").unwrap().with_root("/srv/rtd-test");
        let root = a.root_override().unwrap();
        assert_eq!(root, IpcRoot::new("/srv/rtd-test", RootKind::Explicit));
        assert_eq!(a.daemon_root(), root);
        assert_eq!(a.client_roots(), vec![root.clone()]);
        let config = a.iceoryx_config_at(&root).unwrap();
        assert_eq!(config.global.root_path().as_bytes(), b"/srv/rtd-test");
        assert_eq!(config.global.prefix.as_bytes(), root.prefix("a").as_bytes());
        assert!(IpcConfig::new("bad/name").is_err());
        let longest = IpcConfig::new(&"x".repeat(MAX_INSTANCE_LEN)).unwrap();
        assert!(longest.iceoryx_config_at(&IpcRoot::system()).is_ok());
    }

    #[test]
    fn without_an_override_a_client_searches_its_own_root_then_the_system_one() {
        // RTD_IPC_ROOT is not set by the test runner; skip rather than mutate the process environment.
        if IpcRoot::from_env().is_some() {
            eprintln!("skipping: RTD_IPC_ROOT is set");
            return;
        }
        let c = IpcConfig::new("a").unwrap();
        assert_eq!(c.client_roots(), vec![IpcRoot::user(), IpcRoot::system()]);
        assert_eq!(c.daemon_root(), IpcRoot::user());
    }
}
