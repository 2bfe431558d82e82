//! `contact.model = "walton-fitted"` through `dem run`: a shaken bed of hard spheres whose
//! collision rule is fitted to the soft `lsd` contact of the same `[contact]`. Checked here
//! without the code's own interpolation:
//! * the TC time is the linear spring–dashpot's contact time of a pair,
//!   `t_c = √(m* (π² + ln² e)/k_n)` with `m* = m/2` (docs/physics.md §1), computed here;
//! * the tables in `fitted-operator.json` restitute the nominal `e_n` (a linear contact's
//!   restitution does not depend on the speed) and span `X` from 1e-2 to 1e2;
//! * every row of `collisions.csv` obeys the tables it was made with: `e_n` the table's, `β` on
//!   the sliding line `1 + β = X (1 + e_n)/(1 + ê)` below the table, the table's last value
//!   above it, and between the two nodes that bracket its `X` within their values (a monotone
//!   cubic stays within them: Fritsch and Carlson 1980); TC rows elastic and smooth;
//! * a second run into the same directory reads the tables back (`fit_reused`) and gives the
//!   same collisions byte for byte; another parameter set fits again.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-walton-fitted-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const RESTITUTION: f64 = 0.9;
const MU: f64 = 0.4;
const KN: f64 = 1e8;

