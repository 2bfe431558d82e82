//! End-to-end tests of the `dem` binary: a shortened default run, bad inputs, a blow-up.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn parse_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (header, rows)
}

/// A shortened copy of the default scenario runs to completion and every output parses.
#[test]
fn shortened_default_run_outputs_parse() {
    let out = scratch("default");
    let o = dem()
        .args(["run", "--quiet", "--set", "stages.0.cycles=2", "--set", "output.dump_every=10000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let (header, rows) = parse_csv(&out.join("energy.csv"));
    for column in ["step", "time", "base_z", "ke_trans", "ke_rot", "ke_trans_fluct", "ke_rot_fluct", "contacts", "z_cm"]
    {
        assert!(header.iter().any(|h| h == column), "energy.csv lacks {column}: {header:?}");
    }
    // Two cycles at t_c/10: 2 × 19937 steps, a row every 1000 plus the initial one.
    assert!(rows.len() >= 40, "{} rows", rows.len());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let mut last_step = -1.0;
    for r in &rows {
        assert_eq!(r.len(), header.len());
        let step: f64 = r[col("step")].parse().unwrap();
        assert!(step > last_step);
        last_step = step;
        for name in ["time", "base_z", "ke_trans", "ke_rot", "z_cm"] {
            let v: f64 = r[col(name)].parse().unwrap();
            assert!(v.is_finite());
        }
        // The base follows A sin(2π f t), A = 0.3.
        let t: f64 = r[col("time")].parse().unwrap();
        let zb: f64 = r[col("base_z")].parse().unwrap();
        let f = 100.0 * (0.005f64 / 9.81).sqrt();
        assert!((zb - 0.3 * (std::f64::consts::TAU * f * t).sin()).abs() < 1e-9);
    }

    // Snapshots: LAMMPS text dump with the documented columns, every particle once.
    let dumps: Vec<_> = std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    assert!(dumps.len() >= 4, "{dumps:?}");
    let text = std::fs::read_to_string(&dumps[0]).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "ITEM: TIMESTEP");
    assert_eq!(lines[2], "ITEM: NUMBER OF ATOMS");
    let n: usize = lines[3].parse().unwrap();
    assert_eq!(n, 1600);
    assert_eq!(lines[8], "ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz");
    let mut ids: Vec<u64> = lines[9..].iter().map(|l| l.split(' ').next().unwrap().parse().unwrap()).collect();
    ids.dedup();
    assert_eq!(ids.len(), n);
    for l in &lines[9..] {
        let v: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 11);
        assert!(v[4] > -0.3 && v[4] < 1000.0, "z = {}", v[4]);
    }

    // The resolved scenario parses back and runs the same configuration.
    let printed = dem()
        .args(["run", "--print-config", "--set", "stages.0.cycles=2", "--set", "output.dump_every=10000"])
        .output()
        .unwrap();
    let written = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert_eq!(String::from_utf8(printed.stdout).unwrap(), written);
    let again = dem().arg("run").arg(out.join("scenario.toml")).arg("--print-config").output().unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(String::from_utf8(again.stdout).unwrap(), written);

    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"completed\""), "{summary}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// Every file in tests/bad is refused before the run with the message its first line names,
