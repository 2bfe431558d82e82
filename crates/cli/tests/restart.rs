//! Checkpoint and restart through the `dem` binary: a run stopped and resumed, or killed with
//! SIGKILL at arbitrary moments and resumed, ends in exactly the state and outputs of an
//! uninterrupted run; damaged checkpoints are refused with a clear message.

use dem_cli::checkpoint::{CHECKPOINT_FILE, PREVIOUS_CHECKPOINT_FILE, decode};
use dem_contact::{ContactModel, LinearSpringDashpot};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

type History = <LinearSpringDashpot as ContactModel>::History;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-restart-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Two stages with different time steps, energy rows, snapshots and checkpoints at intervals
/// that do not divide each other, so a stop can fall anywhere relative to them.
fn scenario(dir: &Path, particles: usize, steps: u64, checkpoint_every: u64) -> PathBuf {
    let path = dir.join("scenario.toml");
    let text = format!(
        r#"name = "restart-test"
seed = 11
[particles]
count = {particles}
[box]
lx = 12.0
ly = 12.0
[[stages]]
name = "coarse"
dt_over_tc = 10.0
steps = {steps}
energy_every = 100
dump_every = 1000
[[stages]]
name = "fine"
dt_over_tc = 50.0
steps = {steps}
energy_every = 250
dump_every = 1500
[checkpoint]
every_steps = {checkpoint_every}
every_minutes = 0.0
[analysis]
sample_every = 50
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run_ok(cmd: &mut Command) -> Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

/// The simulation state of the checkpoint in `dir`, re-encoded with postcard: equal bytes mean
/// every position, velocity, force, history and counter is bit-identical.
fn state_bytes(dir: &Path) -> Vec<u8> {
    let path = dir.join(CHECKPOINT_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let (head, state) = decode::<History, (), dem_contact::WallLawHistory<History>>(&bytes, &path).unwrap();
    assert_eq!(head.position.stage, 2, "the run in {} did not finish", dir.display());
    assert!(
        state.pair_histories.iter().any(|h| *h != History::default()),
        "no tangential spring was loaded at the end"
    );
    postcard::to_stdvec(&state).unwrap()
}

/// Every output except `summary.json` (which holds wall-clock times) is byte-identical, and
/// so is the final state.
fn assert_same_outputs(reference: &Path, other: &Path) {
    for file in ["energy.csv", "collisions.csv", "profiles.csv", "distributions.csv"] {
        let a = std::fs::read(reference.join(file)).unwrap();
        let b = std::fs::read(other.join(file)).unwrap();
        assert!(a == b, "{file} differs ({} vs {} bytes)", a.len(), b.len());
        assert!(a.iter().filter(|&&c| c == b'\n').count() > 2, "{file} has no rows");
    }
    let mut dumps: Vec<_> =
        std::fs::read_dir(reference.join("dumps")).unwrap().map(|e| e.unwrap().file_name()).collect();
    dumps.sort();
    assert!(dumps.len() >= 5, "{dumps:?}");
    for name in &dumps {
        let a = std::fs::read(reference.join("dumps").join(name)).unwrap();
        let b = std::fs::read(other.join("dumps").join(name)).unwrap_or_default();
        assert!(a == b, "{name:?} differs");
    }
    let extra: Vec<_> = std::fs::read_dir(other.join("dumps"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| !dumps.contains(n) && !n.to_string_lossy().starts_with('.'))
        .collect();
    assert!(extra.is_empty(), "extra snapshots {extra:?}");
    assert!(state_bytes(reference) == state_bytes(other), "final states differ");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(other.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
}

/// N steps, a checkpoint, N more steps: the same as 2N uninterrupted steps, bit for bit, for
/// stops inside a stage (between output intervals) and exactly at the stage boundary.
#[test]
fn stop_and_resume_is_bit_identical() {
    let dir = scratch("stop");
    let file = scenario(&dir, 400, 3000, 700);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    for stop in [1234u64, 3000, 4100] {
        let out = dir.join(format!("stopped-{stop}"));
        run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-after", &stop.to_string()]));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "stopped");
        assert_eq!(summary["steps"], stop);
        run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
        assert_same_outputs(&reference, &out);
    }
    // Resuming a finished run changes nothing.
    let before = std::fs::read(reference.join("energy.csv")).unwrap();
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&reference));
    assert!(std::fs::read(reference.join("energy.csv")).unwrap() == before);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--stop-at-time T` stops at the first step whose time reaches T (steps = ⌈T/Δt⌉ in the
/// first stage, Δt from the run's summary), with a checkpoint; resumed, the run is the
/// uninterrupted one, bit for bit.
#[test]
fn stop_at_time_stops_at_the_first_step_reaching_it_and_resumes_bit_identically() {
    let dir = scratch("stop-at-time");
    let file = scenario(&dir, 400, 3000, 700);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reference.join("summary.json")).unwrap()).unwrap();
    let dt = summary["stages"][0]["dt"].as_f64().unwrap();
    // 1234.4 steps' time: the stop comes after step 1235.
    let t_stop = 1234.4 * dt;
    let out = dir.join("stopped");
    run_ok(
        dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-at-time", &format!("{t_stop:e}")]),
    );
    let stopped: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(stopped["status"], "stopped");
    assert_eq!(stopped["steps"], 1235);
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
    assert_same_outputs(&reference, &out);
    let o =
        dem().args(["run", "-q", "--stop-at-time=-1"]).arg(&file).arg("--out").arg(dir.join("bad")).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("--stop-at-time = -1 is out of range"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--threads 2` writes the same bytes as one thread, also when stopped and resumed with the
/// other count.
#[test]
fn two_threads_write_the_same_outputs() {
    let dir = scratch("threads");
    let file = scenario(&dir, 400, 3000, 700);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let two = dir.join("two");
    run_ok(dem().args(["run", "-q", "--threads", "2"]).arg(&file).arg("--out").arg(&two));
    assert_same_outputs(&reference, &two);
    // The last stage tracks collisions in-run, so it steps on one thread.
    assert_eq!(stage_threads(&reference), [1, 1]);
    assert_eq!(stage_threads(&two), [2, 1]);
    let mixed = dir.join("mixed");
    run_ok(dem().args(["run", "-q", "--threads", "2", "--stop-after", "1900"]).arg(&file).arg("--out").arg(&mixed));
    run_ok(dem().args(["run", "-q", "--threads", "1", "--resume"]).arg(&mixed));
    assert_same_outputs(&reference, &mixed);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `threads` of each stage in `summary.json` of `dir`.
fn stage_threads(dir: &Path) -> Vec<u64> {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    summary["stages"].as_array().unwrap().iter().map(|s| s["threads"].as_u64().unwrap()).collect()
}

/// A small deterministic generator for the kill delays (no dependence on the clock).
struct Lcg(u64);

impl Lcg {
    fn next_millis(&mut self, low: u64, high: u64) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        low + (self.0 >> 33) % (high - low)
    }
}

/// A run killed with SIGKILL at arbitrary moments, and resumed each time from whatever
/// checkpoint it left, always ends in the uninterrupted run's state and outputs.
#[test]
fn killed_runs_resume_to_the_same_state() {
    let dir = scratch("kill");
    let file = scenario(&dir, 1600, 20000, 900);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let out = dir.join("killed");
    let mut delays = Lcg(2026);
    let (mut kills, mut attempts) = (0, 0);
    loop {
        attempts += 1;
        let mut cmd = dem();
        if out.join(CHECKPOINT_FILE).exists() || out.join(PREVIOUS_CHECKPOINT_FILE).exists() {
            cmd.args(["run", "-q", "--resume"]).arg(&out);
        } else {
            cmd.args(["run", "-q"]).arg(&file).arg("--out").arg(&out);
        }
        let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        if attempts <= 12 {
            std::thread::sleep(Duration::from_millis(delays.next_millis(5, 250)));
        }
        let finished = if attempts <= 12 && child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL on Unix
            child.wait().unwrap();
            kills += 1;
            false
        } else {
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", stderr(&o));
            true
        };
        if finished {
            break;
        }
    }
    println!("{kills} kills in {attempts} attempts");
    assert!(kills >= 3, "only {kills} kills: the run is too short for this test");
    assert_same_outputs(&reference, &out);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Damaged, truncated, foreign and missing checkpoints are refused with a message naming the
/// file and the problem; a damaged latest checkpoint falls back to the previous one.
#[test]
fn bad_checkpoints_are_refused() {
    let dir = scratch("bad");
    let file = scenario(&dir, 200, 500, 200);
    let out = dir.join("run");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-after", "600"]));
    let latest = out.join(CHECKPOINT_FILE);
    let good = std::fs::read(&latest).unwrap();

    // Truncated latest: resumed from the previous one, with a warning.
    std::fs::write(&latest, &good[..good.len() / 2]).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("truncated") && stderr(&o).contains(PREVIOUS_CHECKPOINT_FILE), "{}", stderr(&o));

    // Both damaged: refused, naming the problem.
    let mut flipped = good.clone();
    let k = flipped.len() - 10;
    flipped[k] ^= 1;
    std::fs::write(&latest, &flipped).unwrap();
    std::fs::write(out.join(PREVIOUS_CHECKPOINT_FILE), b"DEMCHKPT garbage").unwrap();
    let o = dem().args(["run", "--resume"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("checksum") && e.contains("not a usable checkpoint"), "{e}");

    // Another format version.
    let mut other = good.clone();
    other[8] = 10;
    std::fs::write(&latest, &other).unwrap();
    std::fs::remove_file(out.join(PREVIOUS_CHECKPOINT_FILE)).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("format version 10"), "{}", stderr(&o));

    // No checkpoint at all.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&empty).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no checkpoint in"), "{}", stderr(&o));

    // --resume takes no scenario.
    let o = dem().args(["run", "--resume"]).arg(&out).arg(&file).output().unwrap();
    assert!(!o.status.success());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A stage run `until_steady` stops at its minimum length at the earliest, records where the
/// energy series became steady, and resumes exactly (its series is read back from energy.csv).
#[test]
fn until_steady_stage_ends_and_resumes_exactly() {
    let dir = scratch("steady");
    let file = dir.join("steady.toml");
    std::fs::write(
        &file,
        r#"name = "steady"
[particles]
count = 400
[box]
lx = 10.0
ly = 10.0
[contact]
kn = 1e5
[[stages]]
name = "equilibrate"
dt_over_tc = 10
steps = 3000
until_steady = true
max_steps = 400000
energy_every = 100
[[stages]]
name = "production"
dt_over_tc = 10
steps = 2000
[checkpoint]
every_steps = 500
every_minutes = 0.0
"#,
    )
    .unwrap();
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reference.join("summary.json")).unwrap()).unwrap();
    let stage = &summary["stages"][0];
    let done = stage["steps_done"].as_u64().unwrap();
    assert!((3000..=400_000).contains(&done), "{stage}");
    match stage["ended_by"].as_str().unwrap() {
        "steady-state" => assert!(stage["steady_state_step"].as_u64().unwrap() <= done, "{stage}"),
        "max_steps" => assert_eq!(done, 400_000),
        other => panic!("ended by {other}"),
    }
    assert_eq!(summary["stages"][1]["steps_done"], 2000);
    // Stopped inside the stage, after its minimum, and resumed.
    let out = dir.join("stopped");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-after", "3300"]));
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
    for name in ["energy.csv", "collisions.csv"] {
        let a = std::fs::read(reference.join(name)).unwrap();
        let b = std::fs::read(out.join(name)).unwrap();
        assert!(a == b, "{name} differs after resuming inside an until_steady stage");
    }
    let resumed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(resumed["stages"][0]["steps_done"], stage["steps_done"]);
    assert_eq!(resumed["stages"][0]["steady_state_step"], stage["steady_state_step"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
