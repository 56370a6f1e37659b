//! A subscription to one rtd topic, samples copied out of shared memory. Not RT: it sleeps while it waits.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::subscriber::Subscriber;

use crate::error::ClientError;
use crate::services::{Svc, TopicPayload};

/// Sleep between polls while waiting for a sample.
pub(crate) const POLL: Duration = Duration::from_micros(100);

/// A subscription to one rtd topic. Samples are copied out of shared memory.
pub struct Subscription<T: TopicPayload> {
    pub(crate) subscriber: Subscriber<Svc, T, ()>,
}

impl<T: TopicPayload> core::fmt::Debug for Subscription<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscription")
            .field("service", &T::SERVICE)
            .finish_non_exhaustive()
    }
}

impl<T: TopicPayload> Subscription<T> {
    /// The next queued sample, oldest first, if any.
    ///
    /// # Errors
    /// [`ClientError::Receive`].
    pub fn try_recv(&self) -> Result<Option<T>, ClientError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ClientError::Receive)?
            .map(|s| *s))
    }

    /// Drain the queue and return only the newest sample, if any.
    ///
    /// # Errors
    /// [`ClientError::Receive`].
    pub fn latest(&self) -> Result<Option<T>, ClientError> {
        let mut last = None;
        while let Some(s) = self.try_recv()? {
            last = Some(s);
        }
        Ok(last)
    }

    /// The next sample, waiting up to `timeout`.
    ///
    /// # Errors
    /// [`ClientError::Timeout`], [`ClientError::Receive`].
    pub fn recv_timeout(&self, timeout: Duration) -> Result<T, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_recv()? {
                return Ok(s);
            }
            if Instant::now() >= deadline {
                return Err(ClientError::Timeout { waited: timeout });
            }
            std::thread::sleep(POLL);
        }
    }
}
