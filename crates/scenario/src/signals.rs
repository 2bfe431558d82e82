//! Clean stops on SIGTERM, SIGINT and SIGHUP.
//!
//! Batch systems send SIGTERM some time before the kill at a job's time limit, a terminal sends
//! SIGINT on Ctrl-C and SIGHUP when it closes. The first of these signals only sets a flag
//! ([`StopRequest`]): the run loop sees it at the end of its current chunk of steps (at most
//! 1000 steps), writes a checkpoint, flushes its outputs and `summary.json` (status `stopped`,
//! with the signal's name) and the process exits with 128 + the signal number, as a shell
//! reports a process killed by that signal. A second signal exits at once with the same status,
//! for a user who does not want to wait.
//!
//! Only the `dem` binary installs the handlers ([`install`]); a library user who drives
//! [`crate::run::execute`] can stop it from any thread through the same [`StopRequest`].

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The signals that stop a run cleanly.
pub const STOP_SIGNALS: [i32; 3] =
    [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT, signal_hook::consts::SIGHUP];

/// A request to stop, shared between whoever asks (a signal handler, another thread) and the
/// run loop, which polls it between chunks of steps. Holds the number of the signal that asked
/// (0: none yet).
#[derive(Clone, Debug, Default)]
pub struct StopRequest(Arc<AtomicUsize>);

impl StopRequest {
    /// A request nobody has made yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the run to stop, for `signal` (its number; any non-zero value for a stop that did
    /// not come from a signal).
    pub fn request(&self, signal: i32) {
        self.0.store(signal.max(1) as usize, Ordering::SeqCst);
    }

    /// The signal number of the request, if one was made.
    pub fn requested(&self) -> Option<i32> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            n => Some(n as i32),
        }
    }
}

/// Installs the handlers of [`STOP_SIGNALS`]: the first such signal sets `request`; any later one
/// ends the process at once with status 128 + its number.
pub fn install(request: &StopRequest) -> std::io::Result<()> {
    let seen = Arc::new(AtomicBool::new(false));
    for signal in STOP_SIGNALS {
        // Registered first, so it sees `seen` as it was before this delivery: false on the
        // first signal (nothing happens), true on any later one (exit now).
        signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, Arc::clone(&seen))?;
        signal_hook::flag::register_usize(signal, Arc::clone(&request.0), signal as usize)?;
        signal_hook::flag::register(signal, Arc::clone(&seen))?;
    }
    Ok(())
}

/// `SIGTERM`, `SIGINT`, `SIGHUP` or `signal N`.
pub fn signal_name(signal: i32) -> String {
    match signal {
        signal_hook::consts::SIGTERM => "SIGTERM".into(),
        signal_hook::consts::SIGINT => "SIGINT".into(),
        signal_hook::consts::SIGHUP => "SIGHUP".into(),
        n => format!("signal {n}"),
    }
}

/// Sends SIGTERM to process `pid` (a child of `dem study`); errors (the process has already
/// ended) are ignored.
pub fn terminate(pid: u32) {
    if let Ok(pid) = i32::try_from(pid) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGTERM);
    }
}

/// Whether process `pid` exists and is not a zombie (Linux `/proc`; elsewhere whether it can
/// be signalled).
pub fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Ok(stat) => !stat.rsplit_once(')').is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
            Err(_) => false,
        }
    } else {
        i32::try_from(pid).is_ok_and(|p| nix::sys::signal::kill(nix::unistd::Pid::from_raw(p), None).is_ok())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_keeps_its_signal() {
        let r = StopRequest::new();
        assert_eq!(r.requested(), None);
        let other = r.clone();
        other.request(signal_hook::consts::SIGTERM);
        assert_eq!(r.requested(), Some(15));
        let plain = StopRequest::new();
        plain.request(0);
        assert_eq!(plain.requested(), Some(1), "a stop without a signal still counts");
        assert_eq!(signal_name(15), "SIGTERM");
        assert_eq!(signal_name(2), "SIGINT");
        assert_eq!(signal_name(1), "SIGHUP");
    }

    #[test]
    fn this_process_is_alive() {
        assert!(process_alive(std::process::id()));
        assert!(!process_alive(u32::MAX));
    }
}
