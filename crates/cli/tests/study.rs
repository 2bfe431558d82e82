//! End-to-end tests of `dem study` at a tiny size: the quick preset made tiny (the report's
//! files), a study killed with SIGKILL and resumed (finished points are not rerun), a point that
//! fails while the others finish, `--emit-jobs slurm` + `--collect`, and bad study files.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-study-test-{}-{name}", std::process::id()));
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

/// Overrides making the paper bed tiny: 200 particles in 10 d x 10 d, short stages.
const TINY: &[&str] = &[
    "particles.count=200",
    "box.lx=10",
    "box.ly=10",
    "stages.0.steps=2000",
    "stages.1.cycles=0.01",
    "stages.1.dump_every=100",
];

fn tiny_sets(cmd: &mut Command) -> &mut Command {
    for s in TINY {
        cmd.args(["--set", s]);
    }
    cmd
}

fn point_status(state: &Value, name: &str) -> String {
    state["points"].as_array().unwrap().iter().find(|p| p["name"] == name).unwrap()["status"]
        .as_str()
        .unwrap()
        .to_string()
}

/// Every `src="..."` of index.html names a file beside it.
fn assert_images_exist(report: &Path) {
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let mut n = 0;
    for part in html.split("src=\"").skip(1) {
        let name = part.split('"').next().unwrap();
        assert!(!name.contains('/') && !name.starts_with("http"), "not relative to the report: {name}");
        assert!(report.join(name).is_file(), "index.html references a missing {name}");
        n += 1;
    }
    assert!(n >= 10, "only {n} figures in index.html");
}