/// and nothing is written.
#[test]
fn bad_scenarios_are_refused_with_their_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 40, "{} bad scenarios", files.len());
    let mut failures = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let expected = text.lines().next().unwrap().strip_prefix("# error: ").expect("first line: # error: ...").trim();
        let out = scratch("bad");
        let o = dem().arg("run").arg(file).arg("--quiet").arg("--out").arg(out.join("x")).output().unwrap();
        let msg = stderr(&o);
        if o.status.success()
            || !msg.contains(expected)
            || !msg.contains(&file.display().to_string())
            || msg.contains("panicked")
        {
            failures.push(format!(
                "{}: expected '{expected}', got status {:?}: {msg}",
                file.display(),
                o.status.code()
            ));
        }
        assert!(!out.join("x").exists(), "{}: an output directory was created", file.display());
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn bad_overrides_and_flags() {
    let cases: &[(&[&str], &str)] = &[
        (&["run", "--set", "contact.mu=-1"], "contact.mu = -1 is out of range: allowed >= 0"),
        (&["run", "--set", "stages.3.steps=1"], "index 3 is out of range"),
        (&["run", "--set", "nonsense"], "expected section.key=value"),
        (&["run", "--set", "contact.mu.x=1"], "'contact.mu' is a value, not a section"),
        (&["run", "--preset", "nope"], "unknown preset 'nope': available presets are default, paper"),
        (&["run", "--threads", "3"], "--threads = 3 is out of range: allowed 1 or 2"),
        (&["run", "/nonexistent/scenario.toml"], "cannot read scenario file /nonexistent/scenario.toml"),
    ];
    for (args, expected) in cases {
        let o = dem().args(*args).arg("--print-config").output().unwrap();
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
    }
}

/// A run that blows up (a wall far too soft for the impact speed) stops with a clear message
/// and keeps what it wrote.
#[test]
fn blow_up_stops_cleanly_and_keeps_outputs() {
    let out = scratch("blowup");
    let o = dem()
        .args(["run", "--quiet", "--set", "base.kn=2000", "--set", "output.energy_every=100", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = stderr(&o);
    assert!(msg.contains("overlap") && msg.contains("wall 'base'"), "{msg}");
    let (header, rows) = parse_csv(&out.join("energy.csv"));
    assert!(rows.len() > 1);
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"failed\"") && summary.contains("overlap"), "{summary}");
    assert!(std::fs::read_dir(out.join("dumps")).unwrap().count() == 1);
    std::fs::remove_dir_all(&out).unwrap();
}

/// `dem bench --json` prints the contract keys with sane values.
#[test]
fn bench_json_has_its_keys() {
    let o = dem().args(["bench", "--n", "1600", "--spinup", "200", "--steps", "300", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in ["particle_steps_per_s", "n", "steps", "threads", "wall_s", "neighbour_rebuilds", "mean_contacts"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["n"], 1600);
    assert_eq!(v["steps"], 300);
    assert_eq!(v["threads"], 1);
    assert!((v["box_side"].as_f64().unwrap() - 20.0).abs() < 1e-12);
    let rate = v["particle_steps_per_s"].as_f64().unwrap();
    let wall = v["wall_s"].as_f64().unwrap();
    assert!(rate > 0.0 && (rate * wall / (1600.0 * 300.0) - 1.0).abs() < 1e-9, "{v}");
    let o = dem().args(["bench", "--threads", "3"]).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("--threads = 3"), "{}", stderr(&o));
}

/// `dem bench --compare-threads R` reports R interleaved rounds, their ratios, the median and
/// the ratio of the fastest rounds.
#[test]
fn bench_compares_thread_counts_in_rounds() {
    let args = ["bench", "--n", "1600", "--spinup", "200", "--steps", "200", "--compare-threads", "3", "--json"];
    let o = dem().args(args).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = &v["thread_comparison"];
    assert_eq!(c["rounds"], 3, "{v}");
    assert_eq!(c["steps"], 200);
    let column = |key: &str| -> Vec<f64> { c[key].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    let (one, two, ratios) = (column("one_thread"), column("two_threads"), column("ratios"));
    assert!(one.len() == 3 && two.len() == 3 && ratios.len() == 3, "{c}");
    for k in 0..3 {
        assert!(one[k] > 0.0 && two[k] > 0.0 && (ratios[k] - two[k] / one[k]).abs() < 1e-12 * ratios[k], "{c}");
    }
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(c["median_ratio"].as_f64().unwrap(), sorted[1]);
    let fastest = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let best = c["best_ratio"].as_f64().unwrap();
    assert!((best - fastest(&two) / fastest(&one)).abs() < 1e-12 * best, "{c}");
    // Without the flag the key is absent.
    let o = dem().args(["bench", "--n", "400", "--spinup", "10", "--steps", "20", "--json"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v.get("thread_comparison").is_none(), "{v}");
}
