//! Coordination numbers (seed Appendix A items 1–2; docs/physics.md §7.3), and the pair search
//! shared with [`crate::posthoc`].
//!
//! `CN_i` is the number of particles `j` with `|r_ij| < R_i + R_j` (strictly; for equal
//! spheres `|r_ij| < d`), with minimum-image separations in the periodic `x`, `y`. Contacts
//! with the base or the lid (centre closer to the plane than `R_i`) are counted apart,
//! only when the planes are given. [`CoordinationStatistics`] averages over samples: the mean
//! CN over particles and samples, and the seed's histogram of "colliding particles",
//! `P(CN = k)` over the particle samples with `CN ≥ 1`.

use dem_core::{Particle, Vec3};

/// The periodic cross-section (length); a non-finite length means that axis is not periodic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicXY {
    /// Period along x.
    pub lx: f64,
    /// Period along y.
    pub ly: f64,
}

impl PeriodicXY {
    /// Minimum-image separation `x_j − x_i`.
    #[inline]
    pub fn separation(&self, xi: &Vec3, xj: &Vec3) -> Vec3 {
        let mut r = xj - xi;
        if self.lx.is_finite() {
            r.x -= self.lx * (r.x / self.lx).round();
        }
        if self.ly.is_finite() {
            r.y -= self.ly * (r.y / self.ly).round();
        }
        r
    }
}

/// Calls `f(i, j, r_ij)` once for every unordered pair `i < j` (indices into `particles`)
/// with `|r_ij| < (R_i + R_j)(1 + shell)`, `r_ij` the minimum-image `x_j − x_i`. Uses a cell
/// grid when the box holds at least three cells across in x and y, else all pairs.
pub fn for_each_pair_within(
    particles: &[Particle],
    periodic: PeriodicXY,
    shell: f64,
    mut f: impl FnMut(usize, usize, Vec3),
) {
    let n = particles.len();
    let r_max = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    let cell = 2.0 * r_max * (1.0 + shell);
    let mut visit = |i: usize, j: usize| {
        let (a, b) = (&particles[i], &particles[j]);
        let r = periodic.separation(&a.position, &b.position);
        let reach = (a.radius + b.radius) * (1.0 + shell);
        if r.norm_squared() < reach * reach {
            f(i.min(j), i.max(j), if i < j { r } else { -r });
        }
    };
    let finite = periodic.lx.is_finite() && periodic.ly.is_finite() && cell > 0.0 && cell.is_finite();
    let (nx, ny) = if finite { ((periodic.lx / cell) as usize, (periodic.ly / cell) as usize) } else { (0, 0) };
    let (z_min, z_max) = particles
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.position.z), hi.max(p.position.z)));
    // A tall, dilute bed (a few particles near a lid far up) would need far more layers of
    // cells than particles: the layers are then made taller than a cell, which only adds
    // candidates. (All pairs instead cost O(N²): 94 % of a paper-bed run sampling every 200
    // steps.)
    let cells_xy = nx.saturating_mul(ny);
    let layer_cap = ((4 * n + 64) / cells_xy.max(1)).max(1);
    let extent = z_max - z_min;
    let layer = if finite && n > 0 { cell.max(extent / layer_cap as f64) } else { cell };
    let nz = if finite && n > 0 && layer.is_finite() { (extent / layer) as usize + 1 } else { 0 };
    if n < 32 || nx < 3 || ny < 3 || nz == 0 || cells_xy > 4 * n + 64 {
        for i in 0..n {
            for j in i + 1..n {
                visit(i, j);
            }
        }
        return;
    }
    // Counting sort of the particles by cell.
    let cell_of = |p: &Particle| {
        let cx = ((p.position.x.rem_euclid(periodic.lx) / periodic.lx) * nx as f64) as usize;
        let cy = ((p.position.y.rem_euclid(periodic.ly) / periodic.ly) * ny as f64) as usize;
        let cz = ((p.position.z - z_min) / layer) as usize;
        (cx.min(nx - 1), cy.min(ny - 1), cz.min(nz - 1))
    };
    let index = |(x, y, z): (usize, usize, usize)| (z * ny + y) * nx + x;
    let cells = nx * ny * nz;
    let mut start = vec![0usize; cells + 1];
    let keys: Vec<(usize, usize, usize)> = particles.iter().map(cell_of).collect();
    for &k in &keys {
        start[index(k) + 1] += 1;
    }
    for c in 0..cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut order = vec![0usize; n];
    for (i, &k) in keys.iter().enumerate() {
        let c = index(k);
        order[fill[c]] = i;
        fill[c] += 1;
    }
    for (i, &(cx, cy, cz)) in keys.iter().enumerate() {
        for dz in -1i64..=1 {
            let z = cz as i64 + dz;
            if z < 0 || z >= nz as i64 {
                continue;
            }
            for dy in -1i64..=1 {
                let y = (cy as i64 + dy).rem_euclid(ny as i64) as usize;
                for dx in -1i64..=1 {
                    let x = (cx as i64 + dx).rem_euclid(nx as i64) as usize;
                    let c = index((x, y, z as usize));
                    for &j in &order[start[c]..start[c + 1]] {
                        if j > i {
                            visit(i, j);
                        }
                    }
                }
            }
        }
    }
}

