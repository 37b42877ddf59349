//! SIGINT and SIGTERM as a request to stop: the nodes finish the message at hand, checkpoint,
//! and leave the ROS graph cleanly instead of dying mid-write. A second signal, while that
//! clean stop is under way, ends the process at once, as in rclcpp (the first requests a
//! shutdown, the second forces it): status 128 + the signal (130 for SIGINT, 143 for SIGTERM),
//! with nothing flushed or written. But while a robot still waits for its safe command
//! ([`hold_for_safe_command`]), the second signal exits only once the command is out
//! ([`safe_command_sent`]); a third exits at once whatever is pending.

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicUsize, Ordering};

/// Signals received so far.
static SIGNALS: AtomicUsize = AtomicUsize::new(0);
/// Whether a robot must get its safe command before the process may end.
static SAFE_COMMAND_PENDING: AtomicBool = AtomicBool::new(false);
/// The signal that forced an exit deferred for the safe command.
static FORCED_BY: AtomicI32 = AtomicI32::new(0);

/// A note to standard error and _exit(128 + signal): async-signal-safe.
fn exit_at_once(note: &[u8], signal: libc::c_int) -> ! {
    // SAFETY: write(2) and _exit(2) are async-signal-safe; `note` is a static buffer.
    unsafe {
        libc::write(libc::STDERR_FILENO, note.as_ptr().cast(), note.len());
        libc::_exit(128 + signal)
    }
}

extern "C" fn on_signal(signal: libc::c_int) {
    // Only atomics and async-signal-safe calls (write, _exit): nothing else is safe here.
    match SIGNALS.fetch_add(1, Ordering::SeqCst) {
        0 => {}
        1 if SAFE_COMMAND_PENDING.load(Ordering::SeqCst) => {
            FORCED_BY.store(signal, Ordering::SeqCst);
            const NOTE: &[u8] = b"second signal: exiting once the robot has its safe command\n";
            // SAFETY: write(2) is async-signal-safe; NOTE is a static buffer.
            unsafe { libc::write(libc::STDERR_FILENO, NOTE.as_ptr().cast(), NOTE.len()) };
        }
        _ => exit_at_once(b"second signal: exiting at once\n", signal),
    }
}

/// From now until [`safe_command_sent`], a second signal waits for the safe command.
pub fn hold_for_safe_command() {
    SAFE_COMMAND_PENDING.store(true, Ordering::SeqCst);
}

/// The robot has its safe command: a second signal that came meanwhile now ends the process.
pub fn safe_command_sent() {
    SAFE_COMMAND_PENDING.store(false, Ordering::SeqCst);
    let forced_by = FORCED_BY.load(Ordering::SeqCst);
    if forced_by != 0 {
        exit_at_once(b"safe command sent: exiting\n", forced_by);
    }
}

/// Routes SIGINT and SIGTERM to [`requested`] (a second one exits at once).
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler touches only an atomic and async-signal-safe calls.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    SIGNALS.load(Ordering::SeqCst) > 0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `child` in a forked copy of this process (one thread, so `raise` runs the handler
    /// before it returns) and returns how that copy ended. The child only makes
    /// async-signal-safe calls, as a forked child of a threaded process must.
    fn in_child(child: impl FnOnce() -> libc::c_int) -> libc::c_int {
        // SAFETY: the child runs `child` (signal, raise, atomics) and _exit, nothing else.
        unsafe {
            match libc::fork() {
                0 => libc::_exit(child()),
                -1 => panic!("fork failed"),
                pid => {
                    let mut status = 0;
                    assert_eq!(libc::waitpid(pid, &mut status, 0), pid);
                    assert!(
                        libc::WIFEXITED(status),
                        "the child ended by a signal: {status}"
                    );
                    libc::WEXITSTATUS(status)
                }
            }
        }
    }

    #[test]
    fn a_first_signal_requests_a_stop_and_a_second_exits_at_once() {
        for (signal, status) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
            assert_eq!(
                in_child(move || run_child(signal)),
                status,
                "signal {signal}"
            );
        }
        // The first signal alone: the child carries on (and says it saw the request).
        assert_eq!(
            in_child(|| {
                install();
                // SAFETY: raising a signal whose handler only stores to an atomic.
                unsafe { libc::raise(libc::SIGINT) };
                if requested() { 7 } else { 1 }
            }),
            7
        );
    }

    #[test]
    fn a_second_signal_waits_for_the_safe_command_and_a_third_does_not() {
        assert_eq!(
            in_child(|| {
                install();
                hold_for_safe_command();
                // SAFETY: raising signals whose handler is async-signal-safe.
                unsafe {
                    libc::raise(libc::SIGINT);
                    libc::raise(libc::SIGTERM);
                }
                // Still here: the exit waits for the safe command, then is the second signal's.
                safe_command_sent();
                5
            }),
            143
        );
        assert_eq!(
            in_child(|| {
                install();
                hold_for_safe_command();
                // SAFETY: as above; the third exits the process from the handler.
                unsafe {
                    libc::raise(libc::SIGINT);
                    libc::raise(libc::SIGINT);
                    libc::raise(libc::SIGINT);
                }
                6
            }),
            130
        );
    }

    /// Installs the handler, raises `signal` twice, and returns what it should never get to.
    fn run_child(signal: libc::c_int) -> libc::c_int {
        install();
        if requested() {
            return 2;
        }
        // SAFETY: raising signals whose handler is async-signal-safe.
        unsafe { libc::raise(signal) };
        if !requested() {
            return 3;
        }
        // SAFETY: as above; this one exits the process from the handler.
        unsafe { libc::raise(signal) };
        4
    }
}
