//! The CSV tables that `dem run` writes during a run and `dem analyze` writes after it:
//! `profiles.csv`, `distributions.csv` and `collisions.csv`, with their headers. Numbers are
//! written with Rust's shortest round-trip formatting (`{}` of an `f64`), so that a table read
//! back gives the same `f64`s.

use dem_analysis::distributions::VelocityDistributions;
use dem_analysis::posthoc::{Body, CollisionRecord};
use dem_analysis::profiles::ProfileBin;
use std::fmt::Write as _;

/// Volume fraction below which the bed counts as dilute, for the default `ke_height`.
pub const DILUTE_PHI: f64 = 0.01;

/// Histogram half-range of every component of V and Ω in `distributions.csv`.
pub const DISTRIBUTION_RANGE: f64 = 5.0;

/// Histogram bins of every component in `distributions.csv`.
pub const DISTRIBUTION_BINS: usize = 100;

fn fmt_f(v: f64) -> String {
    format!("{v}")
}

/// Header of `profiles.csv`.
pub const PROFILES_HEADER: &str = "h,n,n_err,phi,phi_err,T,T_err,T_R,T_R_err,sigma_xx,sigma_xx_err,sigma_yy,sigma_yy_err,\
sigma_zz,sigma_zz_err,sigma_zz_paper,sigma_zz_paper_err,p,p_err,p_paper,p_paper_err,weight_above,weight_above_err";

/// `profiles.csv` for `bins`.
pub fn profiles_csv(bins: &[ProfileBin]) -> String {
    let mut s = format!("{PROFILES_HEADER}\n");
    for b in bins {
        let v = [
            b.height,
            b.mean_count,
            b.mean_count_err,
            b.volume_fraction,
            b.volume_fraction_err,
            b.temperature,
            b.temperature_err,
            b.rotational_temperature,
            b.rotational_temperature_err,
            b.sigma_xx,
            b.sigma_xx_err,
            b.sigma_yy,
            b.sigma_yy_err,
            b.sigma_zz,
            b.sigma_zz_err,
            b.sigma_zz_paper,
            b.sigma_zz_paper_err,
            b.pressure,
            b.pressure_err,
            b.pressure_paper,
            b.pressure_paper_err,
            b.weight_above,
            b.weight_above_err,
        ];
        s.push_str(&v.iter().map(|x| fmt_f(*x)).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s
}

/// Quantity names of `distributions.csv`.
pub const DISTRIBUTION_QUANTITIES: [&str; 6] = ["vx", "vy", "vz", "omegax", "omegay", "omegaz"];

/// `distributions.csv` for `d`.
pub fn distributions_csv(d: &VelocityDistributions) -> String {
    let mut s = String::from("quantity,bin_center,density\n");
    for (name, h) in DISTRIBUTION_QUANTITIES.iter().zip(d.translational.iter().chain(d.rotational.iter())) {
        for (c, p) in h.centres().iter().zip(h.density()) {
            let _ = writeln!(s, "{name},{c},{p}");
        }
    }
    s
}

/// Header of `collisions.csv`. The columns are a contract: new ones are appended, none is
/// renamed or moved. `z` (length, lab frame) is the height of the contact point at the
/// pre-collision sample ([`CollisionRecord::contact_z`]): for a pair, `R_i − δ/2` from the
/// centre of `i` along the normal (δ the overlap, negative before touching); for a wall, the
/// particle's centre minus its radius towards the wall.
pub const COLLISIONS_HEADER: &str =
    "step_begin,step_end,i,j,binary,overlap_seen,v_n,v_s,v_s_post,beta,psi1,psi2,x,e_n_measured,regime,z";

fn body_name(b: &Body, wall_names: &[String]) -> String {
    match b {
        Body::Particle(id) => id.to_string(),
        Body::Wall(w) => w.label(wall_names),
    }
}

/// One row of `collisions.csv` (ending in a newline) for `r`, with the name of its regime
/// (`unclassified` when there is none, `enduring` for an in-run contact that outlasted the
/// force-history bound). The wall, if any, is named in `j`: `base`, `lid` or its scenario name
/// (`wall_names`, the engine's walls by index).
pub fn collision_row(r: &CollisionRecord, regime: &str, wall_names: &[String]) -> String {
    // The wall is named in `j` (the detectors keep it as body i).
    let (i, j) = match r.i {
        Body::Wall(_) => (body_name(&r.j, wall_names), body_name(&r.i, wall_names)),
        Body::Particle(_) => (body_name(&r.i, wall_names), body_name(&r.j, wall_names)),
    };
    let q = &r.quantities;
    let mut s = String::with_capacity(200);
    let _ = writeln!(
        s,
        "{},{},{i},{j},{},{},{},{},{},{},{},{},{},{},{},{}",
        r.step_begin,
        r.step_end,
        r.binary,
        r.overlap_seen,
        q.v_n,
        q.v_s,
        q.v_s_post,
        q.beta,
        q.psi1,
        q.psi2,
        q.x,
        q.e_n_measured,
        regime,
        r.contact_z
    );
    s
}
