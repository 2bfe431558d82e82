//! `dem bench --model walton --gas`: the event-driven gas bench prints its keys, its counts add
//! up, and the model options refuse what is not there yet.

use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

/// 500 spheres at φ = 0.1, 20000 timed collisions: the JSON report has its keys; exactly the
/// collisions asked for were timed; the events are the collisions plus the crossings (no
/// walls, so no wall collisions or rechecks); the rates are the counts over the wall time;
/// and the box holds 500 spheres at φ = 0.1: L³ = 500 (π/6)/0.1.
#[test]
fn the_gas_bench_reports_consistent_counts() {
    let args = ["bench", "--model", "walton", "--gas", "--n", "500", "--phi", "0.1", "--collisions", "20000", "--json"];
    let o = dem().args(args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "collisions_per_s",
        "events_per_s",
        "n",
        "phi",
        "wall_s",
        "events",
        "pair_collisions",
        "wall_collisions",
        "cell_crossings",
        "rechecks",
        "stale",
        "box_side",
        "seed",
        "equilibration_collisions",
    ] {
        assert!(r.get(key).is_some(), "no key {key} in {r}");
    }
    let count = |key: &str| r[key].as_u64().unwrap_or_else(|| panic!("{key} is not a count: {}", r[key]));
    assert_eq!(r["n"], 500);
    assert_eq!(r["phi"], 0.1);
    assert_eq!(count("pair_collisions"), 20_000);
    assert_eq!(count("wall_collisions"), 0);
    assert_eq!(count("rechecks"), 0);
    assert_eq!(count("events"), count("pair_collisions") + count("cell_crossings"));
    assert!(count("cell_crossings") > 0);
    // 10 collisions per particle, two particles each.
    assert_eq!(count("equilibration_collisions"), 2500);
    let wall = r["wall_s"].as_f64().unwrap();
    let rate = r["collisions_per_s"].as_f64().unwrap();
    assert!(wall > 0.0 && rate > 0.0);
    assert!((rate * wall / 20_000.0 - 1.0).abs() < 1e-9, "{rate} collisions/s over {wall} s");
    let events_rate = r["events_per_s"].as_f64().unwrap();
    assert!((events_rate * wall / count("events") as f64 - 1.0).abs() < 1e-9);
    let side = r["box_side"].as_f64().unwrap();
    assert!((side.powi(3) - 500.0 * std::f64::consts::PI / 6.0 / 0.1).abs() < 1e-9 * side.powi(3));
}

/// `--model walton` without `--gas` (the bed) is not there yet, and `--gas` needs the walton
/// model and a solid fraction: each refused with its reason, exit status 1.
#[test]
fn the_gas_bench_refuses_what_is_missing() {
    for (args, message) in [
        (vec!["--model", "walton"], "--model walton needs --gas for now"),
        (vec!["--model", "lsd", "--gas", "--phi", "0.1"], "--gas needs --model walton"),
        (vec!["--model", "walton", "--gas"], "--gas needs --phi"),
        (vec!["--model", "walton", "--gas", "--phi", "0.9"], "--phi = 0.9 is out of range"),
    ] {
        let o = dem().arg("bench").args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
    // The bed's options do not apply to the gas, nor the gas's to the bed: usage errors.
    for args in [vec!["--model", "walton", "--gas", "--phi", "0.1", "--steps", "10"], vec!["--phi", "0.1"]] {
        let o = dem().arg("bench").args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains("--gas"), "{args:?}: {stderr}");
    }
}

/// `dem bench --model walton-fitted --json`: the paper bed's fitted hard-sphere twin beside
/// the soft run, with its event rates by kind adding up to the total, the soft report's new
/// `simulated_time_per_wall_s` = steps × dt / wall_s, and the speed-up their ratio (no timing
/// asserted).
#[test]
fn bench_walton_fitted_reports_the_bed_beside_the_soft_engine() {
    let o = Command::new(env!("CARGO_BIN_EXE_dem"))
        .args(["bench", "--model", "walton-fitted", "--n", "800", "--spinup", "2000", "--steps", "500", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {r}"));
    let kinds = f("pair_events_per_s") + f("wall_events_per_s") + f("cell_events_per_s") + f("other_events_per_s");
    assert!((kinds - f("events_per_s")).abs() <= 1e-9 * f("events_per_s"), "{kinds} against {}", f("events_per_s"));
    assert!(f("pair_events_per_s") > 0.0 && f("wall_events_per_s") > 0.0);
    assert!(
        (f("simulated_time_per_wall_s") - f("timed_time") / f("wall_s")).abs() <= 1e-9 * f("simulated_time_per_wall_s")
    );
    let soft = &r["soft"];
    let soft_rate = soft["simulated_time_per_wall_s"].as_f64().unwrap();
    let expected = 500.0 * soft["dt"].as_f64().unwrap() / soft["wall_s"].as_f64().unwrap();
    assert!((soft_rate - expected).abs() <= 1e-9 * expected, "{soft_rate} against {expected}");
    assert!(
        (f("speedup_over_soft") - f("simulated_time_per_wall_s") / soft_rate).abs() <= 1e-9 * f("speedup_over_soft")
    );
    // The timed part spans 10 times the soft timed run's simulated time (the default factor).
    assert!((f("timed_time") - 10.0 * 500.0 * soft["dt"].as_f64().unwrap()).abs() < 1e-12);
    assert_eq!(r["n"], 800);
    assert!(f("tc") > 0.0 && (0.0..=1.0).contains(&f("tc_fraction")));
}
