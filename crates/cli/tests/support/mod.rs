//! Shared by the integration tests: runs the `dem` binary as a child under a memory cap
//! (`ulimit -v`) and a wall-clock limit, so that an allocation blow-up or a hang fails the
//! test instead of the machine.

use std::ffi::OsStr;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// What a capped child did.
pub struct Capped {
    /// Exit code; `None` when killed by a signal or at the time limit.
    pub code: Option<i32>,
    /// The signal that ended it, if any (`SIGKILL` at the time limit).
    pub signal: Option<i32>,
    /// Its stderr (invalid UTF-8 replaced).
    pub stderr: String,
    /// Wall-clock seconds from the spawn to its end (s).
    pub seconds: f64,
    /// Whether it ran past the limit and was killed.
    pub timed_out: bool,
}

impl std::fmt::Display for Capped {
    /// How it ended and when, e.g. `exit code 1 after 0.02 s`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.timed_out, self.code, self.signal) {
            (true, _, _) => write!(f, "killed at the time limit"),
            (false, Some(code), _) => write!(f, "exit code {code}"),
            (false, None, Some(signal)) => write!(f, "killed by signal {signal}"),
            (false, None, None) => write!(f, "no exit code or signal"),
        }?;
        write!(f, " after {:.2} s", self.seconds)
    }
}

/// Runs `dem args` in `cwd` under `ulimit -v memory_kib` (KiB of address space) with stdin and
/// stdout discarded and stderr captured (through a temporary file, so that a child writing a
/// lot never blocks on a full pipe); kills it once it has run longer than `limit`.
pub fn dem_capped(
    args: impl IntoIterator<Item = impl AsRef<OsStr>>,
    cwd: &Path,
    memory_kib: u64,
    limit: Duration,
) -> Capped {
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let err_path = std::env::temp_dir().join(format!("dem-capped-{}-{call}.stderr", std::process::id()));
    let err_file = std::fs::File::create(&err_path).unwrap();
    let start = Instant::now();
    // `&&`: a cap that cannot be set fails the run instead of leaving it uncapped.
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {memory_kib} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_dem"))
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err_file)
        .spawn()
        .unwrap();
    let (status, timed_out) = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break (status, false);
        }
        if start.elapsed() > limit {
            // It may have exited since the check: then the kill fails and the wait reaps it.
            let _ = child.kill();
            break (child.wait().unwrap(), true);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let seconds = start.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&std::fs::read(&err_path).unwrap_or_default()).into_owned();
    std::fs::remove_file(&err_path).unwrap();
    // Killed at the limit: no exit code, even if it exited by itself in the meantime.
    let code = if timed_out { None } else { status.code() };
    Capped { code, signal: status.signal(), stderr, seconds, timed_out }
}
