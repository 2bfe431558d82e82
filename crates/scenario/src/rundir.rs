//! Run and study directories: who may write in them, which run they belong to, and where a
//! default one goes.
//!
//! * **Locks** ([`DirLock`]): `run.lock` in a run directory (`study.lock` in a study's), created
//!   exclusively and holding the pid of the process working there; a lock whose process has
//!   ended (a crash, a SIGKILL) is stale and taken over. Released when the lock is dropped.
//! * **Identity** ([`RunIdentity`], `checkpoint.identity.json`): a random run id drawn when the
//!   run starts and the hash of its resolved scenario. Every checkpoint carries both, and
//!   `--resume` refuses a checkpoint whose run id or scenario differs from the directory's,
//!   saying what differs. Nothing in it depends on the directory's path, so a moved run
//!   directory resumes. The thread count is not part of the scenario, so a run may resume on
//!   another.
//! * **Watching** ([`DirWatch`]): a run notices that its directory was deleted or replaced
//!   under it and fails, instead of writing into nothing and reporting success.
//! * **Names** ([`path_component`]): a default output directory is `runs/<name>-<time>`, with
//!   the scenario's `name` reduced to one safe path component.

use crate::output::{OutputError, atomic_write};
use crate::signals::process_alive;
use serde::{Deserialize, Serialize};
use std::hash::{BuildHasher, Hasher};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock file of a run directory.
pub const RUN_LOCK_FILE: &str = "run.lock";
/// The identity file of a run directory.
pub const IDENTITY_FILE: &str = "checkpoint.identity.json";
/// Files whose presence marks a directory as a `dem run` output directory (what `--overwrite`
/// may replace).
pub const RUN_MARKERS: [&str; 5] = ["scenario.toml", "summary.json", "checkpoint.bin", "energy.csv", IDENTITY_FILE];

/// A directory cannot be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds the lock.
    #[error(
        "{dir} is in use by {what} process {pid} (lock {lock}): wait for it or stop it; if no such process is working there, delete {lock}"
    )]
    Held {
        /// The directory.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// What kind of process (`dem run`, `dem study`).
        what: String,
        /// Its pid.
        pid: u32,
    },
    /// The lock file could not be created or read.
    #[error("cannot lock {path}: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// An exclusive lock on a directory: a file holding this process's pid, removed on drop.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
}

impl DirLock {
    /// Takes the lock `dir/file` for `what` (named in the message when another process holds
    /// it). `dir` must exist. A lock left by a process that has ended is taken over.
    pub fn acquire(dir: &Path, file: &str, what: &str) -> Result<Self, LockError> {
        let path = dir.join(file);
        let io = |source| LockError::Io { path: path.clone(), source };
        // Two attempts: the second after removing a stale lock. Creation is exclusive
        // (O_EXCL), so of two processes starting at once exactly one wins.
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    f.write_all(std::process::id().to_string().as_bytes()).map_err(io)?;
                    f.sync_all().map_err(io)?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let holder = text.trim().parse::<u32>().ok();
                    if let Some(pid) = holder.filter(|&pid| pid != std::process::id() && process_alive(pid)) {
                        return Err(LockError::Held { dir: dir.to_path_buf(), lock: path, what: what.into(), pid });
                    }
                    // Stale (its process ended), empty (its writer died between create and
                    // write) or ours: replace it.
                    match std::fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(e) => return Err(io(e)),
                    }
                }
                Err(e) => return Err(io(e)),
            }
        }
        // Someone else took the stale lock between our removal and our creation.
        let pid = std::fs::read_to_string(&path).ok().and_then(|t| t.trim().parse().ok()).unwrap_or(0);
        Err(LockError::Held { dir: dir.to_path_buf(), lock: path, what: what.into(), pid })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Only our own lock: a directory deleted and re-locked by another run is not touched.
        let ours = std::fs::read_to_string(&self.path).is_ok_and(|t| t.trim() == std::process::id().to_string());
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// `name` as one path component: letters, digits, `.`, `_` and `-` kept, anything else
/// (separators, `..`, spaces, control characters) replaced by `_`, no leading dot, at most 100
/// characters; `run` if nothing is left.
pub fn path_component(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '_' })
        .take(100)
        .collect();
    while s.starts_with('.') {
        s.remove(0);
    }
    if s.is_empty() || s.chars().all(|c| c == '_') { "run".into() } else { s }
}

/// FNV-1a, 64 bits, in hex: a fingerprint of a resolved scenario (not a defence against
/// tampering).
pub fn scenario_hash(text: &str) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in text.as_bytes() {
        hash ^= b as u64;
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// The identity of a run: `checkpoint.identity.json` in its directory and in every checkpoint.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// Random, drawn when the run started (16 hex digits).
    pub run_id: String,
    /// [`scenario_hash`] of the resolved scenario.
    pub scenario_hash: String,
}

