//! `[[walls]]` and `[box] periodic_x/y` in scenario files: the cylinder preset places its bed
//! inside the cylinder and names the side wall in its outputs; a plane `[[walls]]` entry with
//! normal +z at the base's height is the base; STL meshes are read (and refused naming the file
//! and the triangle); bad entries are refused naming the key, the value and what is allowed.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-walls-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 60-sphere bed in a 6 × 6 box, 2000 steps, with `extra` appended (walls, box keys).
fn scenario(dir: &Path, name: &str, boxed: &str, extra: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "name = \"walls-test\"\n[particles]\ncount = 60\n[box]\nlx = 6.0\nly = 6.0\n{boxed}\n\
         [[stages]]\nname = \"bed\"\ndt_over_tc = 10\nsteps = 2000\nenergy_every = 100\n{extra}"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run(file: &Path, out: &Path) -> Output {
    dem().args(["run", "-q"]).arg(file).arg("--out").arg(out).output().unwrap()
}

/// The rows of a LAMMPS dump's last frame as (x, y, z).
fn dump_positions(dir: &Path) -> Vec<[f64; 3]> {
    let mut files: Vec<_> = std::fs::read_dir(dir.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let text = std::fs::read_to_string(files.last().unwrap()).unwrap();
    let mut lines = text.lines();
    let header = lines.by_ref().find(|l| l.starts_with("ITEM: ATOMS")).unwrap();
    let columns: Vec<&str> = header.split_whitespace().skip(2).collect();
    let at = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    let (ix, iy, iz) = (at("x"), at("y"), at("z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[ix], v[iy], v[iz]]
        })
        .collect()
}

/// The cylinder preset, shortened: every particle starts (and stays) inside the cylinder of
/// radius 40/√π about (24, 24), the side wall is named in collisions.csv, and energy.csv has
/// the side wall's displacement, which is the base's (it moves with the base).
#[test]
fn cylinder_preset_keeps_its_bed_inside() {
    let dir = scratch("cylinder");
    let out = dir.join("run");
    let o = dem()
        .args([
            "run",
            "-q",
            "--preset",
            "cylinder",
            "--set",
            "stages.0.steps=3000",
            "--set",
            "stages.0.until_steady=false",
        ])
        .args(["--set", "stages.1.cycles=0.5", "--set", "stages.1.dump_every=1000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let radius = 40.0 / std::f64::consts::PI.sqrt();
    let positions = dump_positions(&out);
    assert_eq!(positions.len(), 6400);
    for p in &positions {
        let rho = ((p[0] - 24.0).powi(2) + (p[1] - 24.0).powi(2)).sqrt();
        assert!(rho < radius, "a particle at ρ = {rho} is outside the cylinder");
    }
    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    let header: Vec<&str> = energy.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap_or_else(|| panic!("no column {name}"));
    let (base_z, side_dz) = (col("base_z"), col("side_dz"));
    for line in energy.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        assert_eq!(v[base_z], v[side_dz], "the side wall moves with the base");
    }
    let collisions = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    assert!(collisions.lines().any(|l| l.split(',').nth(3) == Some("side")), "no collision with the side wall named");
}

/// A walled box with planes at x = 0 and x = 6 (inward normals) keeps the bed inside it; a
/// plane `[[walls]]` entry at z = 2 facing down is a low ceiling: the lattice below it holds one
/// layer of 36 of the 60 particles, and the scenario is refused saying so.
#[test]
fn planes_bound_a_walled_box() {
    let dir = scratch("planes");
    let planes = "[[walls]]\nname = \"west\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\n\
                  [[walls]]\nname = \"east\"\nkind = \"plane\"\npoint = [6.0, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]\nmu = 0.1\n";
    let file = scenario(&dir, "box.toml", "periodic_x = false", &format!("[output]\ndump_every = 2000\n{planes}"));
    let out = dir.join("box");
    let o = run(&file, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    for p in dump_positions(&out) {
        assert!(p[0] > 0.0 && p[0] < 6.0, "x = {} outside the walled box", p[0]);
    }
    let low = "[[walls]]\nname = \"ceiling\"\nkind = \"plane\"\npoint = [0.0, 0.0, 2.0]\nnormal = [0.0, 0.0, -1.0]\n";
    let file = scenario(&dir, "low.toml", "", low);
    let o = run(&file, &dir.join("low"));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("particles.count = 60") && e.contains("only 36 of 60 particles fit"), "{e}");
}

/// A binary STL of two triangles written here.
fn square_stl(path: &Path, side: f32, drop_last_byte: bool) {
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&2u32.to_le_bytes());
    let triangles = [
        [[0.0, 0.0, 0.0], [side, 0.0, 0.0], [side, side, 0.0]],
        [[0.0, 0.0, 0.0], [side, side, 0.0], [0.0, side, 0.0]],
    ];
    for t in triangles {
        bytes.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0u8; 2]);
    }
    if drop_last_byte {
        bytes.pop();
    }
    std::fs::write(path, bytes).unwrap();
}

/// A mesh floor read from STL (relative to the scenario file, scaled and offset) holds the bed;
/// a truncated file is refused naming the file and the byte counts; a key of another kind and a
/// reserved name are refused naming the key.
#[test]
fn mesh_walls_from_stl_and_bad_entries() {
    let dir = scratch("mesh");
    square_stl(&dir.join("floor.stl"), 3.0, false);
    square_stl(&dir.join("cut.stl"), 3.0, true);
    let mesh = |file: &str| {
        format!(
            "[[walls]]\nname = \"floor\"\nkind = \"mesh\"\nfile = \"{file}\"\nscale = 2.0\noffset = [0.0, 0.0, 0.1]\n"
        )
    };
    let file = scenario(&dir, "mesh.toml", "", &mesh("floor.stl"));
    let o = run(&file, &dir.join("mesh"));
    assert!(o.status.success(), "{}", stderr(&o));

    let file = scenario(&dir, "cut.toml", "", &mesh("cut.stl"));
    let o = run(&file, &dir.join("cut"));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("walls.0.file") && e.contains("cut.stl") && e.contains("183"), "{e}");

    for (body, expected) in [
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\n", "walls.0.radius is required"),
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = -1.0\n", "walls.0.radius = -1"),
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\nnormal = [0.0, 0.0, 1.0]\n",
            "walls.0.normal belongs to kind = \"plane\"",
        ),
        (
            "name = \"base\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n",
            "walls.0.name = 'base'",
        ),
        ("name = \"tilted\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 0.0]\n", "walls.0.normal"),
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\nmu = -1.0\n", "walls.0"),
    ] {
        let file = scenario(&dir, "bad.toml", "", &format!("[[walls]]\n{body}"));
        let o = run(&file, &dir.join("bad"));
        assert!(!o.status.success(), "accepted: {body}");
        let e = stderr(&o);
        assert!(e.contains(expected), "{body}: {e}");
    }
}
