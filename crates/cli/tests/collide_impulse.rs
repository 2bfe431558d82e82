//! `dem collide --model walton` goes through the time-driven driver with the impulse law: its
//! results against Walton's closed forms (docs/physics.md §4), computed here, and its force
//! history (one impulse step).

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

/// Sphere (m = 1, R = 1/2) onto a wall, e = 0.9, β₀ = 0.4, μ = 0.3, sticking and sliding,
/// with spin: g = v + R ω × n̂ with n̂ = −z; β = min(β₀, −1 + (7/2)μ(1 + e)v_n/v_s); after,
/// v′ = v − (1 + e)g_n − (2/7)(1 + β)g_t and ω′ = ω − [5(1 + β)/(7R)] n̂ × g_t.
#[test]
fn wall_impacts_match_the_closed_form() {
    let (e, beta0, mu, r): (f64, f64, f64, f64) = (0.9, 0.4, 0.3, 0.5);
    for (v, w, sticks) in
        [([0.002, 0.001, -0.01], [0.01, 0.0, 0.0], true), ([0.03, -0.01, -0.01], [0.0, 0.02, 0.0], false)]
    {
        let out = json(&[
            "--model",
            "walton",
            "--target",
            "wall",
            "--en",
            &e.to_string(),
            "--beta0",
            &beta0.to_string(),
            "--mu",
            &mu.to_string(),
            "--velocity",
            &format!("{},{},{}", v[0], v[1], v[2]),
            "--angular-velocity",
            &format!("{},{},{}", w[0], w[1], w[2]),
        ]);
        // R ω × n̂ with n̂ = −z: (−ω_y, ω_x, 0) R.
        let g = [v[0] - r * w[1], v[1] + r * w[0], v[2]];
        let v_n = -g[2];
        let v_s = (g[0] * g[0] + g[1] * g[1]).sqrt();
        let x = 3.5 * mu * (1.0 + e) * v_n / v_s;
        let beta = beta0.min(-1.0 + x);
        assert_eq!(sticks, beta == beta0);
        assert!((num(&out, "beta") - beta).abs() < 1e-12, "{out}: beta {beta}");
        assert!((num(&out, "e_n_measured") - e).abs() < 1e-12, "{out}");
        assert!((num(&out, "v_n") - v_n).abs() < 1e-15 && (num(&out, "v_s") - v_s).abs() < 1e-15);
        assert!((num(&out, "x") - x).abs() < 1e-12 * x);
        assert_eq!(out["regime"], if sticks { "sticking" } else { "sliding" });
        // Centre's tangential velocity and R n̂ × ω′ after.
        let k = (2.0 / 7.0) * (1.0 + beta);
        let vt = [v[0] - k * g[0], v[1] - k * g[1]];
        assert!((num(&out, "v_t_post") - vt[0].hypot(vt[1])).abs() < 1e-12 * 0.03, "{out}");
        let c = 5.0 * (1.0 + beta) / (7.0 * r);
        // n̂ × g_t = (g_y, −g_x, 0) for n̂ = −z; ω′ = ω − c n̂ × g_t.
        let w_post = [w[0] - c * g[1], w[1] + c * g[0], w[2]];
        // R n̂ × ω′ = R (ω′_y, −ω′_x, 0).
        let spin = r * w_post[0].hypot(w_post[1]);
        assert!((num(&out, "spin_post") - spin).abs() < 1e-12 * 0.03, "{out}: spin {spin}");
        // The step: t_c/200 with t_c = π √(m*/k_n), m* = 1, k_n = 1e8; instantaneous contact.
        assert!((num(&out, "dt") - std::f64::consts::PI * 1e-4 / 200.0).abs() < 1e-18, "{out}");
        assert_eq!(num(&out, "contact_time"), 0.0);
        assert_eq!(out["model"], "walton");
    }
}

/// Equal spheres: the same closed form with (1/7)(1 + β) for the tangential part; the contact
/// normal of the step the contact begins is tilted from −z by about v_t Δt/2 over R₁ + R₂
/// (here ~1e-8), so agreement is to that order.
#[test]
fn sphere_impacts_match_the_closed_form() {
    let (e, beta0, mu): (f64, f64, f64) = (0.95, 0.5, 0.5);
    for psi1 in [0.5, 6.0] {
        let out = json(&["--model", "walton", "--beta0", "0.5", "--psi1", &psi1.to_string()]);
        // Default κ = 0.75, v_n = 0.01: v_s = ψ₁ μ v_n/κ; X = (7/2) μ (1 + e) v_n/v_s.
        let v_s = psi1 * mu * 0.01 / 0.75;
        let x = 3.5 * mu * (1.0 + e) * 0.01 / v_s;
        let beta = beta0.min(-1.0 + x);
        assert!((num(&out, "beta") - beta).abs() < 1e-6, "{out}: beta {beta}");
        assert!((num(&out, "e_n_measured") - e).abs() < 1e-6, "{out}");
        assert_eq!(out["regime"], if beta == beta0 { "sticking" } else { "sliding" });
        // m* = 1/2: t_c = π √(1/2 / 1e8).
        assert!((num(&out, "dt") - std::f64::consts::PI * (0.5e-8f64).sqrt() / 200.0).abs() < 1e-18);
    }
}

/// The history has one impulse step, F_n Δt = m*(1 + e)v_n, and zeros after it.
#[test]
fn history_is_one_impulse() {
    let dir = std::env::temp_dir().join(format!("dem-collide-impulse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("h.csv");
    let o = dem()
        .args(["collide", "--model", "walton", "--beta0", "0.2", "--target", "wall", "--en", "0.3", "--x", "0.8"])
        .args(["--json", "--history"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,overlap,f_n,f_t,mu_f_n,slipping");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    // e = 0.3: the bodies leave at 0.3 v_n from an overlap of v_n Δt/2, so the overlap lasts
    // two steps, the second without force.
    assert!(rows.len() >= 2, "{text}");
    let dt = num(&report, "dt");
    assert!((rows[0][2] * dt - 1.3 * 0.01).abs() < 1e-15, "{:?}", rows[0]);
    // X = 0.8: sliding (X < 1 + β₀ = 1.2), |f_t| = μ|f_n|.
    assert_eq!(rows[0][5], 1.0);
    assert!((rows[0][3] - 0.5 * rows[0][2]).abs() < 1e-9 * rows[0][2]);
    for r in &rows[1..] {
        assert_eq!((r[2], r[3]), (0.0, 0.0), "{r:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A sweep with walton runs through the driver too: every row on β = min(β₀, −1 + X).
#[test]
fn sweep_rows_follow_the_closed_form() {
    let dir = std::env::temp_dir().join(format!("dem-collide-impulse-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("s.csv");
    let o = dem()
        .args(["collide", "sweep", "--model", "walton", "--beta0", "0.3", "--target", "wall", "--points", "7"])
        .args(["--x-min", "0.2", "--x-max", "20", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<String>> = text.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect();
    assert_eq!(rows.len(), 7);
    for r in &rows {
        let x: f64 = r[0].parse().unwrap();
        let beta: f64 = r[3].parse().unwrap();
        assert!((beta - 0.3f64.min(-1.0 + x)).abs() < 1e-12, "{r:?}");
        assert_eq!(r[4], if -1.0 + x < 0.3 { "sliding" } else { "sticking" }, "{r:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Gear's corrector would spread the one-step force: refused for walton.
#[test]
fn gear_is_refused() {
    let o = dem()
        .args(["collide", "--model", "walton", "--beta0", "0.4", "--psi1", "2", "--integrator", "gear"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("velocity-verlet only"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
