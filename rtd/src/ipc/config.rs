//! Which daemon instance to talk to, and how the IPC thread runs.
//!
//! An instance is a name; its iceoryx2 resources carry the prefix `rtd_<instance>_` (shared memory in
//! `/dev/shm`, metadata under iceoryx2's root path), so several daemons and test runs coexist on one
//! machine without seeing each other. The service names inside an instance are always the same
//! (`rtd_ipc_types::service`).

use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString};
use rtd_ipc_types::service::{self, INSTANCE_PREFIX, MAX_INSTANCE_LEN};

/// An instance name that is not `1..=MAX_INSTANCE_LEN` of `[A-Za-z0-9_-]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid instance name ({len} bytes): use 1..={MAX_INSTANCE_LEN} of ASCII letters, digits, '-' and '_'"
)]
pub struct InstanceNameError {
    /// Length of the rejected name, bytes.
    pub len: usize,
}

/// IPC settings shared by the daemon side ([`crate::ipc::start`]) and the client ([`crate::ipc::Client`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IpcConfig {
    instance: String,
    /// How long the IPC thread sleeps between polls of the rings and the command server. Bounds the
    /// extra state latency and command latency added by the thread. Default 200 µs.
    pub poll_interval: Duration,
    /// How long a command may wait for the RT thread's reply before it is rejected with
    /// `RejectReason::Timeout`. Default 100 ms.
    pub command_timeout: Duration,
}

impl IpcConfig {
    /// Default [`IpcConfig::poll_interval`].
    pub const DEFAULT_POLL_INTERVAL: Duration = Duration::from_micros(200);
    /// Default [`IpcConfig::command_timeout`].
    pub const DEFAULT_COMMAND_TIMEOUT: Duration = Duration::from_millis(100);

    /// Settings for `instance` with the default intervals.
    ///
    /// # Errors
    /// [`InstanceNameError`] unless `service::is_valid_instance(instance)`.
    pub fn new(instance: &str) -> Result<Self, InstanceNameError> {
        if !service::is_valid_instance(instance) {
            return Err(InstanceNameError { len: instance.len() });
        }
        Ok(Self {
            instance: instance.to_owned(),
            poll_interval: Self::DEFAULT_POLL_INTERVAL,
            command_timeout: Self::DEFAULT_COMMAND_TIMEOUT,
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

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The iceoryx2 resource prefix of this instance, `rtd_<instance>_`.
    pub fn prefix(&self) -> String {
        format!("{INSTANCE_PREFIX}{}_", self.instance)
    }

    /// The iceoryx2 configuration of this instance: iceoryx2's built-in defaults (no config file is
    /// read, so nothing on the machine changes behaviour) with the instance prefix.
    pub(crate) fn iceoryx_config(&self) -> Result<Config, InstanceNameError> {
        let mut config = Config::default();
        // Cannot fail for a validated instance name (ASCII, ≤ 32 + 5 bytes); mapped rather than unwrapped.
        config.global.prefix = FileName::new(self.prefix().as_bytes()).map_err(|_| InstanceNameError {
            len: self.instance.len(),
        })?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_isolates_instances() {
        let a = IpcConfig::new("a").unwrap();
        assert_eq!(a.prefix(), "rtd_a_");
        let config = a.iceoryx_config().unwrap();
        assert_eq!(config.global.prefix.as_bytes(), b"rtd_a_");
        assert!(IpcConfig::new("bad/name").is_err());
        assert!(
            IpcConfig::new(&"x".repeat(MAX_INSTANCE_LEN))
                .unwrap()
                .iceoryx_config()
                .is_ok()
        );
    }
}
