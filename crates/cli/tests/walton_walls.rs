//! `contact.model = "walton"` with `[[walls]]` through `dem run`: a shaken bed of hard spheres
//! inside a vertical cylinder, run event by event. At every dump each sphere is inside the
//! cylinder (its gap `R_c − R − ρ` to the wall, `ρ` its centre's distance from the axis,
//! computed here from the dump, not below −1e-10 d), and the sphere–wall collisions are rows
//! of `collisions.csv` with `j` the wall's name, obeying the particles' operator (`e_n` the
//! contact's restitution). Walls the event-driven engine does not take are refused by name.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-walton-walls-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const RESTITUTION: f64 = 0.9;
/// The cylinder: its axis through (6, 6), radius 5.5, in a 12 × 12 box.
const CENTRE: (f64, f64) = (6.0, 6.0);
const DRUM_RADIUS: f64 = 5.5;

/// The bed: 150 spheres of diameter 1 placed at random inside the cylinder `drum` (entry
/// `wall`, written as given), shaken for 20 cycles, a dump every 2000 steps.
fn scenario(dir: &Path, wall: &str) -> PathBuf {
    let path = dir.join("walton-walls.toml");
    let text = format!(
        r#"name = "walton-walls"
seed = 5
[particles]
count = 150
placement = "random"
[box]
lx = 12.0
ly = 12.0
[contact]
model = "walton"
restitution = {RESTITUTION}
mu = 0.4
kappa = 0.75
[contact.parameters]
tc = 3.1e-4
beta0 = 0.35
[lid]
height = 60.0
{wall}
[[stages]]
name = "shake"
dt_over_tc = 10
cycles = 20
energy_every = 2000
dump_every = 2000
[analysis]
collisions = true
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

const DRUM: &str = r#"[[walls]]
name = "drum"
kind = "cylinder"
center = [6.0, 6.0, 0.0]
radius = 5.5"#;

/// The particles of a dump: `(radius, x, y, z)`, read by the columns the header names.
fn dump_particles(text: &str) -> Vec<[f64; 4]> {
    let mut lines = text.lines();
    let header = lines.by_ref().find(|l| l.starts_with("ITEM: ATOMS")).expect("no ITEM: ATOMS");
    let columns: Vec<&str> = header.split_whitespace().skip(2).collect();
    let at = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    let (r, x, y, z) = (at("radius"), at("x"), at("y"), at("z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|s| s.parse().unwrap()).collect();
            [v[r], v[x], v[y], v[z]]
        })
        .collect()
}

#[test]
fn a_walton_bed_in_a_cylinder_stays_inside_and_collides_with_it() {
    let dir = scratch("drum");
    let out = dir.join("run");
    let o = dem().args(["run", "--quiet"]).arg(scenario(&dir, DRUM)).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["engine"], "event-driven");
    assert_eq!(summary["status"], "completed");

    let mut dumps: Vec<PathBuf> = std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    dumps.sort();
    assert!(dumps.len() >= 5, "{dumps:?}");
    let mut closest = f64::INFINITY;
    for path in &dumps {
        let particles = dump_particles(&std::fs::read_to_string(path).unwrap());
        assert_eq!(particles.len(), 150, "{}", path.display());
        for [r, x, y, _] in particles {
            let rho = ((x - CENTRE.0).powi(2) + (y - CENTRE.1).powi(2)).sqrt();
            let gap = DRUM_RADIUS - r - rho;
            assert!(gap >= -1e-10, "{}: a sphere at ({x}, {y}) overlaps the cylinder by {}", path.display(), -gap);
            closest = closest.min(gap);
        }
    }
    println!("{} dumps; the smallest gap to the cylinder {closest:e} d", dumps.len());

    let text = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,i,j,binary,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,tc,z"));
    let (mut drum, mut base, mut pairs) = (0, 0, 0);
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        match c[2] {
            "drum" => {
                drum += 1;
                // The particles' operator, along the cylinder's normal: e_n as given (elastic
                // under TC).
                let e_n: f64 = c[11].parse().unwrap();
                let expected = if c[13] == "true" { 1.0 } else { RESTITUTION };
                assert!((e_n - expected).abs() < 1e-9, "{line}");
            }
            "base" => base += 1,
            "lid" => {}
            other => {
                assert!(other.parse::<u64>().is_ok(), "{line}: j = {other}");
                pairs += 1;
            }
        }
    }
    println!("collisions: {drum} with the drum, {base} with the base, {pairs} pairs");
    assert!(drum > 100 && base > 100 && pairs > 100, "drum {drum}, base {base}, pairs {pairs}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A box closed along x (`box.periodic_x = false`) by two planes at its faces, as the soft run
/// closes one: `left` of the particles' law at x = 0, `right` smooth and elastic at x = 12.
/// No sphere crosses either at the dumps (whose box is marked open along x), both are hit, and
/// the smooth one's rows are elastic (e_n = 1).
#[test]
fn a_box_closed_along_x_by_two_planes_holds_the_bed() {
    let dir = scratch("closed");
    let out = dir.join("run");
    let walls = "[[walls]]\nname = \"left\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\n\
                 [[walls]]\nname = \"right\"\nkind = \"plane\"\npoint = [12.0, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]\n\
                 law = \"smooth\"";
    let file = scenario(&dir, walls);
    let text = std::fs::read_to_string(&file).unwrap().replace("ly = 12.0", "ly = 12.0\nperiodic_x = false");
    std::fs::write(&file, text).unwrap();
    let o = dem().args(["run", "--quiet"]).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut dumps = 0;
    for entry in std::fs::read_dir(out.join("dumps")).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        assert!(text.contains("ITEM: BOX BOUNDS ff pp ff"), "{}", &text[..200]);
        for [r, x, _, _] in dump_particles(&text) {
            assert!(x - r >= -1e-10 && 12.0 - x - r >= -1e-10, "a sphere at x = {x} crossed a face");
        }
        dumps += 1;
    }
    assert!(dumps >= 5);
    let (mut left, mut right) = (0, 0);
    for line in std::fs::read_to_string(out.join("collisions.csv")).unwrap().lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let e_n: f64 = c[11].parse().unwrap();
        match c[2] {
            "left" => left += 1,
            "right" => {
                right += 1;
                assert!((e_n - 1.0).abs() < 1e-9, "{line}");
            }
            _ => {}
        }
    }
    println!("collisions: {left} with the left face, {right} with the right");
    assert!(left > 20 && right > 20, "left {left}, right {right}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A mesh wall and an inelastic smooth wall are refused before anything is written, naming
/// the entry.
#[test]
fn walls_the_event_driven_engine_does_not_take_are_refused() {
    let dir = scratch("refused");
    let stl = dir.join("floor.stl");
    std::fs::write(
        &stl,
        "solid floor\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 12 0 0\nvertex 0 12 0\nendloop\nendfacet\nendsolid floor\n",
    )
    .unwrap();
    let mesh = format!("[[walls]]\nname = \"floor\"\nkind = \"mesh\"\nfile = \"{}\"", stl.display());
    let smooth = "[[walls]]\nname = \"ramp\"\nkind = \"plane\"\npoint = [0.5, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.2]\nlaw = \"smooth\"\nrestitution = 0.5";
    for (wall, expected) in
        [(mesh.as_str(), "does not take [[walls]] of kind = \"mesh\" (walls.0, 'floor'"), (smooth, "walls.0 ('ramp')")]
    {
        let out = dir.join("run");
        let o = dem().args(["run", "--quiet"]).arg(scenario(&dir, wall)).arg("--out").arg(&out).output().unwrap();
        assert!(!o.status.success());
        assert!(stderr(&o).contains(expected), "{}", stderr(&o));
        assert!(!out.join("energy.csv").exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
