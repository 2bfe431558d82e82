//! Runs that cannot eat another run or lose their work: signals stop a run cleanly and
//! resumably, a run directory is locked, a checkpoint of another run is refused, output paths
//! stay where they belong, and a run notices its directory disappearing.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-guards-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A small bed: 100 spheres in 5 d x 5 d, `steps` steps, energy rows every 100 steps, no
/// in-run analysis (so that both threads step it).
fn small(steps: u64) -> Vec<String> {
    [
        "particles.count=100".to_string(),
        "box.lx=5".into(),
        "box.ly=5".into(),
        format!("stages.0={{name=\"bed\",dt_over_tc=10,steps={steps},energy_every=100}}"),
        "analysis.collisions=false".into(),
        "analysis.sample_every=0".into(),
        "checkpoint.every_minutes=0".into(),
    ]
    .into_iter()
    .flat_map(|s| ["--set".to_string(), s])
    .collect()
}

fn run(args: &[String], out: &Path, extra: &[&str]) -> Output {
    dem().arg("run").args(args).arg("--out").arg(out).arg("-q").args(extra).output().unwrap()
}

fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn spawn_run(args: &[String], out: &Path) -> Child {
    dem().arg("run").args(args).arg("--out").arg(out).arg("-q").stderr(Stdio::piped()).spawn().unwrap()
}

/// Waits until the run in `out` has written energy rows past its first checkpoint.
fn wait_running(out: &Path) {
    wait_for("the run to step", Duration::from_secs(60), || {
        std::fs::metadata(out.join("energy.csv")).is_ok_and(|m| m.len() > 2000)
    });
}

fn signal(pid: u32, name: &str) {
    let k = Command::new("kill").args(["-s", name, &pid.to_string()]).status().unwrap();
    assert!(k.success());
}

