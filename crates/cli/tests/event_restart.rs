//! Checkpoints of the event-driven engine through `dem run`: a `walton` bed stopped with
//! `--stop-after N` (N counting events, drawn at random over the run) or `--stop-at-time`, or
//! killed with SIGKILL at arbitrary moments while it writes a checkpoint every few thousand
//! events, and resumed with `--resume`, writes the same bytes as the run that never stopped:
//! energy.csv, collisions.csv, profiles.csv, distributions.csv, every dump, and the final
//! checkpoint's engine state.

use dem_scenario::checkpoint::{CHECKPOINT_FILE, PREVIOUS_CHECKPOINT_FILE};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-event-restart-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn run_ok(cmd: &mut Command) -> Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Two stages of a shaken bed of 200 hard spheres (the second with another soft step, so its
/// instants fall elsewhere), energy rows, dumps and in-situ samples at intervals that do not
/// divide each other, collisions recorded in both stages, a checkpoint every
/// `checkpoint_every` events.
fn scenario(dir: &Path, cycles: u32, checkpoint_every: u64) -> PathBuf {
    let path = dir.join("walton.toml");
    let text = format!(
        r#"name = "event-restart"
seed = 3
[particles]
count = 200
placement = "random"
[box]
lx = 8.0
ly = 8.0
[contact]
model = "walton"
restitution = 0.9
mu = 0.4
kappa = 0.75
[contact.parameters]
tc = 3.1e-4
beta0 = 0.35
[lid]
height = 80.0
[[stages]]
name = "warm"
dt_over_tc = 10
cycles = {cycles}
energy_every = 3000
dump_every = 7000
[[stages]]
name = "shake"
dt_over_tc = 25
cycles = {cycles}
energy_every = 5000
dump_every = 11000
[checkpoint]
every_steps = {checkpoint_every}
every_minutes = 0.0
[analysis]
collisions = true
stages = ["warm", "shake"]
sample_every = 900
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The engine state of the final checkpoint in `dir`: the payload's bytes after the head
/// (whose wall time differs between runs; postcard writes one value one way only, so the head
/// read and written again has the bytes it had).
fn final_state(dir: &Path) -> Vec<u8> {
    let path = dir.join(CHECKPOINT_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let head = dem_scenario::checkpoint::decode_head(&bytes, &path).unwrap();
    assert_eq!(head.position.stage, 2, "the run in {} did not finish", dir.display());
    assert_eq!(head.model, "walton");
    let head_bytes = postcard::to_stdvec(&head).unwrap();
    // The file: 28 bytes of header (magic, version, length, hash), the head, the state.
    assert!(bytes[28..].starts_with(&head_bytes));
    bytes[28 + head_bytes.len()..].to_vec()
}

/// Every output except `summary.json` (wall-clock times) is byte-identical, and so is the
/// final engine state.
fn assert_same_outputs(reference: &Path, other: &Path) {
    for file in ["energy.csv", "collisions.csv", "profiles.csv", "distributions.csv"] {
        let a = std::fs::read(reference.join(file)).unwrap();
        let b = std::fs::read(other.join(file)).unwrap();
        assert!(a == b, "{file} differs ({} vs {} bytes)", a.len(), b.len());
        assert!(a.iter().filter(|&&c| c == b'\n').count() > 3, "{file} has no rows");
    }
    let names = |dir: &Path| {
        let mut names: Vec<_> = std::fs::read_dir(dir.join("dumps"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| !n.to_string_lossy().starts_with('.'))
            .collect();
        names.sort();
        names
    };
    let dumps = names(reference);
    assert!(dumps.len() >= 4, "{dumps:?}");
    assert_eq!(dumps, names(other), "other dumps");
    for name in &dumps {
        let a = std::fs::read(reference.join("dumps").join(name)).unwrap();
        let b = std::fs::read(other.join("dumps").join(name)).unwrap();
        assert!(a == b, "{name:?} differs");
    }
    assert!(final_state(reference) == final_state(other), "the final engine states differ");
    assert_eq!(summary(other)["status"], "completed");
    assert_eq!(event_counts(other), event_counts(reference));
}

/// `summary.json`'s `events` without the rates (which hold wall times).
fn event_counts(dir: &Path) -> serde_json::Value {
    let mut events = summary(dir)["events"].clone();
    let map = events.as_object_mut().unwrap();
    map.remove("events_per_s");
    map.remove("simulated_time_per_wall_s");
    events
}

/// A small deterministic generator (no dependence on the clock).
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) % n
    }
}

#[test]
fn stopped_at_random_events_and_resumed_is_the_same_run_byte_for_byte() {
    let dir = scratch("stop");
    let file = scenario(&dir, 40, 0);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let events = summary(&reference)["steps"].as_u64().unwrap();
    assert!(events > 15_000, "only {events} events");
    let mut rng = Lcg(18);
    // Three stops at random events, one after the other in the same directory.
    let mut stops: Vec<u64> = (0..3).map(|_| 1 + rng.below(events - 1)).collect();
    stops.sort_unstable();
    let out = dir.join("stopped");
    for (k, &stop) in stops.iter().enumerate() {
        let mut cmd = dem();
        if k == 0 {
            cmd.args(["run", "-q"]).arg(&file).arg("--out").arg(&out);
        } else {
            cmd.args(["run", "-q", "--resume"]).arg(&out);
        }
        run_ok(cmd.args(["--stop-after", &stop.to_string()]));
        let s = summary(&out);
        assert_eq!(s["status"], "stopped");
        assert_eq!(s["steps"], stop, "stopped after {} events, not {stop}", s["steps"]);
    }
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
    assert_same_outputs(&reference, &out);
    // Resuming a finished run changes nothing.
    let before = std::fs::read(reference.join("energy.csv")).unwrap();
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&reference));
    assert!(std::fs::read(reference.join("energy.csv")).unwrap() == before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn stopped_at_a_time_and_resumed_is_the_same_run() {
    let dir = scratch("time");
    let file = scenario(&dir, 4, 0);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let total = summary(&reference)["simulated_time"].as_f64().unwrap();
    // Inside the second stage, between its instants.
    let stop = 0.7 * total;
    let out = dir.join("stopped");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-at-time", &stop.to_string()]));
    let s = summary(&out);
    assert_eq!(s["status"], "stopped");
    assert_eq!(s["simulated_time"].as_f64().unwrap(), stop, "the clock stops at the time asked");
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
    assert_same_outputs(&reference, &out);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Killed with SIGKILL at arbitrary moments (checkpoints every 4000 events, so a kill may
/// land while one is written) and resumed from whatever checkpoint it left.
#[test]
fn killed_at_arbitrary_moments_and_resumed_is_the_same_run() {
    let dir = scratch("kill");
    let file = scenario(&dir, 200, 4000);
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let out = dir.join("killed");
    let mut rng = Lcg(2026);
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
        if attempts <= 10 {
            std::thread::sleep(Duration::from_millis(20 + rng.below(300)));
        }
        if attempts <= 10 && child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL on Unix
            child.wait().unwrap();
            kills += 1;
        } else {
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", stderr(&o));
            break;
        }
    }
    println!("{kills} kills in {attempts} attempts");
    assert!(kills >= 3, "only {kills} kills: the run is too short for this test");
    assert_same_outputs(&reference, &out);
    std::fs::remove_dir_all(&dir).unwrap();
}
