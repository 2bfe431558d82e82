//! The fitted hard-sphere operator's tables for the paper's LSD contact (k_n = 1e8, e_n =
//! 0.95, μ = 0.5) at κ = 2/7 and 3/4, pair and wall, and for a Hertz–Mindlin wall contact of
//! glass-like moduli: the wall time of each default fit (41 X nodes from 1e-2 to 1e2, the
//! head-on e_n) and every fifth β(X).
//!
//! `cargo run --release -p dem-core --example fit_report`

use dem_contact::{ElasticMaterial, HertzMindlinParameters, LsdParameters};
use dem_core::collision::Target;
use dem_core::fit::{FitOptions, fit_tables};

fn main() {
    let (mu, e) = (0.5, 0.95);
    for kappa in [2.0 / 7.0, 0.75] {
        let model = LsdParameters { stiffness_ratio: kappa, ..LsdParameters::paper() }.build().expect("paper's LSD");
        for (name, target) in [("pair", Target::sphere_at_rest(0.5, 1.0)), ("wall", Target::Wall)] {
            let start = std::time::Instant::now();
            let tables = fit_tables(&model, target, mu, kappa, e, &FitOptions::default()).expect("the fit runs");
            println!(
                "LSD kappa = {kappa:.4}, {name}: {:.3} s, e_n {:?}",
                start.elapsed().as_secs_f64(),
                tables.restitution
            );
            for k in (0..tables.x.len()).step_by(5) {
                println!("  X = {:9.4}  beta = {:+.5}", tables.x[k], tables.beta[k]);
            }
        }
    }
    let glass = ElasticMaterial { youngs_modulus: 6.0e9, poisson_ratio: 0.25 };
    let hertz = HertzMindlinParameters::from_materials(glass, glass, e, mu).build().expect("Hertz-Mindlin");
    let start = std::time::Instant::now();
    let tables = fit_tables(&hertz, Target::Wall, mu, 0.75, e, &FitOptions::default()).expect("the fit runs");
    println!("Hertz-Mindlin, wall: {:.3} s, e_n {:?}", start.elapsed().as_secs_f64(), tables.restitution);
}