impl RunIdentity {
    /// A new run of the resolved scenario `scenario_text`, with a fresh random id.
    pub fn new(scenario_text: &str) -> Self {
        // The standard library seeds each RandomState from the operating system's randomness.
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()));
        h.write_u32(std::process::id());
        Self { run_id: format!("{:016x}", h.finish()), scenario_hash: scenario_hash(scenario_text) }
    }

    /// Writes `dir/checkpoint.identity.json`.
    pub fn write(&self, dir: &Path) -> Result<(), OutputError> {
        let json = serde_json::to_string_pretty(self).map_err(|e| OutputError::Invalid(e.to_string()))?;
        atomic_write(&dir.join(IDENTITY_FILE), json.as_bytes())
    }

    /// Reads `dir/checkpoint.identity.json`.
    pub fn read(dir: &Path) -> Result<Self, String> {
        let path = dir.join(IDENTITY_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            format!("cannot read {}: {e}; it identifies the run its checkpoints belong to", path.display())
        })?;
        serde_json::from_str(&text).map_err(|e| format!("{} is damaged: {e}", path.display()))
    }
}

/// Lines that differ between two resolved scenarios, as `key: a -> b` where a line can be
/// paired by its key (at most `limit` of them), for messages.
pub fn scenario_differences(a: &str, b: &str, limit: usize) -> Vec<String> {
    // Keys qualified by their [section] (and array-of-tables index), so that `kn` of
    // [contact] and of [base] are told apart.
    fn keyed(text: &str) -> Vec<(String, String)> {
        let mut section = String::new();
        let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
        let mut out = Vec::new();
        for line in text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
            if let Some(name) = line.strip_prefix("[[").and_then(|l| l.strip_suffix("]]")) {
                let n = counts.entry(name.to_string()).or_insert(0);
                section = format!("{name}.{n}");
                *n += 1;
            } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_string();
            } else if let Some((key, value)) = line.split_once('=') {
                let key = if section.is_empty() { key.trim().to_string() } else { format!("{section}.{}", key.trim()) };
                out.push((key, value.trim().to_string()));
            }
        }
        out
    }
    let (ka, kb) = (keyed(a), keyed(b));
    let find = |list: &[(String, String)], key: &str| list.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
    let mut out = Vec::new();
    for (key, value) in &ka {
        match find(&kb, key) {
            Some(other) if &other == value => {}
            Some(other) => out.push(format!("{key}: {value} -> {other}")),
            None => out.push(format!("{key}: {value} -> (absent)")),
        }
    }
    for (key, value) in &kb {
        if find(&ka, key).is_none() {
            out.push(format!("{key}: (absent) -> {value}"));
        }
    }
    out.truncate(limit);
    out
}

/// Prepares `dir` for a new run: creates it, or accepts it empty; an existing run directory is
/// refused unless `overwrite`, and then emptied once its lock is held. Returns the lock.
/// Anything that does not look like a run directory ([`RUN_MARKERS`]) is never emptied.
pub fn prepare_fresh(dir: &Path, overwrite: bool) -> Result<DirLock, String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!("--out {}: it exists and is not a directory", dir.display()));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create output directory {}: {e}", dir.display()))?;
    let lock = DirLock::acquire(dir, RUN_LOCK_FILE, "dem run").map_err(|e| e.to_string())?;
    let entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot list {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.as_path() != lock.path())
        .collect();
    if entries.is_empty() {
        return Ok(lock);
    }
    let is_run = RUN_MARKERS.iter().any(|m| dir.join(m).exists());
    if !overwrite {
        return Err(if is_run {
            format!(
                "--out {d}: it already holds a run; continue it with `dem run --resume {d}`, or replace it with --overwrite",
                d = dir.display()
            )
        } else {
            format!("--out {}: the directory exists and is not empty; choose another --out", dir.display())
        });
    }
    if !is_run {
        return Err(format!(
            "--out {}: --overwrite replaces only run directories (with one of {}), and this one holds none",
            dir.display(),
            RUN_MARKERS.join(", ")
        ));
    }
    for path in entries {
        let removed = if path.is_dir() && !path.is_symlink() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|e| format!("--overwrite: cannot remove {}: {e}", path.display()))?;
    }
    Ok(lock)
}

/// The identity of a run directory at the start of a run, checked again as the run goes: the
/// same device and inode (Unix), holding the run's `checkpoint.identity.json`. The file catches
/// a directory deleted and created again under the same name, which may get the same inode.
#[derive(Clone, Debug)]
pub struct DirWatch {
    path: PathBuf,
    #[cfg(unix)]
    id: (u64, u64),
}

