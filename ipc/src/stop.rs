//! The stop that no client limit closes: a viewer sends a [`StopEvent`] on `rtd/stop`.
//!
//! Chosen over a reserved command slot or a signal: a reserved slot is one more slot that a second stopping
//! tool would find taken, and a signal needs the daemon's pid and the right to signal it (the system service
//! runs as its own user). The event service has [`qos::STOP_MAX_NOTIFIERS`] notifier slots and no tool holds
//! one: [`Viewer::send_stop`] opens a notifier only for the moment of the stop and drops it. An event carries
//! no reply; the caller reads the stop's effect from the state stream (`jog stop` waits for the joint's mode
//! and zero current).

use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::prelude::EventId;
use rtd_ipc_types::StopEvent;
use rtd_ipc_types::service::{STOP, qos};

use crate::error::ClientError;
use crate::services;
use crate::viewer::Viewer;

impl Viewer {
    /// Sends `stop` on the stop event service: opens a notifier, notifies the daemon's listener, drops it.
    /// Returns the number of listeners notified (1 when the daemon is there).
    ///
    /// # Errors
    /// [`ClientError::Stop`] if the service cannot be opened, no notifier slot is free or the notify fails;
    /// [`ClientError::NotRunning`] if no listener (no daemon) was notified.
    pub fn send_stop(&self, stop: StopEvent) -> Result<usize, ClientError> {
        let name = services::name(STOP).map_err(|_| ClientError::Open {
            service: STOP,
            detail: "bad name",
        })?;
        let service = services::stop_builder(&self.node, &name)
            .open()
            .map_err(|e| ClientError::Stop {
                detail: format!("opening {STOP}: {e:?}"),
            })?;
        let notifier = service
            .notifier_builder()
            .create()
            .map_err(|e| ClientError::Stop {
                detail: match e {
                    NotifierCreateError::ExceedsMaxSupportedNotifiers => {
                        format!(
                            "all {} notifier slots of {STOP} are taken",
                            qos::STOP_MAX_NOTIFIERS
                        )
                    }
                    e => format!("{e:?}"),
                },
            })?;
        let notified = notifier
            .notify_with_custom_event_id(EventId::new(stop.to_event_id()))
            .map_err(|e| ClientError::Stop {
                detail: format!("{e:?}"),
            })?;
        if notified == 0 {
            return Err(self.stopped());
        }
        Ok(notified)
    }
}
