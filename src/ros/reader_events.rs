//! Waiting on readers: a node's loop blocks until one of its subscriptions has a new sample or
//! a timeout passes, instead of polling them every few microseconds. RustDDS writes to a
//! reader's poll source (a socket pair) as each sample arrives and every `take` drains it, so a
//! loop that takes until its subscriptions are empty and then waits misses no sample: one that
//! arrives after the last take wakes the wait. The timeout is a timerfd in the same poll, to the
//! nanosecond (epoll's own timeout rounds up to a millisecond, a whole period at 1 kHz).

use anyhow::{Context, Result};
use ros2_client::Subscription;
use rustdds::mio1::unix::SourceFd;
use rustdds::mio1::{Events, Interest, Poll, Token};
use std::io::ErrorKind;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::{Duration, Instant};

/// The longest a node's wait lasts with nothing arriving: its loop notices a stop request (a
/// signal on another thread does not end the wait) and keeps its periodic duties at least this
/// often.
pub const IDLE_WAKE: Duration = Duration::from_millis(10);

pub struct ReaderEvents {
    poll: Poll,
    events: Events,
    watched: usize,
    timer: OwnedFd,
}

const TIMER: Token = Token(usize::MAX);

impl ReaderEvents {
    pub fn new() -> Result<Self> {
        let poll = Poll::new().context("cannot create a poll for the node's readers")?;
        // SAFETY: timerfd_create takes no pointers; a non-negative result is a new descriptor
        // that nothing else owns.
        let fd = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        if fd < 0 {
            return Err(std::io::Error::last_os_error()).context("cannot create a timerfd");
        }
        // SAFETY: `fd` is open and owned by nobody else (above).
        let timer = unsafe { OwnedFd::from_raw_fd(fd) };
        poll.registry()
            .register(&mut SourceFd(&timer.as_raw_fd()), TIMER, Interest::READABLE)
            .context("cannot watch the timerfd")?;
        Ok(Self {
            poll,
            events: Events::with_capacity(16),
            watched: 0,
            timer,
        })
    }

    /// From now on a sample arriving on `subscription` ends [`ReaderEvents::wait`].
    pub fn watch<M: serde::de::DeserializeOwned>(
        &mut self,
        subscription: &mut Subscription<M>,
    ) -> Result<()> {
        self.poll
            .registry()
            .register(subscription, Token(self.watched), Interest::READABLE)
            .context("cannot watch a subscription")?;
        self.watched += 1;
        Ok(())
    }

    /// Blocks until a watched subscription has received a sample since it was last taken from
    /// (at once if one has), or `timeout` has passed, or a signal came.
    pub fn wait(&mut self, timeout: Duration) -> Result<()> {
        self.arm(timeout)?;
        // The timer ends the wait; epoll's own timeout is only a backstop.
        let backstop = timeout + Duration::from_millis(2);
        match self.poll.poll(&mut self.events, Some(backstop)) {
            Err(e) if e.kind() != ErrorKind::Interrupted => {
                Err(e).context("waiting on the node's readers failed")
            }
            _ => Ok(()),
        }
    }

    /// [`ReaderEvents::wait`] until `deadline`, and no longer than [`IDLE_WAKE`].
    pub fn wait_until(&mut self, deadline: Instant) -> Result<()> {
        self.wait(
            deadline
                .saturating_duration_since(Instant::now())
                .min(IDLE_WAKE),
        )
    }

    /// Sets the timer to expire once, `timeout` from now; that also clears an earlier expiry,
    /// so that the next one is an edge the poll reports.
    fn arm(&self, timeout: Duration) -> Result<()> {
        // A zero it_value would disarm the timer instead: expire after a nanosecond.
        let timeout = timeout.max(Duration::from_nanos(1));
        let spec = libc::itimerspec {
            it_interval: libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            },
            it_value: libc::timespec {
                tv_sec: timeout.as_secs().try_into().unwrap_or(libc::time_t::MAX),
                tv_nsec: timeout.subsec_nanos().into(),
            },
        };
        // SAFETY: the descriptor is open (owned by self), `spec` is a valid itimerspec for the
        // call's duration, and a null old-value pointer is allowed.
        let status = unsafe {
            libc::timerfd_settime(self.timer.as_raw_fd(), 0, &spec, std::ptr::null_mut())
        };
        if status != 0 {
            return Err(std::io::Error::last_os_error()).context("cannot set the timerfd");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wait never ends before its timeout, and an expired timer does not end the next wait:
    /// after short waits (each timer expiring, unread), a long one still lasts its timeout.
    #[test]
    fn a_wait_without_samples_lasts_its_timeout_and_no_less() {
        let mut events = ReaderEvents::new().unwrap();
        for timeout in [200, 200, 200, 30_000].map(Duration::from_micros) {
            let started = Instant::now();
            events.wait(timeout).unwrap();
            assert!(
                started.elapsed() >= timeout,
                "{:?} < {timeout:?}",
                started.elapsed()
            );
        }
    }
}