/// Where the walls are, for wall contacts (lab-frame heights, length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoordinationOptions {
    /// The periodic cross-section.
    pub periodic: PeriodicXY,
    /// Height of the base plane, if base contacts are to be counted.
    pub base: Option<f64>,
    /// Height of the lid plane, if lid contacts are to be counted.
    pub lid: Option<f64>,
}

/// Coordination numbers of one configuration, in the order of the particles given.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Coordination {
    /// Particle–particle contacts of each particle.
    pub particle: Vec<u32>,
    /// Wall contacts of each particle (zeros when no wall was given).
    pub wall: Vec<u32>,
}

/// Coordination numbers of `particles` (see the module documentation).
pub fn coordination_numbers(particles: &[Particle], options: &CoordinationOptions) -> Coordination {
    let mut cn = vec![0u32; particles.len()];
    for_each_pair_within(particles, options.periodic, 0.0, |i, j, _| {
        cn[i] += 1;
        cn[j] += 1;
    });
    let wall = particles
        .iter()
        .map(|p| {
            let base = options.base.is_some_and(|z| p.position.z - z < p.radius) as u32;
            let lid = options.lid.is_some_and(|z| z - p.position.z < p.radius) as u32;
            base + lid
        })
        .collect();
    Coordination { particle: cn, wall }
}

/// Coordination statistics over samples.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoordinationStatistics {
    include_walls: bool,
    samples: u64,
    particle_samples: u64,
    total: u64,
    /// `counts[k]`: particle samples with CN = k.
    counts: Vec<u64>,
}

impl CoordinationStatistics {
    /// Empty statistics; with `include_walls` a wall contact counts towards CN.
    pub fn new(include_walls: bool) -> Self {
        Self { include_walls, ..Default::default() }
    }

    /// Adds one configuration's coordination numbers.
    pub fn add(&mut self, c: &Coordination) {
        self.samples += 1;
        for (i, &n) in c.particle.iter().enumerate() {
            let k = n + if self.include_walls { c.wall.get(i).copied().unwrap_or(0) } else { 0 };
            let k = k as usize;
            if self.counts.len() <= k {
                self.counts.resize(k + 1, 0);
            }
            self.counts[k] += 1;
            self.total += k as u64;
            self.particle_samples += 1;
        }
    }

    /// Number of configurations added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Mean CN over particles and samples (`NaN` when empty).
    pub fn mean(&self) -> f64 {
        self.total as f64 / self.particle_samples as f64
    }

    /// `P(CN = k)` over the particle samples with CN ≥ 1 (entry `k`; entry 0 is 0): the
    /// seed's "colliding particles" histogram, summing to 1.
    pub fn colliding_distribution(&self) -> Vec<f64> {
        let colliding: u64 = self.counts.iter().skip(1).sum();
        (0..self.counts.len())
            .map(|k| if k == 0 || colliding == 0 { 0.0 } else { self.counts[k] as f64 / colliding as f64 })
            .collect()
    }