fn scenario(dir: &Path) -> PathBuf {
    let path = dir.join("fitted.toml");
    let text = format!(
        "name = \"walton-fitted-test\"\n[particles]\ncount = 200\nplacement = \"random\"\n[box]\nlx = 8.0\nly = 8.0\n\
         [contact]\nmodel = \"walton-fitted\"\nkn = {KN:e}\nrestitution = {RESTITUTION}\nmu = {MU}\nkappa = 0.75\n\
         [lid]\nheight = 80.0\n[[stages]]\nname = \"shake\"\ndt_over_tc = 10\ncycles = 30\n[output]\nenergy_every = 4000\n\
         [analysis]\ncollisions = true\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// One table set of `fitted-operator.json`: its constant restitution, X nodes and β values.
struct Table {
    restitution: f64,
    x: Vec<f64>,
    beta: Vec<f64>,
}

fn table(v: &serde_json::Value) -> Table {
    let restitution =
        v["restitution"]["constant"].as_f64().expect("a linear contact restitutes the same at every speed");
    Table { restitution, x: numbers(&v["x"]), beta: numbers(&v["beta"]) }
}

#[test]
fn a_fitted_bed_runs_event_driven_and_its_collisions_obey_the_tables() {
    let dir = scratch("bed");
    let out = dir.join("run");
    let file = scenario(&dir);
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["engine"], "event-driven");
    assert_eq!(summary["fit_model"], "lsd");
    assert_eq!(summary["fit_reused"], false);
    // The TC time: the pair contact time of the linear spring–dashpot, m* = m/2 (unit mass).
    let ln_e = RESTITUTION.ln();
    let t_c = (0.5 * (std::f64::consts::PI.powi(2) + ln_e * ln_e) / KN).sqrt();
    let tc = summary["contact_time"].as_f64().unwrap();
    assert!((tc - t_c).abs() < 1e-12 * t_c, "TC time {tc}, the pair contact time {t_c}");

    let fitted = json(&out.join("fitted-operator.json"));
    let (pair, wall) = (table(&fitted["pair"]), table(&fitted["wall"]));
    for t in [&pair, &wall] {
        assert!((t.restitution - RESTITUTION).abs() < 1e-3, "fitted e_n {}", t.restitution);
        assert_eq!(t.x.len(), 41);
        assert!((t.x[0] - 1e-2).abs() < 1e-15 && (t.x[40] - 1e2).abs() < 1e-12, "X from {} to {}", t.x[0], t.x[40]);
        assert!(t.beta.iter().all(|b| (-1.0..=1.0).contains(b)));
    }

    let text = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,tc,z"));
    let (mut on_line, mut in_table, mut above, mut tc_rows, mut base) = (0, 0, 0, 0, 0);
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        let number = |k: usize| c[k].parse::<f64>().unwrap();
        let (v_s, beta, x, e_n) = (number(5), number(7), number(10), number(11));
        if c[12] == "tc" {
            tc_rows += 1;
            assert!((e_n - 1.0).abs() < 1e-9 && (v_s == 0.0 || (beta + 1.0).abs() < 1e-9), "{line}");
            continue;
        }
        let t = if c[2] == "base" { &wall } else { &pair };
        base += (c[2] == "base") as usize;
        assert!((e_n - t.restitution).abs() < 1e-9, "{line}: e_n {e_n}, the table's {}", t.restitution);
        if v_s == 0.0 {
            continue;
        }
        if x < t.x[0] {
            on_line += 1;
            let line_beta = -1.0 + x * (1.0 + t.restitution) / (1.0 + RESTITUTION);
            assert!((beta - line_beta).abs() < 1e-9, "{line}: beta {beta}, the sliding line's {line_beta}");
            assert_eq!(c[12], "sliding", "{line}");
        } else if x > t.x[40] {
            above += 1;
            assert!((beta - t.beta[40]).abs() < 1e-9, "{line}: beta {beta} above the table, its last {}", t.beta[40]);
        } else {
            in_table += 1;
            let k = t.x.iter().rposition(|&node| node <= x).unwrap().min(39);
            let (lo, hi) = (t.beta[k].min(t.beta[k + 1]), t.beta[k].max(t.beta[k + 1]));
            assert!(beta >= lo - 1e-9 && beta <= hi + 1e-9, "{line}: beta {beta} outside [{lo}, {hi}] at X = {x}");
        }
    }
    // (A bed's collisions seldom slip 350 μ times faster than they approach: X < 1e-2 is rare,
    // and the sliding line below the table is tested on the operator itself.)
    assert!(
        in_table > 1000 && base > 100,
        "line {on_line}, table {in_table}, above {above}, base {base}, tc {tc_rows}"
    );

    // Again into the same directory: the tables are read back, the run is the same.
    let first = std::fs::read(out.join("collisions.csv")).unwrap();
    let o = dem().args(["run", "--quiet", "--overwrite"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json(&out.join("summary.json"))["fit_reused"], true);
    assert!(std::fs::read(out.join("collisions.csv")).unwrap() == first, "the rerun's collisions differ");
    // Another κ is another parameter set: fitted again.
    let o = dem()
        .args(["run", "--quiet", "--overwrite", "--set", "contact.kappa=0.5"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json(&out.join("summary.json"))["fit_reused"], false);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Mean and standard error of column `column` over the rows of stage `stage`, from 30 block
/// means (the blocks, 10 cycles each here, are far longer than the bed's correlation time).
fn block_mean(energy: &str, column: &str, stage: &str) -> (f64, f64) {
    let mut lines = energy.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (k, s) =
        (header.iter().position(|h| *h == column).unwrap(), header.iter().position(|h| *h == "stage").unwrap());
    let values: Vec<f64> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[s] == stage)
        .map(|c| c[k].parse().unwrap())
        .collect();
    let blocks = 30;
    let per = values.len() / blocks;
    assert!(per >= 5, "{} rows for {blocks} blocks", values.len());
    let means: Vec<f64> = values.chunks_exact(per).take(blocks).map(|b| b.iter().sum::<f64>() / per as f64).collect();
    let mean = means.iter().sum::<f64>() / blocks as f64;
    let variance = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    (mean, (variance / blocks as f64).sqrt())
}

/// The cross-check of both engines (issue 18): the same fitted Walton bed run event-driven and
/// time-driven (the operator as `ImpulseLaw` at t_c/10 of the fitted soft law) has the same
/// z_cm, KE_T and KE_R within 3 combined standard errors over 300 cycles.
#[test]
fn the_fitted_bed_time_driven_and_event_driven_agree() {
    let dir = scratch("cross-check");
    let file = dir.join("cross.toml");
    let text = std::fs::read_to_string(scenario(&dir)).unwrap().replace(
        "[[stages]]\nname = \"shake\"\ndt_over_tc = 10\ncycles = 30\n",
        "[[stages]]\nname = \"settle\"\ndt_over_tc = 10\ncycles = 20\n[[stages]]\nname = \"shake\"\ndt_over_tc = 10\ncycles = 300\n",
    );
    assert!(text.contains("cycles = 300"));
    std::fs::write(&file, text.replace("collisions = true", "collisions = false")).unwrap();
    let mut energy = Vec::new();
    for engine in ["event-driven", "time-driven"] {
        let out = dir.join(engine);
        let o = dem()
            .args(["run", "--quiet", "--set", &format!("contact.engine=\"{engine}\"")])
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{engine}: {}", stderr(&o));
        let summary = json(&out.join("summary.json"));
        assert_eq!(summary["engine"].as_str().unwrap_or("time-driven"), engine);
        energy.push(std::fs::read_to_string(out.join("energy.csv")).unwrap());
    }
    // Time-driven, the step is t_c/10 of the soft law: the lsd pair's contact time.
    let ln_e = RESTITUTION.ln();
    let t_c = (0.5 * (std::f64::consts::PI.powi(2) + ln_e * ln_e) / KN).sqrt();
    let dt = json(&dir.join("time-driven/summary.json"))["stages"][1]["dt"].as_f64().unwrap();
    assert!((dt - t_c / 10.0).abs() < 1e-12 * dt, "dt {dt}, t_c/10 {}", t_c / 10.0);
    for column in ["z_cm", "ke_trans", "ke_rot"] {
        let (a, sa) = block_mean(&energy[0], column, "shake");
        let (b, sb) = block_mean(&energy[1], column, "shake");
        let z = (a - b) / sa.hypot(sb);
        assert!(z.abs() < 3.0, "{column}: event-driven {a} ± {sa}, time-driven {b} ± {sb} ({z:.2} standard errors)");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Time-driven, the fitted bed checkpoints like any soft run: stopped after 100 000 steps and
/// resumed (its tables read back from `fitted-operator.json`), it ends with the same
/// `energy.csv` as the run never stopped.
#[test]
fn a_time_driven_fitted_run_stopped_and_resumed_equals_the_whole_run() {
    let dir = scratch("resume");
    let file = scenario(&dir);
    let engine = "contact.engine=\"time-driven\"";
    let whole = dir.join("whole");
    let o = dem().args(["run", "--quiet", "--set", engine]).arg(&file).arg("--out").arg(&whole).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let parts = dir.join("parts");
    let o = dem()
        .args(["run", "--quiet", "--set", engine, "--stop-after", "100000"])
        .arg(&file)
        .arg("--out")
        .arg(&parts)
        .output()
        .unwrap();
    assert!(parts.join("fitted-operator.json").exists(), "{}", stderr(&o));
    let o = dem().args(["run", "--quiet", "--resume"]).arg(&parts).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["energy.csv", "collisions.csv", "fitted-operator.json"] {
        assert!(std::fs::read(whole.join(f)).unwrap() == std::fs::read(parts.join(f)).unwrap(), "{f} differs");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Event-driven dumps at the soft run's dump steps: copies advanced to those instants, so the
/// run's collisions are the same with and without them; each frame agrees with the energy row
/// of the same instant (z_cm, and KE_T in m u_b² per particle, u_b = 2π A f, recomputed here
/// from the frame), and its positions lie in the periodic box. `dem analyze` reads them.
#[test]
fn event_driven_dumps_are_copies_at_the_soft_runs_steps() {
    let dir = scratch("dumps");
    let file = scenario(&dir);
    let plain = dir.join("plain");
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&plain).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let dumped = dir.join("dumped");
    let o = dem()
        .args(["run", "--quiet", "--set", "output.dump_every=20000"])
        .arg(&file)
        .arg("--out")
        .arg(&dumped)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(plain.join("collisions.csv")).unwrap() == std::fs::read(dumped.join("collisions.csv")).unwrap()
    );
    assert!(std::fs::read(plain.join("energy.csv")).unwrap() == std::fs::read(dumped.join("energy.csv")).unwrap());

    let resolved: toml::Table = std::fs::read_to_string(dumped.join("scenario.toml")).unwrap().parse().unwrap();
    let u_b = std::f64::consts::TAU * 0.3 * resolved["base"]["frequency"].as_float().unwrap();
    let energy = std::fs::read_to_string(dumped.join("energy.csv")).unwrap();
    let frame = std::fs::read_to_string(dumped.join("dumps/dump.0000020000.lammpstrj")).unwrap();
    // Event-driven, `step` counts events: the row is found by its time, the soft run's step
    // 20000 × its dt.
    let dt = json(&dumped.join("summary.json"))["stages"][0]["dt"].as_f64().unwrap();
    let t = 20000.0 * dt;
    let row: Vec<&str> = energy
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| (r[1].parse::<f64>().unwrap() - t).abs() < 1e-12 * t)
        .expect("an energy row at step 20000");
    let atoms: Vec<Vec<f64>> = frame
        .lines()
        .skip_while(|l| !l.starts_with("ITEM: ATOMS"))
        .skip(1)
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(atoms.len(), 200);
    let n = atoms.len() as f64;
    let z_cm = atoms.iter().map(|a| a[4]).sum::<f64>() / n;
    let ke = atoms.iter().map(|a| 0.5 * (a[5] * a[5] + a[6] * a[6] + a[7] * a[7])).sum::<f64>() / n / (u_b * u_b);
    let (row_z, row_ke): (f64, f64) = (row[8].parse().unwrap(), row[3].parse().unwrap());
    assert!((z_cm - row_z).abs() < 1e-9 * row_z, "z_cm {z_cm} from the frame, {row_z} in energy.csv");
    assert!((ke - row_ke).abs() < 1e-9 * row_ke, "KE_T {ke} from the frame, {row_ke} in energy.csv");
    assert!(
        atoms.iter().all(|a| (0.0..8.0).contains(&a[2]) && (0.0..8.0).contains(&a[3])),
        "a position outside the box"
    );
    let o = dem().arg("analyze").arg(&dumped).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Event-driven in-situ samples at the soft run's sample steps: taken at the same instants as
/// the dumps of the same steps, their S_z = var(v_z/u_b) over every particle of every sample
/// equals the one recomputed here from those dumps; profiles.csv and distributions.csv are
/// written, and the collisions are the same as without samples.
#[test]
fn event_driven_in_situ_samples_equal_the_dumps_of_the_same_instants() {
    let dir = scratch("insitu");
    let file = scenario(&dir);
    let out = dir.join("run");
    let o = dem()
        .args(["run", "--quiet", "--set", "output.dump_every=20000", "--set", "analysis.sample_every=20000"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = json(&out.join("summary.json"));
    let steps: u64 = summary["stages"][0]["steps"].as_u64().unwrap();
    assert_eq!(summary["insitu"]["samples"].as_u64().unwrap(), steps / 20000);
    let resolved: toml::Table = std::fs::read_to_string(out.join("scenario.toml")).unwrap().parse().unwrap();
    let u_b = std::f64::consts::TAU * 0.3 * resolved["base"]["frequency"].as_float().unwrap();
    let mut v_z = Vec::new();
    for k in 1..=steps / 20000 {
        let frame = std::fs::read_to_string(out.join(format!("dumps/dump.{:010}.lammpstrj", k * 20000))).unwrap();
        v_z.extend(
            frame
                .lines()
                .skip_while(|l| !l.starts_with("ITEM: ATOMS"))
                .skip(1)
                .map(|l| l.split_whitespace().nth(7).unwrap().parse::<f64>().unwrap() / u_b),
        );
    }
    let n = v_z.len() as f64;
    let mean = v_z.iter().sum::<f64>() / n;
    let variance = v_z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let s_z = summary["insitu"]["s"][2].as_f64().unwrap();
    assert!((s_z - variance).abs() < 1e-9 * variance, "S_z {s_z} in situ, {variance} from the dumps");
    for f in ["profiles.csv", "distributions.csv"] {
        assert!(std::fs::read_to_string(out.join(f)).unwrap().lines().count() > 5, "{f}");
    }
    let plain = dir.join("plain");
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&plain).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(plain.join("collisions.csv")).unwrap() == std::fs::read(out.join("collisions.csv")).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `output.energy_every_time = T`: event-driven, energy rows at exactly k·T (and at the stage's
/// end), the collisions the same as with rows at the soft run's steps; time-driven, a row every
/// round(T/Δt) steps.
#[test]
fn energy_rows_at_fixed_times() {
    let dir = scratch("energy-time");
    let file = scenario(&dir);
    let interval = 0.1;
    let event = dir.join("event");
    let o = dem()
        .args(["run", "--quiet", "--set", &format!("output.energy_every_time={interval}")])
        .arg(&file)
        .arg("--out")
        .arg(&event)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(event.join("energy.csv")).unwrap();
    let times: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse().unwrap()).collect();
    let end = json(&event.join("summary.json"))["simulated_time"].as_f64().unwrap();
    let expected: Vec<f64> =
        std::iter::once(0.0).chain((1..).map(|k| k as f64 * interval).take_while(|&t| t < end)).chain([end]).collect();
    assert_eq!(times.len(), expected.len(), "{times:?}");
    for (t, e) in times.iter().zip(&expected) {
        assert!((t - e).abs() <= 1e-12 * e.max(1.0), "row at {t}, expected {e}");
    }
    let plain = dir.join("plain");
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&plain).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(plain.join("collisions.csv")).unwrap() == std::fs::read(event.join("collisions.csv")).unwrap()
    );

    let soft = dir.join("soft");
    let o = dem()
        .args(["run", "--quiet", "--set", &format!("output.energy_every_time={interval}")])
        .args(["--set", "contact.engine=\"time-driven\"", "--set", "stages.0.cycles=3"])
        .arg(&file)
        .arg("--out")
        .arg(&soft)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let dt = json(&soft.join("summary.json"))["stages"][0]["dt"].as_f64().unwrap();
    let every = (interval / dt).round() as u64;
    let text = std::fs::read_to_string(soft.join("energy.csv")).unwrap();
    let steps: Vec<u64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert!(steps.len() > 5 && steps.iter().all(|s| s % every == 0), "every {every}: {steps:?}");
    let o = dem()
        .args(["run", "--quiet", "--set", "output.energy_every_time=-1"])
        .arg(&file)
        .arg("--out")
        .arg(dir.join("bad"))
        .output()
        .unwrap();
    assert!(stderr(&o).contains("output.energy_every_time = -1 is out of range"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Event-driven, a fitted run stopped after some events and resumed ends with the bytes of the
/// run never stopped, and its summary keeps the start's `fit_reused` (false: fitted then), not
/// the resumed session's (which read the tables back).
#[test]
fn an_event_driven_fitted_run_resumes_to_the_same_bytes() {
    let dir = scratch("event-resume");
    let file = scenario(&dir);
    let reference = dir.join("reference");
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&reference).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let events = json(&reference.join("summary.json"))["steps"].as_u64().unwrap();
    let out = dir.join("stopped");
    let stop = (events / 3).to_string();
    let o = dem()
        .args(["run", "--quiet"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--stop-after", &stop])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json(&out.join("summary.json"))["status"], "stopped");
    let o = dem().args(["run", "--quiet", "--resume"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["energy.csv", "collisions.csv", "fitted-operator.json"] {
        assert!(std::fs::read(reference.join(f)).unwrap() == std::fs::read(out.join(f)).unwrap(), "{f} differs");
    }
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps"].as_u64(), Some(events));
    assert_eq!(summary["fit_reused"], false);
    std::fs::remove_dir_all(&dir).unwrap();
}
