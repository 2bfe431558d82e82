//! In-situ profiles through `dem run` (`[analysis] sample_every`): the momentum balance of
//! docs/physics.md §7.4 holds on a real run. With heights from the moving base, the cycle-averaged
//! σ_zz in the moving-plane form (kinetic flux Σ m v_z (v_z − u_base)/V_b plus the contact
//! virial, split along each branch over the bins it spans) equals the weight per unit area of
//! the particles above, averaged over the bin. The bin touching the base also carries the
//! base's contact forces, which are not in the particle–particle virial: it is left out.

use std::collections::HashMap;
use std::process::Command;

/// A soft (k_n = 1e5) bed of 400 spheres in 10 d x 10 d, fluidised for 20 cycles, then
/// sampled every 20 steps for 200 cycles (blocks of 20 cycles for the errors).
const SCENARIO: &str = r#"name = "momentum-balance"
seed = 3
[particles]
count = 400
[box]
lx = 10.0
ly = 10.0
[contact]
kn = 1e5
[[stages]]
name = "fluidise"
dt_over_tc = 10
cycles = 20
[[stages]]
name = "sample"
dt_over_tc = 10
cycles = 200
[analysis]
sample_every = 20
cycles_per_block = 20
phase_bins = 4
"#;

#[test]
fn momentum_balance_holds_on_a_real_run() {
    let dir = std::env::temp_dir().join(format!("dem-insitu-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("scenario.toml");
    std::fs::write(&file, SCENARIO).unwrap();
    let out = dir.join("run");
    let o =
        Command::new(env!("CARGO_BIN_EXE_dem")).args(["run", "-q"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let text = std::fs::read_to_string(out.join("profiles.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for column in
        ["h", "phi", "T", "T_R", "sigma_xx", "sigma_yy", "sigma_zz", "sigma_zz_paper", "p", "p_paper", "weight_above"]
    {
        assert!(header.contains(&column), "profiles.csv lacks {column}");
        assert!(header.contains(&format!("{column}_err").as_str()) || column == "h", "profiles.csv lacks {column}_err");
    }
    let rows: Vec<HashMap<&str, f64>> =
        lines.map(|l| header.iter().copied().zip(l.split(',').map(|x| x.parse().unwrap())).collect()).collect();
    // The total weight per unit area: N m g / A with m = 1, g = 1.
    let weight = 400.0 / 100.0;
    assert!(
        (rows[0]["weight_above"] / weight - 1.0).abs() < 0.05,
        "weight above the first bin {}",
        rows[0]["weight_above"]
    );
    let (mut sigma, mut above) = (0.0, 0.0);
    for r in rows.iter().skip(1).filter(|r| r["weight_above"] > 1e-3 * weight) {
        let (s, e, w) = (r["sigma_zz"], r["sigma_zz_err"], r["weight_above"]);
        sigma += s;
        above += w;
        // Within the bin's statistical error: three block standard errors (the weight above
        // has its own, smaller error), plus 1 % for the error of the error.
        assert!((s - w).abs() <= 3.0 * e + 0.01 * w, "h = {}: sigma_zz = {s} +- {e}, weight above {w}", r["h"]);
    }
    assert!((sigma / above - 1.0).abs() < 0.03, "summed over the bins above the first: {sigma} vs {above}");
    // The paper's bin-mean kinetic form reads low next to the base (docs/physics.md 7.4).
    let second = &rows[1];
    assert!(second["sigma_zz_paper"] < 0.97 * second["weight_above"], "{second:?}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let insitu = &summary["insitu"];
    assert!(insitu["samples"].as_u64().unwrap() > 1000);
    for key in ["ke_t", "ke_r", "ke_height", "ke_t_number_weighted", "skew_vz_paper", "skew_vz_std"] {
        assert!(insitu[key].as_f64().is_some_and(f64::is_finite), "insitu.{key} = {}", insitu[key]);
    }
    let cn = insitu["cn_mean"].as_f64().unwrap();
    assert!(cn > 0.0 && cn < 12.0, "cn_mean {cn}");
    let p: f64 = insitu["cn_distribution"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    assert!((p - 1.0).abs() < 1e-9, "P(CN = k) sums to {p}");
    // Phase-resolved profiles: four files, whose mean counts average to the whole profile's.
    let count = |name: &str| -> f64 {
        let text = std::fs::read_to_string(out.join(name)).unwrap();
        text.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap()).sum()
    };
    let phases: Vec<f64> = (0..4).map(|k| count(&format!("profiles_phase{k}.csv"))).collect();
    let whole = count("profiles.csv");
    for n in &phases {
        assert!((n / whole - 1.0).abs() < 0.02, "particles counted in a phase bin {n} vs {whole}");
    }
    let dist = std::fs::read_to_string(out.join("distributions.csv")).unwrap();
    assert!(dist.starts_with("quantity,bin_center,density"), "{}", &dist[..40.min(dist.len())]);
    std::fs::remove_dir_all(&dir).unwrap();
}
