//! Checkpoint files: the complete state of a `dem run`, written so that a kill at any moment
//! leaves a usable one, and read back with every kind of damage refused clearly.
//!
//! Layout of `checkpoint.bin` (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `DEMCHKPT` |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 8 | payload length L |
//! | 8 | FNV-1a 64-bit hash of the payload |
//! | L | payload: [`CheckpointHead`] then [`SimulationState`], each in `postcard` (serde) form |
//!
//! `postcard` stores each `f64` as its 8 raw bytes, so a restored state is bit-identical. The
//! head is readable without knowing the contact model's history type, which it names.
//!
//! Writing: to `.checkpoint.bin.tmp`, fsynced; the current `checkpoint.bin` is renamed to
//! `checkpoint.prev.bin`; the new file is renamed into place; the directory is fsynced. At
//! every moment one complete checkpoint exists (`checkpoint.bin`, or between the two renames
//! `checkpoint.prev.bin`), and [`read_latest`] tries them in that order.

use crate::output::OutputError;
use dem_core::SimulationState;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An integrator whose per-body state a checkpoint can hold (serialisable); every scheme of
/// the `dem` tool is one.
pub trait CheckpointIntegrator: dem_integrators::Integrator<BodyState: Serialize + DeserializeOwned> {}

impl<I: dem_integrators::Integrator<BodyState: Serialize + DeserializeOwned>> CheckpointIntegrator for I {}

/// File name of the latest checkpoint.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
/// File name of the one before it.
pub const PREVIOUS_CHECKPOINT_FILE: &str = "checkpoint.prev.bin";
/// File name of the state at a failure (for inspection; never resumed from).
pub const FAILED_CHECKPOINT_FILE: &str = "checkpoint.failed.bin";
/// Magic bytes at the start of a checkpoint.
pub const MAGIC: &[u8; 8] = b"DEMCHKPT";
/// Version of the layout and of the payload's types. Bumped whenever either changes; a file
/// of another version is refused.
///
/// 5: the head names the integrator (`integrator`) and the state holds its per-body states.
/// 6: the state holds the energy ledger's books (`ledger`, absent when it is not kept).
/// 7: the wall histories are `WallLawHistory` (the law's history and a contact-in-progress
/// flag), each wall having its own law.
/// 8: the event-driven engine's body record laid out anew (its next crossing no longer
/// stored: the earliest of its per-axis crossings).
/// 9: the collision tracker's contacts in progress and records hold the contact point's
/// height (`collisions.csv` column `z`).
pub const FORMAT_VERSION: u32 = 9;
const HEADER_LEN: usize = 8 + 4 + 8 + 8;

/// Where the run loop stood at a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunPosition {
    /// Index of the stage in progress (or the number of stages when all are done).
    pub stage: usize,
    /// Steps done in that stage.
    pub done_in_stage: u64,
    /// Steps done in each stage.
    pub stage_steps_done: Vec<u64>,
    /// Wall-clock seconds of stepping before this checkpoint, over all earlier sessions.
    pub wall_s: f64,
    /// Length in bytes of `energy.csv` holding exactly the rows up to this checkpoint.
    pub energy_bytes: u64,
    /// Length in bytes of `collisions.csv` up to this checkpoint (0 without tracking).
    pub collisions_bytes: u64,
    /// Counts of the collisions tracked so far.
    pub collision_tally: Option<CollisionTally>,
}

/// Counts of the collisions tracked in a run (`summary.json`'s `collisions`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CollisionTally {
    /// Collisions completed while tracking.
    pub total: u64,
    /// Of those, binary (no third body).
    pub binary: u64,
    /// Rows written to collisions.csv (at most `analysis.max_collisions`).
    pub rows: u64,
    /// Binary collisions by regime name (with force histories).
    pub binary_regimes: std::collections::BTreeMap<String, u64>,
    /// Particle–particle collisions among the binary ones.
    pub binary_pairs: u64,
    /// Collisions that outlasted the force-history bound (`enduring`).
    pub enduring: u64,
}

