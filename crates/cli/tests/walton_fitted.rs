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
    assert_eq!(lines.next(), Some("time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,tc"));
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