impl DirWatch {
    /// Watches `dir`, which must exist and hold [`IDENTITY_FILE`].
    pub fn new(dir: &Path) -> Result<Self, OutputError> {
        let meta = std::fs::metadata(dir).map_err(|source| OutputError::Io { path: dir.to_path_buf(), source })?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            Ok(Self { path: dir.to_path_buf(), id: (meta.dev(), meta.ino()) })
        }
        #[cfg(not(unix))]
        {
            let _ = meta;
            Ok(Self { path: dir.to_path_buf() })
        }
    }

    /// `Ok` while the directory is the one watched.
    pub fn check(&self) -> Result<(), OutputError> {
        let gone = || OutputError::DirectoryGone(self.path.clone());
        let meta = std::fs::metadata(&self.path).map_err(|_| gone())?;
        if !self.path.join(IDENTITY_FILE).is_file() {
            return Err(gone());
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            if (meta.dev(), meta.ino()) != self.id {
                return Err(gone());
            }
        }
        #[cfg(not(unix))]
        let _ = meta;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dem-rundir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn names_become_one_component() {
        assert_eq!(path_component("default"), "default");
        assert_eq!(path_component("/abs/path"), "_abs_path");
        assert_eq!(path_component("../../x"), "_.._x");
        assert_eq!(path_component(".."), "run");
        assert_eq!(path_component(""), "run");
        assert_eq!(path_component("a b\nc"), "a_b_c");
        assert_eq!(path_component(&"x".repeat(300)).len(), 100);
        for name in ["/abs/path", "../../x", "..", ".", "a/../../b", "\u{0}"] {
            let c = path_component(name);
            let p = Path::new("runs").join(&c);
            assert_eq!(p.components().count(), 2, "{name} -> {c}");
            assert!(!c.starts_with('.'), "{name} -> {c}");
        }
    }

    #[test]
    fn a_lock_is_exclusive_and_released() {
        let d = scratch("lock");
        let lock = DirLock::acquire(&d, RUN_LOCK_FILE, "dem run").unwrap();
        assert!(d.join(RUN_LOCK_FILE).is_file());
        drop(lock);
        assert!(!d.join(RUN_LOCK_FILE).exists(), "released on drop");
        // A lock of a live process (pid 1 is always alive) is refused, naming it.
        std::fs::write(d.join(RUN_LOCK_FILE), "1").unwrap();
        let e = DirLock::acquire(&d, RUN_LOCK_FILE, "dem run").unwrap_err().to_string();
        assert!(e.contains("process 1") && e.contains("run.lock"), "{e}");
        // A stale lock (no such process) is taken over.
        std::fs::write(d.join(RUN_LOCK_FILE), u32::MAX.to_string()).unwrap();
        let lock = DirLock::acquire(&d, RUN_LOCK_FILE, "dem run").unwrap();
        assert_eq!(std::fs::read_to_string(lock.path()).unwrap(), std::process::id().to_string());
        drop(lock);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn identities_differ_and_round_trip() {
        let d = scratch("identity");
        let a = RunIdentity::new("name = 'x'\n");
        let b = RunIdentity::new("name = 'x'\n");
        assert_ne!(a.run_id, b.run_id, "random ids");
        assert_eq!(a.scenario_hash, b.scenario_hash);
        assert_ne!(a.scenario_hash, RunIdentity::new("name = 'y'\n").scenario_hash);
        a.write(&d).unwrap();
        assert_eq!(RunIdentity::read(&d).unwrap(), a);
        std::fs::remove_dir_all(&d).unwrap();
        assert!(RunIdentity::read(&d).unwrap_err().contains("cannot read"));
    }

    #[test]
    fn scenario_differences_name_keys() {
        let a = "seed = 1\n[particles]\ncount = 400\n[[stages]]\nsteps = 5\n[[stages]]\nsteps = 6\n";
        let b = "seed = 2\n[particles]\ncount = 100\n[[stages]]\nsteps = 5\n[[stages]]\nsteps = 7\n";
        assert_eq!(
            scenario_differences(a, b, 10),
            vec!["seed: 1 -> 2", "particles.count: 400 -> 100", "stages.1.steps: 6 -> 7"]
        );
        assert!(scenario_differences(a, a, 10).is_empty());
    }

    #[test]
    fn fresh_directories() {
        let d = scratch("fresh");
        let run = d.join("run");
        drop(prepare_fresh(&run, false).unwrap());
        // Empty: accepted again.
        drop(prepare_fresh(&run, false).unwrap());
        std::fs::write(run.join("scenario.toml"), "x").unwrap();
        std::fs::create_dir_all(run.join("dumps")).unwrap();
        std::fs::write(run.join("dumps/dump.1"), "x").unwrap();
        let e = prepare_fresh(&run, false).unwrap_err();
        assert!(e.contains("--resume") && e.contains("--overwrite"), "{e}");
        let lock = prepare_fresh(&run, true).unwrap();
        assert!(!run.join("dumps").exists() && !run.join("scenario.toml").exists(), "emptied");
        drop(lock);
        // Not a run directory: never emptied.
        let other = d.join("other");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "keep").unwrap();
        assert!(prepare_fresh(&other, true).unwrap_err().contains("only run directories"));
        assert!(other.join("notes.txt").is_file());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_replaced_directory_is_noticed() {
        let d = scratch("watch");
        RunIdentity::new("x").write(&d).unwrap();
        let w = DirWatch::new(&d).unwrap();
        w.check().unwrap();
        std::fs::remove_dir_all(&d).unwrap();
        assert!(w.check().is_err(), "deleted");
        // Created again, perhaps with the same inode: no identity file.
        std::fs::create_dir_all(&d).unwrap();
        assert!(w.check().is_err(), "recreated");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
