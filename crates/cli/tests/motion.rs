//! `[base] motion` in scenario files: a vertical sinusoid is the `amplitude`/`frequency`/`phase`
//! shorthand bit for bit; a table of the same sinusoid drives the base within the table's
//! interpolation error; harmonics give their sum; bad tables are refused naming the file and row.

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-motion-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const FREQUENCY: f64 = 2.0;

/// A 100-sphere bed of 3000 steps with `base` as the `[base]` table's body.
fn scenario(dir: &Path, name: &str, base: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "name = \"motion-test\"\n[particles]\ncount = 100\n[box]\nlx = 6.0\nly = 6.0\n[base]\n{base}\n\
         [[stages]]\nname = \"bed\"\ndt_over_tc = 10\nsteps = 3000\nenergy_every = 50\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run(file: &Path, out: &Path) -> Output {
    dem().args(["run", "-q"]).arg(file).arg("--out").arg(out).output().unwrap()
}

/// (time, base_z) of energy.csv's rows.
fn base_heights(out: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[1].parse().unwrap(), c[2].parse().unwrap())
        })
        .collect()
}

#[test]
fn base_motions_from_the_scenario() {
    let dir = scratch("kinds");
    let shorthand = scenario(&dir, "shorthand.toml", &format!("amplitude = 0.2\nfrequency = {FREQUENCY}\nphase = 0.3"));
    let o = run(&shorthand, &dir.join("shorthand"));
    assert!(o.status.success(), "{}", stderr(&o));

    // The vertical sinusoid as a motion: the same run, file for file.
    let spec = format!("motion = {{ kind = \"sinusoidal\", amplitude = 0.2, frequency = {FREQUENCY}, phase = 0.3 }}");
    let o = run(&scenario(&dir, "sinusoid.toml", &spec), &dir.join("sinusoid"));
    assert!(o.status.success(), "{}", stderr(&o));
    for file in ["energy.csv", "dumps/dump.0000003000.lammpstrj"] {
        assert_eq!(
            std::fs::read(dir.join("shorthand").join(file)).unwrap(),
            std::fs::read(dir.join("sinusoid").join(file)).unwrap(),
            "{file}"
        );
    }

    // The same sinusoid tabulated 200 times per period, repeating: the base within the
    // table's error bound h³ A (2πf)³/12.
    let n = 200;
    let mut table = String::from("time,displacement\n");
    for k in 0..=n {
        let t = k as f64 / (n as f64 * FREQUENCY);
        let z = if k == n { 0.2 * 0.3f64.sin() } else { 0.2 * (TAU * FREQUENCY * t + 0.3).sin() };
        table.push_str(&format!("{t},{z}\n"));
    }
    std::fs::write(dir.join("drive.csv"), table).unwrap();
    let spec = "motion = { kind = \"table\", file = \"drive.csv\", end = \"repeat\" }";
    let o = run(&scenario(&dir, "table.toml", spec), &dir.join("table"));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = 1.0 / (n as f64 * FREQUENCY);
    let bound = h.powi(3) * 0.2 * (TAU * FREQUENCY).powi(3) / 12.0;
    for ((t, exact), (_, tabled)) in base_heights(&dir.join("shorthand")).iter().zip(base_heights(&dir.join("table"))) {
        assert!((exact - tabled).abs() <= bound, "t = {t}: base at {exact} and {tabled} (bound {bound})");
    }
    let resolved = std::fs::read_to_string(dir.join("table").join("scenario.toml")).unwrap();
    assert!(resolved.contains(&dir.join("drive.csv").display().to_string()), "{resolved}");

    // Two harmonics: their sum.
    let spec = "motion = { kind = \"harmonics\", terms = [{ amplitude = 0.15, frequency = 2.0 }, { amplitude = 0.05, frequency = 6.0, phase = 1.0 }] }";
    let o = run(&scenario(&dir, "harmonics.toml", spec), &dir.join("harmonics"));
    assert!(o.status.success(), "{}", stderr(&o));
    for (t, z) in base_heights(&dir.join("harmonics")) {
        let expected = 0.15 * (TAU * 2.0 * t).sin() + 0.05 * (TAU * 6.0 * t + 1.0).sin();
        assert!((z - expected).abs() < 1e-12, "t = {t}: {z} against {expected}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_motions_are_refused_with_what_is_wrong() {
    let dir = scratch("bad");
    std::fs::write(dir.join("back.csv"), "time,displacement\n0,0\n0.5,0.1\n0.4,0.2\n").unwrap();
    std::fs::write(dir.join("header.csv"), "t,z\n0,0\n1,0\n").unwrap();
    std::fs::write(dir.join("open.csv"), "time,displacement\n0,0\n1,0.1\n").unwrap();
    std::fs::write(dir.join("jump.csv"), "time,displacement\n0,0\n0.000001,0.2\n0.000002,0.2\n").unwrap();
    let cases = [
        ("motion = { kind = \"table\", file = \"back.csv\" }", "table row 2: time 0.4 does not exceed the time 0.5"),
        (
            "motion = { kind = \"table\", file = \"header.csv\" }",
            "line 1: the header is `t,z`; a motion table's is `time,displacement`",
        ),
        (
            "motion = { kind = \"table\", file = \"open.csv\", end = \"repeat\" }",
            "must end at the displacement it starts from",
        ),
        ("motion = { kind = \"table\", file = \"missing.csv\" }", "base.motion.file: cannot read"),
        (
            "motion = { kind = \"harmonics\", terms = [{ amplitude = 0.1, frequency = 0.0 }] }",
            "terms.0.frequency = 0 is out of range",
        ),
        (
            "motion = { kind = \"sinusoidal\", amplitude = 0.1, frequency = 1.0, direction = [0, 0, 0] }",
            "direction (0, 0, 0)",
        ),
        (
            "motion = { kind = \"square\" }",
            "base.motion.kind = \"square\" is not registered: allowed one of \"fixed\", \"sinusoidal\", \"harmonics\", \"table\"",
        ),
        ("motion = { kind = \"tabel\", file = \"x.csv\" }", "(did you mean \"table\"?)"),
        ("motion = { kind = \"sinusoidal\", amplitud = 0.1, frequency = 1.0 }", "unknown field `amplitud`"),
        ("motion = { kind = \"table\", file = \"jump.csv\" }", "more than the 0.05 (the overlap limit"),
    ];
    for (k, (base, expected)) in cases.into_iter().enumerate() {
        let o = run(&scenario(&dir, &format!("case{k}.toml"), base), &dir.join(format!("out{k}")));
        assert_eq!(o.status.code(), Some(1), "case {k}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "case {k}: expected `{expected}` in: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