#[test]
fn quick_preset_made_tiny_writes_the_report() {
    let dir = scratch("quick");
    let out = dir.join("study");
    let o = tiny_sets(dem().args(["study", "--preset", "quick", "--kappa", "2/7,3/4", "--mu", "0.5", "--jobs", "2"]))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("started kappa0.2857_mu0.5") && err.contains("finished kappa0.75_mu0.5"), "{err}");
    let state = json(&out.join("study.json"));
    for name in ["kappa0.2857_mu0.5", "kappa0.75_mu0.5"] {
        assert_eq!(point_status(&state, name), "finished");
        assert!(out.join("scenarios").join(format!("{name}.toml")).is_file());
        let run = out.join("points").join(name);
        assert_eq!(json(&run.join("summary.json"))["status"], "completed");
        for a in ["analysis", "analysis-collisions"] {
            assert!(run.join(a).join("summary.json").is_file(), "{name}/{a}");
        }
        // The scenario holds the point's kappa and mu and the collision window.
        let sc = std::fs::read_to_string(run.join("scenario.toml")).unwrap();
        assert!(sc.contains("name = \"collisions\""), "{sc}");
    }
    let report = out.join("report");
    for f in [
        "index.html",
        "report.md",
        "ke_t_mu.png",
        "ke_r_mu.png",
        "ke_difference_mu.png",
        "velocity_distributions.png",
        "angular_velocity_distributions.png",
        "profile_phi_mu0.5.png",
        "profile_t_mu0.5.png",
        "profile_t_r_mu0.5.png",
        "profile_p_mu0.5.png",
        "cn_distribution.png",
        "sweep_kappa0.2857_beta_x.png",
        "sweep_kappa0.75_psi2_psi1.png",
        "convergence_full.png",
        "convergence_overlap_weighted.png",
    ] {
        assert!(report.join(f).is_file(), "report lacks {f}");
    }
    assert_images_exist(&report);
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("| KE_T difference between κ = 3/4 and 2/7 at μ = 0.5 | 30 % |"), "{md}");
    assert!(md.contains("not measured yet"), "{md}");
    // mu 0.1 and 0.3 are not in this study: said, not faked.
    assert!(md.contains("μ = 0.1 is not in this study"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn write_study(dir: &Path, body: &str) -> PathBuf {
    let path = dir.join("study.toml");
    let sets: Vec<String> = TINY.iter().map(|s| format!("\"{s}\"")).collect();
    std::fs::write(
        &path,
        format!(
            "name = \"t\"\nbase = \"paper\"\nset = [{}]\n{body}\n[sweep]\nenabled = false\n[convergence]\nenabled = false\n",
            sets.join(", ")
        ),
    )
    .unwrap();
    path
}

fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(unix)]
#[test]
fn killed_study_resumes_without_rerunning_finished_points() {
    use std::os::unix::process::CommandExt;
    let dir = scratch("resume");
    let out = dir.join("study");
    // Three points one at a time, each long enough (and checkpointed often) to be caught
    // half-way.
    let file = write_study(
        &dir,
        "kappa = [0.75]\nmu = [0.1, 0.3, 0.5]\njobs = 1\n\
         overrides = [{ set = [\"stages.0.steps=600000\", \"checkpoint.every_steps=20000\"] }]",
    );
    let mut child = dem().args(["study"]).arg(&file).arg("--out").arg(&out).process_group(0).spawn().unwrap();
    let pgid = child.id();
    let state_path = out.join("study.json");
    let second = out.join("points").join("kappa0.75_mu0.3");
    wait_for("the first point to finish and the second to checkpoint", Duration::from_secs(120), || {
        let Ok(text) = std::fs::read_to_string(&state_path) else { return false };
        let Ok(state) = serde_json::from_str::<Value>(&text) else { return false };
        point_status(&state, "kappa0.75_mu0.1") == "finished" && second.join("checkpoint.bin").is_file()
    });
    // SIGKILL the study and its children, as a lost node would: the study's process group,
    // and each child's (a study starts every child in a process group of its own, so that a
    // Ctrl-C reaches the study alone).
    let children: Vec<u64> =
        json(&state_path)["points"].as_array().unwrap().iter().filter_map(|p| p["pid"].as_u64()).collect();
    assert!(!children.is_empty(), "a point is running");
    let k = Command::new("kill").args(["-s", "KILL", "--", &format!("-{pgid}")]).status().unwrap();
    assert!(k.success());
    for pid in children {
        let _ = Command::new("kill").args(["-s", "KILL", "--", &format!("-{pid}")]).status();
    }
    let _ = child.wait();
    let first = out.join("points").join("kappa0.75_mu0.1");
    let summary_before = std::fs::read(first.join("summary.json")).unwrap();
    let mtime_before = std::fs::metadata(first.join("summary.json")).unwrap().modified().unwrap();

    let o = dem().args(["study", "--resume"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("1 finished, 2 to run"), "{err}");
    assert!(err.contains("started kappa0.75_mu0.3 (dem run --resume)"), "{err}");
    assert!(!err.contains("started kappa0.75_mu0.1"), "a finished point was rerun: {err}");
    assert_eq!(std::fs::read(first.join("summary.json")).unwrap(), summary_before);
    assert_eq!(std::fs::metadata(first.join("summary.json")).unwrap().modified().unwrap(), mtime_before);
    let state = json(&state_path);
    for p in state["points"].as_array().unwrap() {
        assert_eq!(p["status"], "finished", "{p}");
    }
    let runs =
        |name: &str| state["points"].as_array().unwrap().iter().find(|p| p["name"] == name).unwrap()["runs"].clone();
    assert_eq!(runs("kappa0.75_mu0.1"), 1);
    assert_eq!(runs("kappa0.75_mu0.3"), 2);
    assert_eq!(runs("kappa0.75_mu0.5"), 1);
    assert!(out.join("report").join("index.html").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A study killed on its own leaves its `dem run` child running: a second study on the same
/// directory is refused while the first lives, and `--resume` afterwards waits for the orphan
/// instead of starting the point twice.
#[cfg(unix)]
#[test]
fn resume_adopts_the_run_left_by_a_killed_study() {
    let dir = scratch("adopt");
    let out = dir.join("study");
    let file = write_study(
        &dir,
        "kappa = [0.75]\nmu = [0.1, 0.5]\njobs = 1\n\
         overrides = [{ set = [\"stages.0.steps=600000\", \"checkpoint.every_steps=20000\"] }]",
    );
    let mut child = dem().args(["study"]).arg(&file).arg("--out").arg(&out).spawn().unwrap();
    let state_path = out.join("study.json");
    wait_for("the first point to run", Duration::from_secs(60), || {
        std::fs::read_to_string(&state_path)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .is_some_and(|s| point_status(&s, "kappa0.75_mu0.1") == "running")
    });
    let o = dem().args(["study", "--resume"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("is in use by dem study process"), "{}", stderr(&o));
    child.kill().unwrap();
    let _ = child.wait();
    let o = dem().args(["study", "--resume"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("kappa0.75_mu0.1: adopting process"), "{err}");
    assert!(!err.contains("started kappa0.75_mu0.1"), "{err}");
    let state = json(&state_path);
    for p in state["points"].as_array().unwrap() {
        assert_eq!(p["status"], "finished", "{p}");
        assert_eq!(p["runs"], 1, "{p}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_failing_point_is_reported_and_the_others_finish() {
    let dir = scratch("fail");
    let out = dir.join("study");
    // A normal stiffness of 5 m g/d: the overlap limit stops that run at once.
    let file = write_study(&dir, "kappa = [0.75]\nmu = [0.1, 0.5]\n[[overrides]]\nmu = 0.5\nset = [\"contact.kn=5\"]");
    let o = dem().args(["study", "--jobs", "2"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("FAILED kappa0.75_mu0.5") && err.contains("overlap"), "{err}");
    assert!(err.contains("1 of 2 points failed: kappa0.75_mu0.5"), "{err}");
    let state = json(&out.join("study.json"));
    assert_eq!(point_status(&state, "kappa0.75_mu0.1"), "finished");
    assert_eq!(point_status(&state, "kappa0.75_mu0.5"), "failed");
    let p = state["points"].as_array().unwrap().iter().find(|p| p["name"] == "kappa0.75_mu0.5").unwrap().clone();
    assert!(p["error"].as_str().unwrap().contains("overlap"), "{p}");
    let md = std::fs::read_to_string(out.join("report").join("report.md")).unwrap();
    assert!(md.contains("| kappa0.75_mu0.5 | 0.7500 | 0.5 | failed | the simulation was stopped"), "{md}");
    assert!(out.join("report").join("ke_t_mu.png").is_file());
    // Resuming does not rerun the failed point (deterministic) unless asked.
    let o = dem().args(["study", "--resume"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("failed earlier"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn emitted_slurm_jobs_and_collect() {
    let dir = scratch("slurm");
    let out = dir.join("study");
    let file = write_study(&dir, "kappa = [\"2/7\", 0.75]\nmu = [0.5]");
    let o = dem().args(["study", "--emit-jobs", "slurm"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let script = std::fs::read_to_string(out.join("jobs").join("slurm.sh")).unwrap();
    assert!(script.contains("#SBATCH --array=0-1"), "{script}");
    assert!(script.contains("POINTS=(kappa0.2857_mu0.5 kappa0.75_mu0.5)"), "{script}");
    assert!(!out.join("points").exists(), "--emit-jobs ran something");
    assert!(out.join("logs").is_dir(), "slurm needs the directory of --output");
    // Emitting again for the existing directory works too.
    let o = dem().args(["study", "--emit-jobs", "slurm"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // One point "runs on the cluster": a plain dem run of its scenario file.
    let name = "kappa0.75_mu0.5";
    let o = dem()
        .args(["run", "--quiet"])
        .arg(out.join("scenarios").join(format!("{name}.toml")))
        .arg("--out")
        .arg(out.join("points").join(name))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = dem().args(["study", "--collect"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("points").join(name).join("analysis").join("summary.json").is_file());
    let state = json(&out.join("study.json"));
    assert_eq!(point_status(&state, name), "finished");
    assert_eq!(point_status(&state, "kappa0.2857_mu0.5"), "pending");
    let md = std::fs::read_to_string(out.join("report").join("report.md")).unwrap();
    assert!(md.contains(&format!("| {name} | 0.7500 | 0.5 | finished |")), "{md}");
    assert!(md.contains("| kappa0.2857_mu0.5 | 0.2857 | 0.5 | not run |"), "{md}");
    assert!(out.join("report").join("ke_t_mu.png").is_file());
    // The report is a function of the data: collected again, every file has the same bytes.
    let files = |d: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
            .collect();
        v.sort();
        v
    };
    let first = files(&out.join("report"));
    let o = dem().args(["study", "--collect"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let second = files(&out.join("report"));
    assert_eq!(first.len(), second.len());
    for ((name, a), (_, b)) in first.iter().zip(&second) {
        assert!(a == b, "report/{name} differs between two --collect of the same data");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_study_files_name_the_key() {
    let dir = scratch("bad");
    for (body, expect) in [
        ("kappa = [0.75]\nmu = [0.5]\nbogus = 1", "unknown field `bogus`"),
        ("kappa = [-1]\nmu = [0.5]", "kappa[0] = -1: allowed numbers in (0, 10]"),
        ("kappa = [\"2/x\"]\nmu = [0.5]", "'2/x' is not a number or a fraction a/b"),
        ("kappa = [0.75]\nmu = [0.5, 0.5]", "mu[1] = 0.5: allowed each value once"),
        ("kappa = [0.75]\nmu = []", "mu = []: allowed a non-empty list"),
        ("kappa = [0.75]\nmu = [0.5]\njobs = 0", "jobs = 0: allowed 1 to 1024"),
        ("kappa = [0.75]\nmu = [0.5]\n[[overrides]]\nset = [\"contact.mew=1\"]", "mew"),
    ] {
        let file = write_study(&dir, body);
        let o = dem().args(["study", "--print-config"]).arg(&file).output().unwrap();
        assert!(!o.status.success(), "{body}");
        assert!(stderr(&o).contains(expect), "{body}: {}", stderr(&o));
    }
    let o = dem().args(["study", "--preset", "nope"]).output().unwrap();
    assert!(stderr(&o).contains("allowed: paper, quick"), "{}", stderr(&o));
    let o = dem().args(["study", "--preset", "paper", "--print-config"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.matches("# point ").count(), 28, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM to a study stops the point it runs cleanly (the `dem run` child gets SIGTERM and
/// checkpoints), marks it pending, exits with 128 + 15, and `--resume` continues the point from
/// its checkpoint to the end.
#[cfg(unix)]
#[test]
fn sigterm_stops_a_study_resumably() {
    let dir = scratch("sigterm");
    let out = dir.join("study");
    let file = write_study(
        &dir,
        "kappa = [0.75]\nmu = [0.5]\njobs = 1\n\
         overrides = [{ set = [\"stages.0.steps=3000000\", \"stages.0.until_steady=false\", \"checkpoint.every_steps=0\"] }]",
    );
    let mut child = dem().args(["study"]).arg(&file).arg("--out").arg(&out).arg("--quiet").spawn().unwrap();
    let state_path = out.join("study.json");
    let point = out.join("points").join("kappa0.75_mu0.5");
    wait_for("the point to run", Duration::from_secs(60), || {
        std::fs::read_to_string(&state_path)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .is_some_and(|s| point_status(&s, "kappa0.75_mu0.5") == "running")
            && point.join("energy.csv").is_file()
    });
    std::thread::sleep(Duration::from_millis(300));
    let k = Command::new("kill").args(["-s", "TERM", &child.id().to_string()]).status().unwrap();
    assert!(k.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(128 + 15), "{status:?}");
    let state = json(&state_path);
    assert_eq!(point_status(&state, "kappa0.75_mu0.5"), "pending", "{state}");
    let summary = json(&point.join("summary.json"));
    assert_eq!(summary["status"], "stopped", "{summary}");
    assert_eq!(summary["signal"], "SIGTERM", "{summary}");
    assert!(!out.join("study.lock").exists(), "the lock is released");
    let o = dem().args(["study", "--resume"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("started kappa0.75_mu0.5 (dem run --resume)"), "{}", stderr(&o));
    let state = json(&state_path);
    assert_eq!(point_status(&state, "kappa0.75_mu0.5"), "finished", "{state}");
    assert_eq!(json(&point.join("summary.json"))["status"], "completed");
    let _ = std::fs::remove_dir_all(&dir);
}

/// kappa and mu are the grid's axes: overriding them with --set (or in the study file's `set`)
/// is refused, pointing to --kappa/--mu, before anything is written.
#[test]
fn a_grid_axis_cannot_be_set() {
    let dir = scratch("axis");
    let out = dir.join("study");
    let file = write_study(&dir, "kappa = [0.75]\nmu = [0.5]");
    let o =
        dem().args(["study"]).arg(&file).args(["--out"]).arg(&out).args(["--set", "contact.mu=-1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("--set contact.mu=-1") && e.contains("axis of the study grid") && e.contains("--mu"), "{e}");
    let file =
        write_study(&dir, "kappa = [0.75]\nmu = [0.5]\n[[overrides]]\nmu = 0.5\nset = [\"contact.kappa = 0.3\"]");
    let o = dem().args(["study"]).arg(&file).args(["--out"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("contact.kappa is an axis") && stderr(&o).contains("--kappa"), "{}", stderr(&o));
    assert!(!out.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The mean and the standard error of `n` equal consecutive blocks of `values` (the rest
/// left out), written here apart from the report's code.
fn blocked(values: &[f64], n: usize) -> (f64, f64) {
    let n = n.min(values.len() / 2);
    let size = values.len() / n;
    let means: Vec<f64> = (0..n).map(|b| values[b * size..(b + 1) * size].iter().sum::<f64>() / size as f64).collect();
    let mean = means.iter().sum::<f64>() / n as f64;
    let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, (var / n as f64).sqrt())
}

/// The value and error of `quantity` at the point `name` of the study in `dir`, from the
/// point's own files (the near-base temperature at a height the point `other` has too).
fn recomputed(dir: &Path, name: &str, other: &str, quantity: &str) -> (f64, f64) {
    let run = dir.join("points").join(name);
    let summary = json(&run.join("analysis/summary.json"));
    let val = |k: &str| (summary[k].as_f64().unwrap(), summary[&format!("{k}_err")].as_f64().unwrap());
    let csv = |path: PathBuf| -> (Vec<String>, Vec<Vec<String>>) {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap().split(',').map(str::to_string).collect();
        (header, lines.filter(|l| !l.is_empty()).map(|l| l.split(',').map(str::to_string).collect()).collect())
    };
    let column = |header: &[String], c: &str| header.iter().position(|h| h == c).unwrap();
    match quantity {
        "ke_t" | "ke_r" | "skew_vz_std" => val(quantity),
        "s_z_over_s_x" => {
            let ((x, ex), (z, ez)) = (val("s_x"), val("s_z"));
            (z / x, (z / x).abs() * ((ex / x).powi(2) + (ez / z).powi(2)).sqrt())
        }
        "t_near_base" => {
            // The lowest bin where both beds of the pair (`other`) have a temperature.
            let bins = |run: &Path| {
                let (h, rows) = csv(run.join("analysis/profiles.csv"));
                let (hi, t, e) = (column(&h, "h"), column(&h, "T"), column(&h, "T_err"));
                rows.iter()
                    .filter(|r| r[t].parse::<f64>().is_ok_and(f64::is_finite))
                    .map(|r| {
                        (r[hi].parse::<f64>().unwrap(), r[t].parse::<f64>().unwrap(), r[e].parse::<f64>().unwrap())
                    })
                    .collect::<Vec<_>>()
            };
            let (mine, theirs) = (bins(&run), bins(&dir.join("points").join(other)));
            let &(_, t, e) = mine.iter().find(|m| theirs.iter().any(|o| (o.0 - m.0).abs() < 1e-9)).unwrap();
            (t, e)
        }
        "z_cm" => {
            // The production stage: the last of the point's stages before the collision window.
            let scenario: toml::Table =
                toml::from_str(&std::fs::read_to_string(dir.join("scenarios").join(format!("{name}.toml"))).unwrap())
                    .unwrap();
            let stages = scenario["stages"].as_array().unwrap();
            let stage = stages.iter().rev().map(|s| s["name"].as_str().unwrap()).find(|&s| s != "collisions").unwrap();
            // Its rows from the steady state found by `dem analyze` on.
            let onset = summary["steady_state_step"].as_u64().unwrap_or(0);
            let (h, rows) = csv(run.join("energy.csv"));
            let (z, st, step) = (column(&h, "z_cm"), column(&h, "stage"), column(&h, "step"));
            let values: Vec<f64> = rows
                .iter()
                .filter(|r| r[st] == stage && r[step].parse::<u64>().unwrap() >= onset)
                .map(|r| r[z].parse().unwrap())
                .collect();
            blocked(&values, 10)
        }
        other => panic!("unknown quantity {other}"),
    }
}

/// `dem study --models lsd,walton-fitted` at a tiny size: each point runs under both models,
/// and every number of `model_comparison.csv` is recomputed here from the points' own outputs
/// (analysis summaries, profiles, energy rows), with its verdict (agrees within 3 combined
/// standard errors), so that the report's table cannot drift from its data.
#[test]
fn two_models_are_compared_from_their_own_outputs() {
    let dir = scratch("models");
    let out = dir.join("study");
    let mut cmd = dem();
    cmd.args(["study", "--preset", "quick", "--kappa", "3/4", "--mu", "0.3,0.5", "--models", "lsd,walton-fitted"]);
    for s in [
        "particles.count=300",
        "particles.placement=random",
        "box.lx=10",
        "box.ly=10",
        "stages.0.steps=40000",
        "stages.0.max_steps=40000",
        "stages.1.cycles=3",
    ] {
        cmd.args(["--set", s]);
    }
    let o = cmd.args(["--jobs", "2", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let state = json(&out.join("study.json"));
    let names =
        ["kappa0.75_mu0.3", "kappa0.75_mu0.5", "walton-fitted_kappa0.75_mu0.3", "walton-fitted_kappa0.75_mu0.5"];
    for name in names {
        assert_eq!(point_status(&state, name), "finished", "{name}");
    }
    let point = state["points"].as_array().unwrap().iter().find(|p| p["name"] == names[2]).unwrap();
    assert_eq!(point["model"], "walton-fitted");
    let walton_summary = json(&out.join("points").join(names[2]).join("summary.json"));
    assert_eq!(walton_summary["engine"], "event-driven");

    let table = std::fs::read_to_string(out.join("report/model_comparison.csv")).unwrap();
    let mut lines = table.lines();
    assert_eq!(
        lines.next().unwrap(),
        "reference,model,kappa,mu,quantity,reference_value,reference_err,value,value_err,difference,sigmas,percent,verdict"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 6, "{table}");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300);
    for r in &rows {
        assert_eq!((r[0], r[1], r[2]), ("lsd", "walton-fitted", "0.75"));
        let mu = r[3];
        let (soft, hard) = (format!("kappa0.75_mu{mu}"), format!("walton-fitted_kappa0.75_mu{mu}"));
        let (a, ea) = recomputed(&out, &soft, &hard, r[4]);
        let (b, eb) = recomputed(&out, &hard, &soft, r[4]);
        let number = |k: usize| r[k].parse::<f64>().unwrap();
        for (k, ours) in [(5, a), (6, ea), (7, b), (8, eb)] {
            assert!(close(number(k), ours), "{} at mu {mu}: column {k} is {}, recomputed {ours}", r[4], r[k]);
        }
        let combined = (ea * ea + eb * eb).sqrt();
        assert!(close(number(10), (b - a).abs() / combined), "{r:?}");
        assert!(close(number(11), 100.0 * (b - a) / a.abs()), "{r:?}");
        let verdict = if (b - a).abs() <= 3.0 * combined { "agrees" } else { "differs" };
        assert_eq!(r[12], verdict, "{r:?}");
    }
    let report = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(report.contains("## Models compared: walton-fitted against lsd"), "no comparison section");
    assert!(report.contains("TC collisions"), "no TC fraction");
    assert!(report.contains("Collisions by height") && report.contains("| h (d) | bed | n | non-binary | TC |"));

    // The collisions by height, recomputed from each point's collisions.csv and base height.
    let table = std::fs::read_to_string(out.join("report/compare-collisions-by-height.csv")).unwrap();
    let mut lines = table.lines();
    assert_eq!(
        lines.next().unwrap(),
        "reference,model,kappa,mu,run,h_low,h_high,n,non_binary,non_binary_err,tc,tc_err"
    );
    let reported: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let mut expected = Vec::new();
    for mu in ["0.3", "0.5"] {
        let beds = [("lsd", format!("kappa0.75_mu{mu}")), ("walton-fitted", format!("walton-fitted_kappa0.75_mu{mu}"))];
        let binned: Vec<_> = beds.iter().map(|(model, name)| (*model, by_height(&out, name))).collect();
        let keys: Vec<i64> = binned.iter().flat_map(|(_, (bins, _))| bins.keys().copied()).collect();
        assert!(!keys.is_empty(), "mu {mu}: no particle collisions with a height");
        let (lo, hi) = (*keys.iter().min().unwrap(), *keys.iter().max().unwrap());
        for k in lo..=hi {
            for (model, (bins, event_driven)) in &binned {
                let (n, non_binary, tc) = bins.get(&k).copied().unwrap_or((0, 0, 0));
                let fraction = |count: usize, applies: bool| {
                    if applies && n > 0 {
                        let p = count as f64 / n as f64;
                        (p, (p * (1.0 - p) / n as f64).sqrt())
                    } else {
                        (f64::NAN, f64::NAN)
                    }
                };
                let (nb, tcf) = (fraction(non_binary, !event_driven), fraction(tc, *event_driven));
                expected.push((mu, model.to_string(), 2.0 * k as f64, 2.0 * (k + 1) as f64, n, nb, tcf));
            }
        }
    }
    assert_eq!(reported.len(), expected.len(), "{table}");
    let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || close(a, b);
    for (r, (mu, model, lo, hi, n, nb, tc)) in reported.iter().zip(&expected) {
        assert_eq!((r[0], r[1], r[2], r[3], r[4]), ("lsd", "walton-fitted", "0.75", *mu, model.as_str()), "{r:?}");
        let number = |k: usize| r[k].parse::<f64>().unwrap();
        assert!(number(5) == *lo && number(6) == *hi, "{r:?}: bin [{lo}, {hi})");
        assert_eq!(r[7].parse::<usize>().unwrap(), *n, "{r:?}");
        for (k, ours) in [(8, nb.0), (9, nb.1), (10, tc.0), (11, tc.1)] {
            assert!(same(number(k), ours), "{r:?}: column {k}, recomputed {ours}");
        }
    }
    let total = |model: &str| expected.iter().filter(|e| e.1 == model).map(|e| e.4).sum::<usize>();
    assert!(total("lsd") > 0 && total("walton-fitted") > 0, "no collisions binned: {table}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The particle–particle collisions of the point `name` of the study in `study` by height bin:
/// `k → (n, non-binary, TC)` for bins of 2 d from the point's base height (`base.height` of the
/// run's resolved scenario), bin `k` holding `2k ≤ z − base < 2(k + 1)`; and whether the run is
/// event-driven (its collisions.csv has a `tc` column). Read here from the run's own
/// collisions.csv, apart from the report's code.
fn by_height(study: &Path, name: &str) -> (std::collections::BTreeMap<i64, (usize, usize, usize)>, bool) {
    let run = study.join("points").join(name);
    let scenario: toml::Table = std::fs::read_to_string(run.join("scenario.toml")).unwrap().parse().unwrap();
    let base = scenario["base"]["height"].as_float().unwrap();
    let path = ["collisions.csv", "analysis-collisions/collisions.csv"]
        .iter()
        .map(|f| run.join(f))
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("{name}: no collisions.csv"));
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |c: &str| header.iter().position(|h| *h == c);
    let (j, binary, z, tc) = (col("j").unwrap(), col("binary").unwrap(), col("z").unwrap(), col("tc"));
    let mut bins = std::collections::BTreeMap::new();
    for line in lines.filter(|l| !l.is_empty()) {
        let c: Vec<&str> = line.split(',').collect();
        if c[j].parse::<u64>().is_err() {
            continue;
        }
        let k = ((c[z].parse::<f64>().unwrap() - base) / 2.0).floor() as i64;
        let e: &mut (usize, usize, usize) = bins.entry(k).or_default();
        e.0 += 1;
        e.1 += (c[binary] != "true") as usize;
        e.2 += tc.is_some_and(|t| c[t] == "true") as usize;
    }
    (bins, tc.is_some())
}

/// A model that is not registered is refused before anything runs, with the allowed names and
/// the closest one; `contact.model` cannot be set per point (it is the models axis).
#[test]
fn bad_model_lists_are_refused() {
    let dir = scratch("bad-models");
    let o = dem()
        .args(["study", "--preset", "quick", "--models", "lsd,walton-fited", "--out"])
        .arg(dir.join("s"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("models[1] = \"walton-fited\"") && err.contains("did you mean \"walton-fitted\""), "{err}");
    assert!(!dir.join("s").exists(), "a refused study wrote {}", dir.join("s").display());
    let o =
        dem().args(["study", "--preset", "quick", "--models", "lsd,lsd", "--out"]).arg(dir.join("s")).output().unwrap();
    assert!(stderr(&o).contains("each model once"), "{}", stderr(&o));
    let o = dem()
        .args(["study", "--preset", "quick", "--set", "contact.model=walton", "--out"])
        .arg(dir.join("s"))
        .output()
        .unwrap();
    assert!(stderr(&o).contains("--models"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}