/// What a checkpoint says about itself, readable before the state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointHead {
    /// Version of `dem` that wrote it.
    pub dem_version: String,
    /// The run it belongs to: its random id and the hash of its resolved scenario
    /// (`checkpoint.identity.json` of the run directory holds the same).
    pub identity: crate::rundir::RunIdentity,
    /// Stepping threads the run used when the checkpoint was written (a resumed run keeps
    /// them unless told otherwise).
    pub threads: usize,
    /// Contact model of the particles: `lsd` or `hertz-mindlin` (decides the history type).
    pub model: String,
    /// Integrator: `velocity-verlet` or `gear` (decides the per-body state type).
    pub integrator: String,
    /// The resolved scenario, as TOML.
    pub scenario: String,
    /// The run's position.
    pub position: RunPosition,
    /// The in-run collision tracker (its contacts in progress), if tracking.
    pub tracker: Option<dem_analysis::tracker::CollisionTracker>,
    /// The in-situ profile and distribution accumulators, if sampling.
    pub sampler: Option<dem_analysis::insitu::Sampler>,
}

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading failed.
    #[error("cannot read checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not a checkpoint, truncated, damaged, or of another version.
    #[error("{path} is not a usable checkpoint: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// There is no checkpoint in the directory.
    #[error("no checkpoint in {0} (neither {CHECKPOINT_FILE} nor {PREVIOUS_CHECKPOINT_FILE}): the run never wrote one")]
    Missing(PathBuf),
    /// The directory does not exist.
    #[error("{0} does not exist: nothing to resume")]
    NoDirectory(PathBuf),
}

/// FNV-1a, 64 bits (Fowler, Noll, Vo): enough to catch truncation and damage, not tampering.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= b as u64;
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// The bytes of a checkpoint file for `head` and `state`: the soft engine's
/// [`SimulationState`], or the event-driven engine's state and position
/// (`crate::event_run`), which the head's `model` names.
pub fn encode<S: Serialize>(head: &CheckpointHead, state: &S) -> Result<Vec<u8>, OutputError> {
    let mut payload = postcard::to_stdvec(head).map_err(|e| OutputError::Invalid(format!("checkpoint head: {e}")))?;
    payload.extend(postcard::to_stdvec(state).map_err(|e| OutputError::Invalid(format!("checkpoint state: {e}")))?);
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Checks the header and the hash; returns the payload.
fn payload<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a [u8], CheckpointError> {
    let invalid = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason };
    if bytes.len() < HEADER_LEN || &bytes[..8] != MAGIC {
        return Err(invalid("it does not start with the checkpoint header (magic DEMCHKPT)".into()));
    }
    let word = |at: usize, n: usize| -> u64 {
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(&bytes[at..at + n]);
        u64::from_le_bytes(b)
    };
    let version = word(8, 4) as u32;
    if version != FORMAT_VERSION {
        return Err(invalid(format!(
            "format version {version}, this dem ({}) reads version {FORMAT_VERSION}",
            env!("CARGO_PKG_VERSION")
        )));
    }
    let length = word(12, 8);
    let available = (bytes.len() - HEADER_LEN) as u64;
    if length != available {
        return Err(invalid(format!(
            "truncated or padded: the header says {length} bytes of state, the file holds {available}"
        )));
    }
    let data = &bytes[HEADER_LEN..];
    if fnv1a(data) != word(20, 8) {
        return Err(invalid("damaged: the checksum does not match".into()));
    }
    Ok(data)
}

/// Reads and checks the head of the checkpoint in `bytes` (read from `path`).
pub fn decode_head(bytes: &[u8], path: &Path) -> Result<CheckpointHead, CheckpointError> {
    let data = payload(bytes, path)?;
    postcard::take_from_bytes::<CheckpointHead>(data)
        .map(|(head, _)| head)
        .map_err(|e| CheckpointError::Invalid { path: path.to_path_buf(), reason: format!("head: {e}") })
}

/// Reads the head and the state, with pair history type `H`, integrator state type `B` and
/// wall history type `W`.
pub fn decode<H: DeserializeOwned, B: DeserializeOwned, W: DeserializeOwned>(
    bytes: &[u8],
    path: &Path,
) -> Result<(CheckpointHead, SimulationState<H, B, W>), CheckpointError> {
    decode_as(bytes, path)
}

