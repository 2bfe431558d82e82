//! `dem collide`: the JSON contract, the history and sweep CSVs, every model, bad options.

mod support;

use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = dem().arg("collide").args(args).arg("--json").output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The keys the issue names, and their meaning checked against independent values.
#[test]
fn json_keys_and_meaning() {
    let v = json(&["--target", "wall", "--kappa", "0.2857142857142857", "--psi1", "4", "--en", "1"]);
    for key in [
        "beta",
        "psi1",
        "psi2",
        "x",
        "regime",
        "v_n",
        "v_s",
        "v_s_post",
        "v_t_post",
        "spin_post",
        "e_n_measured",
        "contact_time",
    ] {
        assert!(v.get(key).is_some(), "{key} missing: {v}");
    }
    // κ = 2/7, e = 1, ψ₁ = 4: gross sliding, β = −1 + 2/ψ₁ (docs/physics.md §5.2).
    assert!((num(&v, "beta") + 0.5).abs() < 2e-3, "{v}");
    assert_eq!(v["regime"], "gross-sliding");
    assert!((num(&v, "psi1") - 4.0).abs() < 1e-9);
    assert!((num(&v, "psi2") + num(&v, "beta") * 4.0).abs() < 1e-9);
    // v_s = ψ₁ μ v_n/κ with the default v_n = 0.01, μ = 0.5.
    assert!((num(&v, "v_s") - 4.0 * 0.5 * 0.01 * 3.5).abs() < 1e-12);
    assert!((num(&v, "v_n") - 0.01).abs() < 1e-12);
    assert!((num(&v, "v_s_post") + num(&v, "beta") * num(&v, "v_s")).abs() < 1e-12);
    // No initial spin and a wall: slip after = v_t + spin, so |v_t| and |Rω| bracket |v_s_post|.
    let (vt, spin) = (num(&v, "v_t_post"), num(&v, "spin_post"));
    assert!((vt - spin).abs() <= num(&v, "v_s_post").abs() + 1e-12);
    // Sphere–wall contact time at k_n = 1e8, m* = 1, e = 1: π/√k_n.
    assert!((num(&v, "contact_time") / (std::f64::consts::PI / 1e4) - 1.0).abs() < 5e-3);
    assert!((num(&v, "e_n_measured") - 1.0).abs() < 2e-3);
}

#[test]
fn impact_forms_agree() {
    // X = 3.5 μ (1+e) v_n/v_s; ψ₁ = κ v_s/(μ v_n): X ψ₁ = 3.5 κ (1+e) (docs/physics.md §5.2).
    let a = json(&["--psi1", "2"]);
    let x = 3.5 * 0.75 * 1.95 / 2.0;
    let b = json(&["--x", &x.to_string()]);
    assert!((num(&a, "beta") - num(&b, "beta")).abs() < 1e-9);
    // tan θ = v_s/v_n = ψ₁ μ/κ.
    let angle = (2.0f64 * 0.5 / 0.75).atan().to_degrees();
    let c = json(&["--impact-angle", &angle.to_string()]);
    assert!((num(&a, "beta") - num(&c, "beta")).abs() < 1e-6);
    let v_s = 2.0 * 0.5 * 0.01 / 0.75;
    let d = json(&["--velocity", &format!("{v_s},0,-0.01")]);
    assert!((num(&a, "beta") - num(&d, "beta")).abs() < 1e-9);
}

#[test]
fn every_model_answers() {
    let w = json(&["--model", "walton", "--beta0", "0.4", "--psi1", "5", "--target", "wall"]);
    // Walton sliding: β = −1 + X with X = 5.11875/5.
    assert!((num(&w, "beta") - (-1.0 + 5.11875 / 5.0)).abs() < 1e-12, "{w}");
    assert_eq!(w["regime"], "sliding");
    let h = json(&["--model", "hertz-mindlin", "--young", "1e9", "--poisson", "0.4", "--psi1", "5"]);
    // ν = 0.4 gives κ = 2(1−ν)/(2−ν) = 0.75; gross sliding: β ≈ −1 + X.
    assert!((num(&h, "psi1") - 5.0).abs() < 1e-6);
    assert!((num(&h, "beta") - (-1.0 + 5.11875 / 5.0)).abs() < 5e-3, "{h}");
    assert!((num(&h, "e_n_measured") - 0.95).abs() < 5e-3);
}

