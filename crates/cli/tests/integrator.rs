//! `[integrator] scheme` through the `dem` binary: Gear runs stopped and resumed end in
//! exactly the state and outputs of an uninterrupted run; the checkpoint names the scheme;
//! an unknown scheme is refused naming the key, the value and the allowed values; `dem
//! collide --integrator gear` runs.

use dem_cli::checkpoint::{CHECKPOINT_FILE, decode, decode_head};
use dem_contact::{ContactModel, LinearSpringDashpot};
use dem_integrators::GearState;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

type History = <LinearSpringDashpot as ContactModel>::History;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-integrator-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn run_ok(cmd: &mut Command) -> Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

fn scenario(dir: &Path, scheme: &str) -> PathBuf {
    let path = dir.join("scenario.toml");
    let text = format!(
        r#"name = "gear-test"
seed = 5
[particles]
count = 200
[box]
lx = 10.0
ly = 10.0
[integrator]
scheme = "{scheme}"
[[stages]]
name = "main"
dt_over_tc = 20.0
steps = 3000
energy_every = 100
dump_every = 1000
[checkpoint]
every_steps = 700
every_minutes = 0.0
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The final checkpoint's state, re-encoded: equal bytes mean bit-identical particles,
/// histories and Gear states.
fn state_bytes(dir: &Path) -> Vec<u8> {
    let path = dir.join(CHECKPOINT_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let (head, state) = decode::<History, GearState, dem_contact::WallLawHistory<History>>(&bytes, &path).unwrap();
    assert_eq!(head.integrator, "gear");
    assert_eq!(state.body_states.len(), state.particles.len());
    assert!(state.body_states.iter().any(|s| s.jerk != dem_core::Vec3::zeros()), "Gear's state was not saved");
    postcard::to_stdvec(&state).unwrap()
}

#[test]
fn gear_stop_and_resume_is_bit_identical() {
    let dir = scratch("resume");
    let file = scenario(&dir, "gear");
    let reference = dir.join("reference");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&reference));
    let out = dir.join("stopped");
    run_ok(dem().args(["run", "-q"]).arg(&file).arg("--out").arg(&out).args(["--stop-after", "1234"]));
    let head = decode_head(&std::fs::read(out.join(CHECKPOINT_FILE)).unwrap(), Path::new("x")).unwrap();
    assert_eq!(head.integrator, "gear");
    run_ok(dem().args(["run", "-q", "--resume"]).arg(&out));
    for file in ["energy.csv", "dumps/dump.0000003000.lammpstrj"] {
        let (a, b) = (std::fs::read(reference.join(file)), std::fs::read(out.join(file)));
        assert!(a.is_ok() && a.ok() == b.ok(), "{file} differs");
    }
    assert!(state_bytes(&reference) == state_bytes(&out), "final states differ");
    // And Gear is not velocity Verlet: the same scenario with the default scheme differs.
    let vv = dir.join("vv");
    run_ok(dem().args(["run", "-q"]).arg(scenario(&dir, "velocity-verlet")).arg("--out").arg(&vv));
    assert!(std::fs::read(vv.join("energy.csv")).unwrap() != std::fs::read(reference.join("energy.csv")).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_scheme_is_refused_naming_key_value_and_allowed() {
    let dir = scratch("unknown");
    let o = dem().args(["run", "-q"]).arg(scenario(&dir, "leapfrog")).arg("--out").arg(dir.join("o")).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("integrator.scheme") && e.contains("leapfrog"), "{e}");
    assert!(e.contains("\"velocity-verlet\"") && e.contains("\"gear\""), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn default_scheme_is_not_printed_and_gear_is() {
    let o = run_ok(dem().args(["run", "--preset", "paper", "--print-config"]));
    assert!(!String::from_utf8_lossy(&o.stdout).contains("[integrator]"));
    let o = run_ok(dem().args(["run", "--preset", "paper", "--print-config", "--set", "integrator.scheme=\"gear\""]));
    assert!(String::from_utf8_lossy(&o.stdout).contains("[integrator]\nscheme = \"gear\""));
}

#[test]
fn collide_takes_the_integrator() {
    let json = |scheme: &str| {
        let o =
            run_ok(dem().args(["collide", "--psi1", "2.0", "--json", "--dt-over-tc", "50", "--integrator", scheme]));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let (vv, gear) = (json("velocity-verlet"), json("gear"));
    assert!(vv.contains("e_n_measured") && gear.contains("e_n_measured"));
    assert_ne!(vv, gear, "the schemes give the same collision");
    let o = dem().args(["collide", "--psi1", "2.0", "--integrator", "rk4"]).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("velocity-verlet") && stderr(&o).contains("gear"), "{}", stderr(&o));
}