/// Each of SIGTERM, SIGINT and SIGHUP stops a run with a checkpoint, `summary.json` status
/// `stopped` naming the signal, and exit status 128 + its number; the resumed run ends with the
/// outputs of an uninterrupted one, byte for byte.
#[cfg(unix)]
#[test]
fn each_stop_signal_checkpoints_and_resumes_exactly() {
    let dir = scratch("signals");
    let args = small(3_000_000);
    let reference = dir.join("reference");
    let o = run(&args, &reference, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (name, number) in [("TERM", 15), ("INT", 2), ("HUP", 1)] {
        let out = dir.join(name);
        let mut child = spawn_run(&args, &out);
        wait_running(&out);
        signal(child.id(), name);
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(128 + number), "SIG{name}: {status:?}");
        let summary = json(&out.join("summary.json"));
        assert_eq!(summary["status"], "stopped", "SIG{name}: {summary}");
        assert_eq!(summary["signal"], format!("SIG{name}"), "{summary}");
        let steps = summary["steps"].as_u64().unwrap();
        assert!(steps > 0 && steps < 3_000_000, "SIG{name} stopped at step {steps}");
        assert!(!out.join("run.lock").exists(), "the lock is released");
        let o = dem().args(["run", "--resume"]).arg(&out).arg("-q").output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(json(&out.join("summary.json"))["status"], "completed");
        let a = std::fs::read(reference.join("energy.csv")).unwrap();
        let b = std::fs::read(out.join("energy.csv")).unwrap();
        assert!(a == b, "SIG{name}: energy.csv differs from the uninterrupted run's");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A second signal ends the run at once: two signals that arrive together, in the middle of a
/// chunk of steps, leave no summary.json behind (the first alone would have written one).
///
/// The run is held (SIGSTOP) while both are sent and released (SIGCONT) with both pending, so
/// that its one thread takes them one after the other before it steps again. Sent from a shell
/// to a running process instead, the second came too late whenever the shell lost its core
/// between the two `kill`s for longer than the run needed to stop (about a millisecond for
/// this bed): the test failed about one time in four on a loaded machine. Linux delivers
/// pending standard signals lowest number first, so SIGINT is the first here and SIGTERM the
/// second; either order is accepted.
#[cfg(unix)]
#[test]
fn a_second_signal_exits_at_once() {
    let dir = scratch("second");
    let out = dir.join("run");
    let mut child = spawn_run(&small(3_000_000), &out);
    wait_running(&out);
    let pid = child.id().to_string();
    let k = Command::new("sh")
        .args(["-c", "kill -s STOP $0 && kill -s TERM $0 && kill -s INT $0 && kill -s CONT $0", &pid])
        .status()
        .unwrap();
    assert!(k.success());
    let status = child.wait().unwrap();
    // The exit status is that of the second signal: 128 + 15 (SIGTERM) or 128 + 2 (SIGINT).
    assert!(matches!(status.code(), Some(143) | Some(130)), "{status:?}");
    assert!(!out.join("summary.json").exists(), "the run went on to write its summary");
    // What it had (the first checkpoint) resumes.
    let o = dem().args(["run", "--resume"]).arg(&out).args(["-q", "--stop-after", "1000"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// One process per run directory: a `--resume` of a running run is refused naming the process;
/// a lock left by a killed run is stale and taken over.
#[cfg(unix)]
#[test]
fn a_run_directory_is_locked() {
    let dir = scratch("lock");
    let out = dir.join("run");
    let mut child = spawn_run(&small(3_000_000), &out);
    wait_running(&out);
    let o = dem().args(["run", "--resume"]).arg(&out).arg("-q").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains(&format!("in use by dem run process {}", child.id())) && e.contains("run.lock"), "{e}");
    child.kill().unwrap(); // SIGKILL: the lock stays behind, stale
    let _ = child.wait();
    assert!(out.join("run.lock").is_file());
    let o = dem().args(["run", "--resume"]).arg(&out).args(["-q", "--stop-after", "1000"]).output().unwrap();
    assert!(o.status.success(), "a stale lock is taken over: {}", stderr(&o));
    assert!(!out.join("run.lock").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume` refuses a checkpoint copied from another run (another scenario, or the same
/// scenario started separately) and a scenario.toml edited since the start, saying what
/// differs; a moved run directory resumes; a checkpoint ahead of energy.csv is explained.
#[test]
fn checkpoints_belong_to_their_run() {
    let dir = scratch("identity");
    let a = dir.join("a");
    let b = dir.join("b");
    let c = dir.join("c");
    let args = small(4000);
    assert!(run(&args, &a, &["--stop-after", "2000"]).status.success());
    let mut other = small(4000);
    other.extend(["--set".into(), "particles.count=60".into()]);
    assert!(run(&other, &b, &["--stop-after", "2000"]).status.success());
    assert!(run(&args, &c, &["--stop-after", "2000"]).status.success());

    // Another scenario's checkpoint.
    std::fs::copy(b.join("checkpoint.bin"), dir.join("b.bin")).unwrap();
    std::fs::copy(a.join("checkpoint.bin"), b.join("checkpoint.bin")).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&b).arg("-q").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("belongs to run") && e.contains("another scenario"), "{e}");
    assert!(e.contains("particles.count: 60 -> 100"), "{e}");
    std::fs::copy(dir.join("b.bin"), b.join("checkpoint.bin")).unwrap();

    // The same scenario, another run.
    std::fs::copy(c.join("checkpoint.bin"), dir.join("c.bin")).unwrap();
    std::fs::copy(a.join("checkpoint.bin"), c.join("checkpoint.bin")).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&c).arg("-q").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("of the same scenario, started separately"), "{}", stderr(&o));
    std::fs::copy(dir.join("c.bin"), c.join("checkpoint.bin")).unwrap();

    // An edited scenario.toml.
    let scenario = std::fs::read_to_string(b.join("scenario.toml")).unwrap();
    std::fs::write(b.join("scenario.toml"), scenario.replace("seed = 1", "seed = 7")).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&b).arg("-q").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("was changed since the run started") && e.contains("seed: 7 -> 1"), "{e}");
    std::fs::write(b.join("scenario.toml"), scenario).unwrap();

    // energy.csv cut below what the checkpoint saw.
    let energy = std::fs::read(b.join("energy.csv")).unwrap();
    std::fs::write(b.join("energy.csv"), &energy[..energy.len() - 10]).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&b).arg("-q").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("was cut or replaced after that checkpoint") && !e.contains("internal error"), "{e}");
    std::fs::write(b.join("energy.csv"), &energy).unwrap();

    // A moved directory resumes, and ends as the unmoved run does.
    let moved = dir.join("moved");
    std::fs::rename(&c, &moved).unwrap();
    let o = dem().args(["run", "--resume"]).arg(&moved).arg("-q").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = dem().args(["run", "--resume"]).arg(&a).arg("-q").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(a.join("energy.csv")).unwrap(), std::fs::read(moved.join("energy.csv")).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--out` onto an existing run is refused; `--overwrite` replaces it, stale dumps included;
/// `--overwrite` never empties a directory that is not a run's.
#[test]
fn existing_outputs_are_not_overwritten_by_accident() {
    let dir = scratch("overwrite");
    let out = dir.join("run");
    let mut args = small(2000);
    args.extend(["--set".into(), "output.dump_every=500".into()]);
    assert!(run(&args, &out, &[]).status.success());
    let dumps = || std::fs::read_dir(out.join("dumps")).unwrap().count();
    assert_eq!(dumps(), 4, "steps 500, 1000, 1500, 2000");
    let o = run(&small(1000), &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("already holds a run") && stderr(&o).contains("--overwrite"), "{}", stderr(&o));
    let mut fewer = small(1000);
    fewer.extend(["--set".into(), "output.dump_every=1000".into()]);
    let o = run(&fewer, &out, &["--overwrite"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(dumps(), 1, "the old run's dumps are gone");
    let notes = dir.join("notes");
    std::fs::create_dir_all(&notes).unwrap();
    std::fs::write(notes.join("keep.txt"), "mine").unwrap();
    let o = run(&small(1000), &notes, &["--overwrite"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("replaces only run directories"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(notes.join("keep.txt")).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario's name becomes one path component under runs/, whatever it holds.
#[test]
fn scenario_names_stay_under_runs() {
    let dir = scratch("names");
    let cwd = dir.join("deep").join("cwd");
    std::fs::create_dir_all(&cwd).unwrap();
    for name in ["/abs/path", "../../x", ".."] {
        let o = dem()
            .current_dir(&cwd)
            .arg("run")
            .args(small(200))
            .args(["--set", &format!("name={name:?}"), "-q"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
    let made: Vec<String> =
        std::fs::read_dir(cwd.join("runs")).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(made.len(), 3, "{made:?}");
    assert!(!dir.join("x").exists() && !dir.join("deep").join("x").exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "nothing beside deep/");
    assert!(!Path::new("/abs/path").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run whose directory is deleted under it fails with a message instead of completing.
#[cfg(unix)]
#[test]
fn a_deleted_run_directory_fails_the_run() {
    let dir = scratch("deleted");
    let out = dir.join("run");
    let child = spawn_run(&small(3_000_000), &out);
    wait_running(&out);
    std::fs::remove_dir_all(&out).unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("was deleted or replaced while the run was writing"), "{}", stderr(&o));
    assert!(!out.exists(), "the directory is not recreated");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume` keeps the thread count of the run unless given another; usage errors exit 1 as
/// every other error does.
#[test]
fn resume_keeps_threads_and_usage_errors_exit_one() {
    let dir = scratch("threads");
    let out = dir.join("run");
    assert!(run(&small(3000), &out, &["--threads", "2", "--stop-after", "1000"]).status.success());
    let o = dem().args(["run", "--resume"]).arg(&out).args(["-q", "--stop-after", "2000"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json(&out.join("summary.json"))["stages"][0]["threads"], 2);
    let o = dem().args(["run", "--resume"]).arg(&out).args(["-q", "--threads", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json(&out.join("summary.json"))["stages"][0]["threads"], 1);
    for bad in [&["run", "--no-such-flag"][..], &["run", "--threads", "x"], &["frobnicate"], &["collide", "--psi1"]] {
        let o = dem().args(bad).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{bad:?}: {}", stderr(&o));
    }
    let o = dem().arg("--help").output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let o = dem().args(["run", "--resume"]).arg(dir.join("nowhere")).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no such directory"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Contacts longer than the force-history bound (10 contact times: 100 steps at t_c/10) keep
/// their row in collisions.csv, same columns, with regime `enduring`; shorter ones are
/// classified as before; summary.json counts them. The default preset's initial lattice
/// settles in contacts of about 102 steps.
#[test]
fn long_contacts_are_recorded_as_enduring() {
    let dir = scratch("enduring");
    let out = dir.join("run");
    let o = dem().args(["run", "--stop-after", "2000", "-q", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // `z` (the contact height) is appended after `regime`.
    assert_eq!(header[header.len() - 2..], ["regime", "z"]);
    let regime_at = header.len() - 2;
    let (mut enduring, mut rows) = (0u64, 0u64);
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{line}");
        let steps: u64 = cells[1].parse::<u64>().unwrap() - cells[0].parse::<u64>().unwrap();
        let regime = cells[regime_at];
        rows += 1;
        if regime == "enduring" {
            enduring += 1;
            // Begin and end are the steps before touching and after separating: more than the
            // bound's 100 steps of contact lie between them.
            assert!(steps > 100, "{line}");
        } else if steps < 100 {
            assert_ne!(regime, "unclassified", "a short contact keeps its regime: {line}");
        }
    }
    assert!(enduring > 0 && enduring < rows, "{enduring} enduring of {rows}");
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["collisions"]["n_enduring"], enduring, "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
