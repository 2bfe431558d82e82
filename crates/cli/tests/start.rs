//! Starting a run from a file (`[particles] from`, `from_step`): a LAMMPS text dump or a CSV
//! file with the dump's columns. The state read is the state written: a run started from
//! another run's final dump begins with that run's last energies, digit for digit; a CSV file of
//! the same particles starts the same run; bad files are refused with a message naming the
//! file, the line or the particle.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-start-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 150-sphere bed shaken for 2000 steps, dumping every 1000 steps; `particles` is the
/// `[particles]` table's body.
fn scenario(dir: &Path, name: &str, particles: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "name = \"start-test\"\n[particles]\n{particles}\n[box]\nlx = 8.0\nly = 8.0\n[output]\ndump_every = 1000\n\
         [[stages]]\nname = \"bed\"\ndt_over_tc = 10\nsteps = 2000\nenergy_every = 500\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run(file: &Path, out: &Path) -> Output {
    dem().args(["run", "-q"]).arg(file).arg("--out").arg(out).output().unwrap()
}

/// energy.csv's rows as (step, ke_trans, ke_rot) text, as written.
fn energies(out: &Path) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[0].to_string(), c[3].to_string(), c[4].to_string())
        })
        .collect()
}

#[test]
fn a_run_starts_where_its_dump_left_off() {
    let dir = scratch("dump");
    let first = run(&scenario(&dir, "first.toml", "count = 150"), &dir.join("first"));
    assert!(first.status.success(), "{}", stderr(&first));
    let source = energies(&dir.join("first"));
    let dumps = dir.join("first").join("dumps");
    std::fs::copy(dumps.join("dump.0000002000.lammpstrj"), dir.join("last.lammpstrj")).unwrap();

    // The last frame (the default), named relative to the scenario file.
    let from_last = run(&scenario(&dir, "last.toml", "from = \"last.lammpstrj\""), &dir.join("last"));
    assert!(from_last.status.success(), "{}", stderr(&from_last));
    let started = energies(&dir.join("last"));
    let end = source.last().unwrap();
    assert_eq!((&started[0].1, &started[0].2), (&end.1, &end.2), "the start is the dump's state");
    let resolved = std::fs::read_to_string(dir.join("last").join("scenario.toml")).unwrap();
    assert!(resolved.contains("count = 150"), "{resolved}");
    assert!(resolved.contains(&format!("from = \"{}\"", dir.join("last.lammpstrj").display())), "{resolved}");

    // A named frame of a dump with two: the state at step 1000.
    let both = dir.join("both.lammpstrj");
    let mut text = std::fs::read_to_string(dumps.join("dump.0000001000.lammpstrj")).unwrap();
    text.push_str(&std::fs::read_to_string(dumps.join("dump.0000002000.lammpstrj")).unwrap());
    std::fs::write(&both, text).unwrap();
    let named = run(&scenario(&dir, "named.toml", "from = \"both.lammpstrj\"\nfrom_step = 1000"), &dir.join("named"));
    assert!(named.status.success(), "{}", stderr(&named));
    let at_1000 = source.iter().find(|r| r.0 == "1000").unwrap();
    assert_eq!((&energies(&dir.join("named"))[0].1, &energies(&dir.join("named"))[0].2), (&at_1000.1, &at_1000.2));

    // The same particles as CSV start the same run, row for row.
    let mut csv = String::from("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n");
    let dump = std::fs::read_to_string(dir.join("last.lammpstrj")).unwrap();
    let atoms = dump.lines().skip_while(|l| !l.starts_with("ITEM: ATOMS")).skip(1);
    for line in atoms {
        csv.push_str(&line.split_whitespace().collect::<Vec<_>>().join(","));
        csv.push('\n');
    }
    std::fs::write(dir.join("start.csv"), csv).unwrap();
    let from_csv = run(&scenario(&dir, "csv.toml", "from = \"start.csv\""), &dir.join("csv"));
    assert!(from_csv.status.success(), "{}", stderr(&from_csv));
    assert_eq!(
        std::fs::read(dir.join("csv").join("energy.csv")).unwrap(),
        std::fs::read(dir.join("last").join("energy.csv")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_start_files_are_refused_with_what_is_wrong() {
    let dir = scratch("bad");
    let cases: Vec<(&str, Option<&str>, &str)> = vec![
        ("from = \"missing.lammpstrj\"", None, "missing.lammpstrj (particles.from): No such file"),
        ("from = \"empty.lammpstrj\"", Some(""), "no frame (an empty dump)"),
        (
            "from = \"header.csv\"",
            Some("id,x,y,z\n1,2,3,4\n"),
            "line 1: the header is `id,x,y,z`; a start file's header is `id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz`",
        ),
        (
            "from = \"nan.csv\"",
            Some("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n1,0.5,1,1,NaN,0,0,0,0,0,0\n"),
            "line 2: z `NaN` is not a finite number",
        ),
        (
            "from = \"short.csv\"",
            Some("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n7,0.5,1,1,2,0,0,0,0,0,0\n\n8,0.5,3,3,2,0,0,0,0,0\n"),
            "short.csv: line 4: 10 fields, the header has 11",
        ),
        (
            "from = \"quoted.csv\"",
            Some("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n7,\"0.5\",1,1,2,0,0,0,0,0,0\n"),
            "quoted.csv: line 2: radius `\"0.5\"` is not a finite number",
        ),
        (
            "from = \"below.csv\"",
            Some("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n7,0.5,1,1,2,0,0,0,0,0,0\n8,0.5,3,3,0.2,0,0,0,0,0,0\n"),
            "particle 8 at z = 0.2 (radius 0.5) is not inside the container",
        ),
        (
            "from = \"one.csv\"\nfrom_step = 3",
            Some("id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz\n7,0.5,1,1,2,0,0,0,0,0,0\n"),
            "particles.from_step = 3 names a frame, but",
        ),
        ("from_step = 3", None, "particles.from_step = 3 needs particles.from"),
    ];
    for (k, (particles, content, expected)) in cases.into_iter().enumerate() {
        if let (Some(text), Some(name)) = (content, particles.split('"').nth(1)) {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let file = scenario(&dir, &format!("case{k}.toml"), particles);
        let o = run(&file, &dir.join(format!("out{k}")));
        assert_eq!(o.status.code(), Some(1), "case {k}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "case {k}: expected `{expected}` in: {}", stderr(&o));
        assert!(!dir.join(format!("out{k}")).exists(), "case {k} wrote an output folder");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