#[test]
fn history_and_sweep_files() {
    let dir = std::env::temp_dir().join(format!("dem-collide-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hist = dir.join("h.csv");
    let o = dem().args(["collide", "--psi1", "1.5", "--history"]).arg(&hist).output().unwrap();
    assert!(o.status.success());
    let text = std::fs::read_to_string(&hist).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,overlap,f_n,f_t,mu_f_n,slipping");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert!(rows.len() > 150, "{} rows at t_c/200", rows.len());
    for r in &rows {
        // |f_t| never exceeds μ|f_n|.
        assert!(r[3].abs() <= r[4] * (1.0 + 1e-9) + 1e-12, "{r:?}");
        assert!((r[4] - 0.5 * r[2].abs()).abs() < 1e-9 * r[4].max(1.0));
    }
    let sweep = dir.join("s.csv");
    let o = dem()
        .args(["collide", "sweep", "--x-min", "0.5", "--x-max", "8", "--points", "20", "--out"])
        .arg(&sweep)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&sweep).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "x,psi1,psi2,beta,regime,e_n_measured");
    let xs: Vec<f64> = lines.map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(xs.len(), 20);
    assert!((xs[0] - 0.5).abs() < 1e-9 && (xs[19] - 8.0).abs() < 1e-9);
    // Log-spaced.
    assert!(((xs[1] / xs[0]) - (xs[19] / xs[18])).abs() < 1e-9);
    for figure in ["s_beta_x.png", "s_beta_x.svg", "s_psi2_psi1.png", "s_psi2_psi1.svg"] {
        let len = std::fs::metadata(dir.join(figure)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{figure}: {len} bytes");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn convergence_files() {
    let dir = std::env::temp_dir().join(format!("dem-convergence-{}", std::process::id()));
    let o = dem()
        .args(["collide", "convergence", "--points", "6", "--resolutions", "20,100", "--x-max", "20", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "first_increment,dt_over_tc,x,psi1,psi2,beta,regime,e_n_measured");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 2 * 6);
    let beta = |fi: &str, n: &str, k: usize| -> f64 {
        rows.iter().filter(|r| r[0] == fi && r[1] == n).nth(k).unwrap()[5].parse().unwrap()
    };
    // At X = 20 (the last point) the full first increment moves beta by about 0.1 between t_c/20
    // and t_c/100 (a phase lead of pi/(2N), tests/tests/dt_convergence.rs); overlap-weighted far less.
    let full = (beta("full", "20", 5) - beta("full", "100", 5)).abs();
    let weighted = (beta("overlap-weighted", "20", 5) - beta("overlap-weighted", "100", 5)).abs();
    assert!(full > 0.05 && weighted < 0.3 * full, "full {full}, overlap-weighted {weighted}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("convergence.json")).unwrap()).unwrap();
    let first = &json.as_array().unwrap()[0];
    assert_eq!(first["first_increment"], "full");
    assert!(first["max_beta_change"].as_f64().unwrap() < 0.02, "{first}");
    for figure in ["convergence_full.png", "convergence_overlap_weighted.svg"] {
        assert!(std::fs::metadata(dir.join(figure)).unwrap().len() > 1000, "{figure}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_options_are_refused() {
    let cases: &[(&[&str], &str)] = &[
        (&["--psi1", "-1"], "--psi1 = -1 is out of range"),
        (&["--psi1", "1", "--kappa", "0"], "--kappa = 0 is out of range"),
        (&["--psi1", "1", "--en", "1.5"], "--en = 1.5 is out of range"),
        (&["--psi1", "1", "--dt-over-tc", "2"], "--dt-over-tc = 2 is out of range"),
        (&["--model", "walton", "--psi1", "1"], "needs --beta0"),
        (&["--model", "hertz-mindlin", "--psi1", "1"], "needs --young and --poisson"),
        (&["--model", "walton", "--beta0", "2", "--psi1", "1"], "--beta0 = 2 is out of range"),
        (&["--velocity", "1,0,1"], "negative z component"),
        (&["--velocity", "1,0"], "three comma-separated numbers"),
        (&["--impact-angle", "90"], "--impact-angle = 90 is out of range"),
        (&[], "give the impact"),
    ];
    for (args, expected) in cases {
        let o = dem().arg("collide").args(*args).output().unwrap();
        let msg = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(msg.contains(expected), "{args:?}: {msg}");
        assert!(!msg.contains("panicked"), "{args:?}: {msg}");
    }
}

/// Runs `dem collide args` in a scratch directory under a 2 GB address-space cap
/// (`ulimit -v`), killed after `limit_s` seconds.
fn collide_capped(args: &[&str], limit_s: f64) -> support::Capped {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dem-collide-capped-{}-{call}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let o = support::dem_capped(
        std::iter::once("collide").chain(args.iter().copied()),
        &dir,
        2_000_000,
        std::time::Duration::from_secs_f64(limit_s),
    );
    std::fs::remove_dir_all(&dir).unwrap();
    o
}

/// Time steps, approach gaps, sweeps and convergence studies that would allocate gigabytes of
/// force history or run for hours are refused at once, under a memory cap.
#[test]
fn resource_hungry_options_are_refused_at_once() {
    let cases: &[(&[&str], &str)] = &[
        (&["--dt-over-tc", "1e9", "--psi1", "1"], "--dt-over-tc = 1000000000 is out of range: allowed 5 to 1e6"),
        (
            &["--gap-fraction", "1e12", "--psi1", "1"],
            "--gap-fraction = 1000000000000 is out of range: allowed 0 to 1e6",
        ),
        (
            &["sweep", "--points", "1000000", "--dt-over-tc", "10000", "--out", "s.csv"],
            "--points = 1000000 collisions at --dt-over-tc = 10000 plan about 1.000e10 collision steps, above the limit of 1e8",
        ),
        (
            &["sweep", "--points", "1000000", "--out", "s.csv"],
            "--points = 1000000 collisions at --dt-over-tc = 200 plan about 2.015e8 collision steps",
        ),
        (
            &["--speed", "1e-300", "--psi1", "1", "--dt-over-tc", "1e6"],
            "the approach speed 1e-300 sqrt(g d) moves the sphere 2.2",
        ),
        (&["--speed", "1e-300", "--psi1", "1"], "the contact would never start"),
        (
            &["sweep", "--points", "2000000", "--out", "s.csv"],
            "--points = 2000000 is out of range: allowed 1 to 1000000",
        ),
        (
            &[
                "sweep",
                "--points",
                "10000",
                "--dt-over-tc",
                "5000",
                "--compare",
                "lsd,walton",
                "--beta0",
                "0.5",
                "--out",
                "s.csv",
            ],
            "2 models x --points = 10000 collisions at --dt-over-tc = 5000 plan about 1.000e8",
        ),
        (
            &["convergence", "--resolutions", "20,1e9", "--out", "c"],
            "--resolutions = 1000000000 is out of range: allowed entries N from 5 to 1e6",
        ),
        (
            &["convergence", "--points", "1000000", "--out", "c"],
            "2 first increments x --points = 1000000 collisions x 4 resolutions plan about 2.352e9 collision steps, above the limit of 1e8",
        ),
        (&["convergence", "--points", "0", "--out", "c"], "--points = 0 is out of range"),
        (&["convergence", "--gap-fraction", "-1", "--out", "c"], "--gap-fraction = -1 is out of range"),
    ];
    for (args, expected) in cases {
        let o = collide_capped(args, 20.0);
        let msg = &o.stderr;
        assert_eq!(o.code, Some(1), "{args:?}: {msg} ({o})");
        assert!(msg.contains(expected), "{args:?}: {msg}");
        assert!(o.seconds < 5.0, "{args:?} took {:.2} s", o.seconds);
    }
    let many: Vec<String> = (0..101).map(|k| (20 + k).to_string()).collect();
    let resolutions = many.join(",");
    let o = collide_capped(&["convergence", "--resolutions", &resolutions, "--out", "c"], 20.0);
    assert!(
        o.code == Some(1)
            && o.stderr.contains("--resolutions = (101 entries) is out of range: allowed at most 100 entries"),
        "{} ({o})",
        o.stderr
    );
    // The finest time step allowed still collides, within the cap, and so does a slow
    // approach that moves the sphere within a step.
    for args in [&["--dt-over-tc", "1e6", "--psi1", "1"][..], &["--speed", "1e-7", "--psi1", "1"][..]] {
        let o = collide_capped(args, 60.0);
        assert_eq!(o.code, Some(0), "{args:?}: {} ({o})", o.stderr);
    }
}
