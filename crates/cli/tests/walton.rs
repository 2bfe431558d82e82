//! `contact.model = "walton"` through `dem run`: a shaken bed of hard spheres run event by
//! event. Every row of its `collisions.csv` must obey the operator that made it, checked here
//! against Walton's rule written out (docs/physics.md §4): a TC collision is elastic and smooth
//! (e_n = 1, β = −1); any other has e_n equal to `contact.restitution` and
//! β = min(β₀, −1 + X) (solid spheres, X with the nominal e_n): the sliding line below
//! X = 1 + β₀, where it slid, and β₀ above, where it stuck. `energy.csv` has the soft runs'
//! columns and the base's height at its rows' times, and a touching start is refused before
//! anything is written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-walton-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const RESTITUTION: f64 = 0.9;
const BETA0: f64 = 0.35;
const MU: f64 = 0.4;

fn scenario(dir: &Path, placement: &str) -> PathBuf {
    let path = dir.join("walton.toml");
    let text = format!(
        "name = \"walton-test\"\n[particles]\ncount = 200\nplacement = \"{placement}\"\n[box]\nlx = 8.0\nly = 8.0\n\
         [contact]\nmodel = \"walton\"\nrestitution = {RESTITUTION}\nmu = {MU}\nkappa = 0.75\n\
         [contact.parameters]\ntc = 3.1e-4\nbeta0 = {BETA0}\n[lid]\nheight = 80.0\n\
         [[stages]]\nname = \"shake\"\ndt_over_tc = 10\ncycles = 30\n[output]\nenergy_every = 4000\n\
         [analysis]\ncollisions = true\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_walton_bed_runs_event_driven_and_its_collisions_obey_the_operator() {
    let dir = scratch("bed");
    let out = dir.join("run");
    let o = dem().args(["run", "--quiet"]).arg(scenario(&dir, "random")).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    let mut lines = energy.lines();
    assert_eq!(
        lines.next(),
        Some("step,time,base_z,ke_trans,ke_rot,ke_trans_fluct,ke_rot_fluct,contacts,z_cm,wall_contacts,stage")
    );
    // Rows at the soft run's energy_every × dt, the last at the end of the 30 cycles.
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let last_time: f64 = rows.last().unwrap()[1].parse().unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["engine"], "event-driven");
    assert_eq!(summary["status"], "completed");
    let simulated: f64 = summary["simulated_time"].as_f64().unwrap();
    assert!((last_time - simulated).abs() < 1e-12 * simulated, "last row at {last_time}, run to {simulated}");
    // The base's sinusoid at the rows' times: base_z = A sin(2π f t), f as the run resolved it.
    let resolved: toml::Table = std::fs::read_to_string(out.join("scenario.toml")).unwrap().parse().unwrap();
    let f = resolved["base"]["frequency"].as_float().unwrap();
    for r in &rows {
        let (t, z): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
        assert!((z - 0.3 * (std::f64::consts::TAU * f * t).sin()).abs() < 1e-9, "base_z {z} at {t}");
    }
    // `step` is the soft run's step at the row's time (the dumps' numbering): t / dt, every
    // energy_every = 4000 steps, so that `dem analyze` can relate rows and frames.
    let dt = summary["stages"][0]["dt"].as_f64().unwrap();
    for (k, r) in rows.iter().enumerate() {
        let (step, t): (u64, f64) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        assert_eq!(step as f64, (t / dt).round(), "row {k}: step {step} at time {t}");
        if k > 0 && k + 1 < rows.len() {
            assert_eq!(step, 4000 * k as u64, "row {k}");
        }
    }

    let text = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,tc,z"));
    let (mut sliding, mut sticking, mut tc, mut base) = (0, 0, 0, 0);
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        let number = |k: usize| c[k].parse::<f64>().unwrap();
        let (v_s, beta, x, e_n) = (number(5), number(7), number(10), number(11));
        base += (c[2] == "base") as usize;
        match c[12] {
            "tc" => {
                tc += 1;
                assert_eq!(c[13], "true");
                assert!((e_n - 1.0).abs() < 1e-9, "{line}");
                assert!(v_s == 0.0 || (beta + 1.0).abs() < 1e-9, "{line}");
            }
            regime => {
                assert!((e_n - RESTITUTION).abs() < 1e-9, "{line}");
                if v_s == 0.0 {
                    continue;
                }
                // Walton: β = min(β₀, −1 + X) for solid spheres.
                let expected = BETA0.min(-1.0 + x);
                assert!((beta - expected).abs() < 1e-9, "{line}: beta {beta}, Walton's {expected}");
                if regime == "sticking" {
                    sticking += 1;
                    assert!(-1.0 + x >= BETA0 - 1e-9, "{line}");
                } else {
                    assert_eq!(regime, "sliding");
                    sliding += 1;
                }
            }
        }
    }
    assert!(
        sliding > 100 && sticking > 100 && base > 100,
        "sliding {sliding}, sticking {sticking}, base {base}, tc {tc}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_touching_start_is_refused_before_anything_is_written() {
    let dir = scratch("touching");
    let out = dir.join("run");
    // The lattice of 200 spheres on 8 × 8 puts neighbours exactly one diameter apart.
    let o = dem().args(["run", "--quiet"]).arg(scenario(&dir, "lattice")).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("touch at the start"), "{}", stderr(&o));
    assert!(!out.join("energy.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The same file twice gives the same energy.csv and collisions.csv, byte for byte.
#[test]
fn a_walton_run_is_deterministic() {
    let dir = scratch("determinism");
    let file = scenario(&dir, "random");
    let mut outputs = Vec::new();
    for k in 0..2 {
        let out = dir.join(format!("run-{k}"));
        let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&out).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        outputs.push(["energy.csv", "collisions.csv"].map(|f| std::fs::read(out.join(f)).unwrap()));
    }
    assert!(outputs[0] == outputs[1], "two runs of one file differ");
    assert!(outputs[0][1].len() > 10_000, "collisions.csv has only {} bytes", outputs[0][1].len());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Event-driven energy rows are numbered by the soft run's steps: an `output.energy_every_time`
/// under one time step is refused before anything is written, naming the key and the stage.
#[test]
fn an_energy_interval_under_one_step_is_refused() {
    let dir = scratch("interval");
    let out = dir.join("run");
    let o = dem()
        .args(["run", "--quiet"])
        .arg(scenario(&dir, "random"))
        .args(["--set", "output.energy_every_time=1e-7", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("output.energy_every_time = 0.0000001") || err.contains("output.energy_every_time = 1e-7"),
        "{err}"
    );
    assert!(err.contains("stage 'shake'"), "{err}");
    assert!(!out.exists(), "a refused run wrote {}", out.display());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `z` column of the event-driven `collisions.csv` is the contact point's height: spheres
/// dropped onto a fixed base at height 0.75 (no vibration) touch it at z = 0.75 to 1e-9, and
/// the lid at 12 at z = 12; two touching unit spheres at the point where they touch, on the
/// segment between their centres, which lie from 1.25 (on the base) to 11.5 (under the lid).
#[test]
fn event_driven_contact_heights_are_on_the_walls() {
    let dir = scratch("heights");
    let path = dir.join("drop.toml");
    let text = format!(
        "name = \"walton-heights\"\nseed = 3\n[particles]\ncount = 60\nplacement = \"random\"\n[box]\nlx = 6.0\nly = 6.0\n\
         [base]\nheight = 0.75\nmotion = {{ kind = \"fixed\" }}\n\
         [contact]\nmodel = \"walton\"\nrestitution = {RESTITUTION}\nmu = {MU}\nkappa = 0.75\n\
         [contact.parameters]\ntc = 3.1e-4\nbeta0 = {BETA0}\n[lid]\nheight = 12.0\n\
         [[stages]]\nname = \"drop\"\ndt_over_tc = 10\nsteps = 40000\n[analysis]\ncollisions = true\n"
    );
    std::fs::write(&path, text).unwrap();
    let out = dir.join("run");
    let o = dem().args(["run", "--quiet"]).arg(&path).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (j, z) = (header.iter().position(|h| *h == "j").unwrap(), header.iter().position(|h| *h == "z").unwrap());
    let (mut base, mut lid, mut pairs) = (0, 0, 0);
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        let height: f64 = c[z].parse().unwrap();
        match c[j] {
            "base" => {
                base += 1;
                assert!((height - 0.75).abs() < 1e-9, "{line}: a base contact at z = {height}");
            }
            "lid" => {
                lid += 1;
                assert!((height - 12.0).abs() < 1e-9, "{line}: a lid contact at z = {height}");
            }
            _ => {
                pairs += 1;
                assert!(height > 1.25 - 1e-9 && height < 11.5 + 1e-9, "{line}: a pair contact at z = {height}");
            }
        }
    }
    println!("{base} base, {lid} lid, {pairs} pair collisions");
    assert!(base >= 10 && pairs > 50, "base {base}, lid {lid}, pairs {pairs}");
    std::fs::remove_dir_all(&dir).unwrap();
}