    /// Mean number of particles with CN = k per configuration (entry `k`): the histogram
    /// "normalised by the number of samples".
    pub fn per_sample_counts(&self) -> Vec<f64> {
        self.counts.iter().map(|&c| c as f64 / self.samples as f64).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(id: u64, x: f64, y: f64, z: f64) -> Particle {
        Particle::solid_sphere(id, Vec3::new(x, y, z), Vec3::zeros(), 0.5, 1.0)
    }

    /// Hand-built: a chain 0–1–2 along x with gaps just below and above d, a pair across the
    /// periodic x boundary, an isolated particle, one on the base.
    #[test]
    fn hand_built_configuration() {
        let ps = [
            at(0, 2.0, 2.0, 3.0),
            at(1, 2.999, 2.0, 3.0), // 0.999 from 0: contact
            at(2, 3.998, 2.0, 3.0), // 0.999 from 1: contact; 1.998 from 0
            at(3, 5.0, 2.0, 3.0),   // 1.002 from 2: no contact
            at(4, 0.2, 7.0, 3.0),   // across x = 0 from 5: |r| = 0.2 + 0.7 = 0.9
            at(5, 9.3, 7.0, 3.0),
            at(6, 5.0, 5.0, 0.4), // base at 0: 0.4 < R
            at(7, 5.0, 9.0, 3.0), // alone
        ];
        let options = CoordinationOptions { periodic: PeriodicXY { lx: 10.0, ly: 10.0 }, base: Some(0.0), lid: None };
        let c = coordination_numbers(&ps, &options);
        assert_eq!(c.particle, vec![1, 2, 1, 0, 1, 1, 0, 0]);
        assert_eq!(c.wall, vec![0, 0, 0, 0, 0, 0, 1, 0]);
        let mut stats = CoordinationStatistics::new(false);
        stats.add(&c);
        stats.add(&c);
        assert!((stats.mean() - 6.0 / 8.0).abs() < 1e-15);
        // Colliding particles: four with CN = 1 (0, 2, 4, 5), one with CN = 2 (1).
        assert_eq!(stats.colliding_distribution(), vec![0.0, 4.0 / 5.0, 1.0 / 5.0]);
        assert_eq!(stats.per_sample_counts(), vec![3.0, 4.0, 1.0]);
        let mut with_walls = CoordinationStatistics::new(true);
        with_walls.add(&c);
        assert!((with_walls.mean() - 7.0 / 8.0).abs() < 1e-15);
    }

    /// The cell grid against all pairs on a random dense configuration, and on a tall one
    /// (a dense layer and a few particles up to 1000 d, whose grid has merged layers).
    #[test]
    fn cell_grid_matches_brute_force() {
        for tall in [false, true] {
            let mut rng = dem_core::Rng::seed_from(1);
            let periodic = PeriodicXY { lx: 8.0, ly: 6.0 };
            let ps: Vec<Particle> = (0..400)
                .map(|i| {
                    let z = if tall && i % 20 == 0 { 1000.0 * rng.uniform() } else { 4.0 * rng.uniform() };
                    at(i, 8.0 * rng.uniform() - 0.5, 6.0 * rng.uniform(), z)
                })
                .collect();
            check_grid(&ps, periodic);
        }
    }

    fn check_grid(ps: &[Particle], periodic: PeriodicXY) {
        let mut grid = Vec::new();
        for_each_pair_within(ps, periodic, 0.01, |i, j, r| grid.push((i, j, r)));
        let mut brute = Vec::new();
        for i in 0..ps.len() {
            for j in i + 1..ps.len() {
                let r = periodic.separation(&ps[i].position, &ps[j].position);
                if r.norm() < 1.01 {
                    brute.push((i, j, r));
                }
            }
        }
        grid.sort_by_key(|a| (a.0, a.1));
        assert!(brute.len() > 100);
        assert_eq!(grid.len(), brute.len());
        for (g, b) in grid.iter().zip(&brute) {
            assert_eq!((g.0, g.1), (b.0, b.1));
            assert!((g.2 - b.2).norm() < 1e-12);
        }
    }
}