/// Reads the head and a state of type `S` (what [`encode`] wrote).
pub fn decode_as<S: DeserializeOwned>(bytes: &[u8], path: &Path) -> Result<(CheckpointHead, S), CheckpointError> {
    let invalid = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason };
    let data = payload(bytes, path)?;
    let (head, rest) = postcard::take_from_bytes::<CheckpointHead>(data).map_err(|e| invalid(format!("head: {e}")))?;
    let (state, rest) = postcard::take_from_bytes::<S>(rest).map_err(|e| invalid(format!("state: {e}")))?;
    if !rest.is_empty() {
        return Err(invalid(format!("{} bytes after the state", rest.len())));
    }
    Ok((head, state))
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// Writes `bytes` as `dir/name`, keeping the previous `dir/name` as `dir/previous` until the
/// new one is complete (see the module docs). With `previous = None` the old file is simply
/// replaced.
pub fn write_rotating(dir: &Path, name: &str, previous: Option<&str>, bytes: &[u8]) -> Result<(), OutputError> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp"));
    let mut f = File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    if let Some(previous) = previous
        && path.exists()
    {
        let prev = dir.join(previous);
        std::fs::rename(&path, &prev).map_err(io(&prev))?;
    }
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    // Make the renames durable; not every platform can open a directory for syncing.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The bytes of the newest usable checkpoint in `dir` and the file they came from: the latest,
/// or the previous one if the latest is missing or damaged. Also returns the reason the latest
/// was passed over, if it was.
pub fn read_latest(dir: &Path) -> Result<(Vec<u8>, PathBuf, Option<String>), CheckpointError> {
    if !dir.is_dir() {
        return Err(CheckpointError::NoDirectory(dir.to_path_buf()));
    }
    let mut skipped = None;
    for name in [CHECKPOINT_FILE, PREVIOUS_CHECKPOINT_FILE] {
        let path = dir.join(name);
        match std::fs::read(&path) {
            Ok(bytes) => match decode_head(&bytes, &path) {
                Ok(_) => return Ok((bytes, path, skipped)),
                Err(e) => {
                    if name == PREVIOUS_CHECKPOINT_FILE {
                        return Err(match skipped {
                            Some(first) => CheckpointError::Invalid { path, reason: format!("{e}; and {first}") },
                            None => e,
                        });
                    }
                    skipped = Some(e.to_string());
                }
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(CheckpointError::Io { path, source }),
        }
    }
    match skipped {
        Some(reason) => Err(CheckpointError::Invalid { path: dir.join(CHECKPOINT_FILE), reason }),
        None => Err(CheckpointError::Missing(dir.to_path_buf())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::{Particle, StepStatistics, Vec3};

    fn sample() -> (CheckpointHead, SimulationState<[f64; 3], dem_integrators::GearState>) {
        let head = CheckpointHead {
            dem_version: "test".into(),
            identity: crate::rundir::RunIdentity::new("name = 'x'\n"),
            threads: 2,
            model: "lsd".into(),
            integrator: "gear".into(),
            scenario: "name = 'x'\n".into(),
            position: RunPosition {
                stage: 1,
                done_in_stage: 7,
                stage_steps_done: vec![10, 7],
                wall_s: 0.5,
                energy_bytes: 123,
                collisions_bytes: 0,
                collision_tally: None,
            },
            tracker: None,
            sampler: None,
        };
        let mut p = Particle::solid_sphere(3, Vec3::new(0.1, 0.2, 0.3), Vec3::new(1.0 / 3.0, -0.0, 1e-300), 0.5, 1.0);
        p.force = Vec3::new(f64::MIN_POSITIVE, 2.0f64.sqrt(), -7.0);
        let state = SimulationState {
            particles: vec![p],
            pairs: vec![],
            pair_histories: vec![],
            reference_positions: vec![Vec3::new(0.1, 0.2, 0.3 + 1e-17)],
            wall_histories: vec![vec![[1.0 / 7.0, 0.0, -1e-9]]],
            dt: 1e-5 / 3.0,
            stage_start_time: 0.1 + 0.2,
            stage_steps: 7,
            step: 17,
            neighbour_builds: 2,
            statistics: StepStatistics::default(),
            body_states: vec![dem_integrators::GearState {
                acceleration: Vec3::new(1.0 / 3.0, -0.0, 1e-300),
                angular_snap: Vec3::new(f64::MAX, -7.0, 0.1),
                ..Default::default()
            }],
            ledger: Some(dem_core::LedgerState {
                blocks: [dem_core::LedgerBlock::default(); 2],
                initial_elastic: Some(dem_contact::ElasticEnergy { normal: 1.0 / 3.0, tangential: 1e-300 }),
                initial_mechanical: -0.1 - 0.2,
            }),
        };
        (head, state)
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let (head, state) = sample();
        let bytes = encode(&head, &state).unwrap();
        let (h, s) = decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(&bytes, Path::new("x")).unwrap();
        assert_eq!(h.position, head.position);
        assert_eq!((h.model, h.scenario, h.integrator), (head.model, head.scenario, head.integrator));
        assert_eq!((h.identity, h.threads), (head.identity, head.threads));
        assert_eq!(s, state);
        assert_eq!(s.dt.to_bits(), state.dt.to_bits());
        assert_eq!(s.particles[0].velocity.y.to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn damage_is_refused() {
        let (head, state) = sample();
        let bytes = encode(&head, &state).unwrap();
        let path = Path::new("c.bin");
        // Every truncation.
        for n in 0..bytes.len() {
            assert!(
                decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(&bytes[..n], path).is_err(),
                "truncated to {n} bytes"
            );
        }
        // Every single flipped bit of the payload is caught by the checksum.
        for k in HEADER_LEN..bytes.len() {
            let mut b = bytes.clone();
            b[k] ^= 0x10;
            let e = decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(&b, path).unwrap_err().to_string();
            assert!(e.contains("checksum"), "{e}");
        }
        let mut b = bytes.clone();
        b[8] = 99;
        let e = decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(&b, path).unwrap_err().to_string();
        assert!(e.contains("format version 99"), "{e}");
        // A file of the previous version (8: before the tracker kept contact heights) is refused
        // with a message naming both versions.
        b[8..12].copy_from_slice(&(FORMAT_VERSION - 1).to_le_bytes());
        let e = decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(&b, path).unwrap_err().to_string();
        let (old, new) = (format!("format version {}", FORMAT_VERSION - 1), format!("reads version {FORMAT_VERSION}"));
        assert!(e.contains(&old) && e.contains(&new), "{e}");
        let e = decode::<[f64; 3], dem_integrators::GearState, [f64; 3]>(b"not a checkpoint at all, just text", path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("header"), "{e}");
    }

    #[test]
    fn rotation_keeps_the_previous_file() {
        let dir = std::env::temp_dir().join(format!("dem-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (head, state) = sample();
        let first = encode(&head, &state).unwrap();
        write_rotating(&dir, CHECKPOINT_FILE, Some(PREVIOUS_CHECKPOINT_FILE), &first).unwrap();
        let mut later = state.clone();
        later.step = 99;
        let second = encode(&head, &later).unwrap();
        write_rotating(&dir, CHECKPOINT_FILE, Some(PREVIOUS_CHECKPOINT_FILE), &second).unwrap();
        assert_eq!(std::fs::read(dir.join(PREVIOUS_CHECKPOINT_FILE)).unwrap(), first);
        let (bytes, path, skipped) = read_latest(&dir).unwrap();
        assert_eq!(bytes, second);
        assert!(path.ends_with(CHECKPOINT_FILE) && skipped.is_none());
        // A damaged latest falls back to the previous one, saying why.
        std::fs::write(dir.join(CHECKPOINT_FILE), &second[..second.len() - 3]).unwrap();
        let (bytes, path, skipped) = read_latest(&dir).unwrap();
        assert_eq!(bytes, first);
        assert!(path.ends_with(PREVIOUS_CHECKPOINT_FILE));
        assert!(skipped.unwrap().contains("truncated"));
        std::fs::remove_file(dir.join(CHECKPOINT_FILE)).unwrap();
        std::fs::remove_file(dir.join(PREVIOUS_CHECKPOINT_FILE)).unwrap();
        assert!(matches!(read_latest(&dir), Err(CheckpointError::Missing(_))));
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(read_latest(&dir), Err(CheckpointError::NoDirectory(_))));
    }
}
