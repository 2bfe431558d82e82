//! Reproducible initial states.

use crate::Vec3;
use crate::domain::PeriodicBox;
use crate::particle::Particle;
use crate::rng::Rng;

/// How to place a bed of particles on a square lattice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeBed {
    /// Number of particles.
    pub count: usize,
    /// Mean diameter `d` (length).
    pub diameter: f64,
    /// Relative half-width of the uniform diameter distribution: diameters lie in
    /// `[d(1 − p), d(1 + p)]` (dimensionless, 0 for a monodisperse bed).
    pub polydispersity: f64,
    /// Material density (mass per length³). `6/π` gives `m = 1` for `d = 1`.
    pub density: f64,
    /// Height of the lowest layer's centres (length).
    pub bottom: f64,
    /// Highest allowed centre height (length), e.g. the lid minus a diameter.
    pub top: f64,
    /// Vertical layer spacing in largest diameters (the LAMMPS deck uses 1.5).
    pub layer_spacing: f64,
    /// Standard deviation of each Gaussian velocity component (length/time); the mean
    /// momentum is removed afterwards.
    pub velocity_spread: f64,
}

/// Errors in building an initial state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// The bed does not fit below `top`.
    #[error(
        "{count} particles need {layers} layers of {per_layer} up to z = {needed:.3}, above the highest allowed centre z = {top:.3}: enlarge the box or raise the lid"
    )]
    DoesNotFit {
        /// Particles requested.
        count: usize,
        /// Layers needed.
        layers: usize,
        /// Particles per layer.
        per_layer: usize,
        /// Height the top layer would need (length).
        needed: f64,
        /// Highest allowed height (length).
        top: f64,
    },
    /// The sites inside a container ran out below `top` ([`LatticeBed::place_within`]).
    #[error(
        "only {placed} of {count} particles fit on the lattice inside the walls below the highest allowed centre z = {top:.3}: widen the container, raise the lid or lower particles.count"
    )]
    ContainerFull {
        /// Particles asked for.
        count: usize,
        /// Sites found inside the walls below `top`.
        placed: usize,
        /// Highest allowed centre height (length).
        top: f64,
    },
    /// Random sequential insertion found no free place for a particle in its attempts.
    #[error(
        "random insertion placed {placed} of {count} particles: {attempts} random positions for the next all overlapped a particle or a wall; lower particles.count or raise particles.random_height"
    )]
    InsertionFailed {
        /// Particles asked for.
        count: usize,
        /// Particles placed.
        placed: usize,
        /// Attempts made for the one that failed.
        attempts: usize,
    },
    /// The box holds more lattice sites per layer than can be counted.
    #[error("a {lx} x {ly} box holds too many sites of diameter {diameter} per layer to count")]
    BoxTooLarge {
        /// Largest diameter.
        diameter: f64,
        /// Box side x.
        lx: f64,
        /// Box side y.
        ly: f64,
    },
    /// A particle is wider than the box.
    #[error("a particle of diameter {diameter} does not fit in a {lx} x {ly} box")]
    BoxTooSmall {
        /// Largest diameter.
        diameter: f64,
        /// Box side x.
        lx: f64,
        /// Box side y.
        ly: f64,
    },
}

impl LatticeBed {
    /// Places the particles: diameters drawn first, then a square lattice with in-layer
    /// spacing `L/floor(L/d_max) ≥ d_max`, layers `layer_spacing·d_max` apart from `bottom`
    /// upward, then Gaussian velocities with zero total momentum. No two particles overlap.
    /// The same `rng` state gives the same bed.
    pub fn place(&self, domain: &PeriodicBox, rng: &mut Rng) -> Result<Vec<Particle>, PlacementError> {
        self.place_within(domain, rng, |_, _| true)
    }

    /// [`LatticeBed::place`] inside a container: the lattice sites are taken in order (layer
    /// by layer, row by row) and a site is used only if `inside(centre, R_max)` holds for it
    /// (for example every boundary's [`crate::Boundary::contains`]: the lattice clipped to a
    /// cylinder). With every site inside, this is `place` exactly. Fails with
    /// [`PlacementError::ContainerFull`] when the sites inside run out below `top`, or at a
    /// layer wholly outside above layers with sites inside (the container is taken to be
    /// closed above there: one that narrows and widens again, an hourglass, is not filled
    /// above its waist), and with [`PlacementError::DoesNotFit`] when no site was outside.
    pub fn place_within(
        &self,
        domain: &PeriodicBox,
        rng: &mut Rng,
        inside: impl Fn(&Vec3, f64) -> bool,
    ) -> Result<Vec<Particle>, PlacementError> {
        let diameters = self.draw_diameters(rng);
        let d_max = diameters.iter().copied().fold(self.diameter, f64::max);
        let nx = (domain.lx / d_max + 1e-9).floor() as usize;
        let ny = (domain.ly / d_max + 1e-9).floor() as usize;
        if nx == 0 || ny == 0 {
            return Err(PlacementError::BoxTooSmall { diameter: d_max, lx: domain.lx, ly: domain.ly });
        }
        let (sx, sy) = (domain.lx / nx as f64, domain.ly / ny as f64);
        let Some(per_layer) = nx.checked_mul(ny) else {
            return Err(PlacementError::BoxTooLarge { diameter: d_max, lx: domain.lx, ly: domain.ly });
        };
        let dz = self.layer_spacing.max(1.0) * d_max;
        // Sites in order; those outside the container are skipped.
        let mut sites = Vec::with_capacity(self.count);
        // `rejected`: some site was outside the container.
        let (mut layer, mut rejected) = (0usize, false);
        while sites.len() < self.count {
            let z = self.bottom + layer as f64 * dz;
            if z > self.top {
                if rejected {
                    return Err(PlacementError::ContainerFull {
                        count: self.count,
                        placed: sites.len(),
                        top: self.top,
                    });
                }
                // The layers the count needs (as `place` has always reported them).
                let layers = self.count.div_ceil(per_layer);
                let needed = self.bottom + layers.saturating_sub(1) as f64 * dz;
                return Err(PlacementError::DoesNotFit { count: self.count, layers, per_layer, needed, top: self.top });
            }
            let mut inside_layer = 0usize;
            for in_layer in 0..per_layer {
                let site = Vec3::new((in_layer % nx) as f64 * sx + 0.5 * sx, (in_layer / nx) as f64 * sy + 0.5 * sy, z);
                if inside(&site, 0.5 * d_max) {
                    inside_layer += 1;
                    if sites.len() < self.count {
                        sites.push(site);
                    }
                } else {
                    rejected = true;
                }
            }
            // A layer wholly outside above one with sites inside: the container is full (the
            // layers above are outside too for a container closed above).
            if inside_layer == 0 && !sites.is_empty() && sites.len() < self.count {
                return Err(PlacementError::ContainerFull { count: self.count, placed: sites.len(), top: z });
            }
            layer += 1;
        }
        Ok(self.particles_at(&diameters, sites, rng))
    }

    /// The bed's diameters, drawn in order (uniform within ±polydispersity of the mean).
    fn draw_diameters(&self, rng: &mut Rng) -> Vec<f64> {
        (0..self.count).map(|_| self.diameter * (1.0 + self.polydispersity * (2.0 * rng.uniform() - 1.0))).collect()
    }

    /// Particles of `diameters` (ids in order) at `positions`, with Gaussian velocities of
    /// spread `velocity_spread` drawn in order and the mean (mass-weighted) velocity removed.
    fn particles_at(&self, diameters: &[f64], positions: Vec<Vec3>, rng: &mut Rng) -> Vec<Particle> {
        let mut particles = Vec::with_capacity(self.count);
        for (k, (&d, position)) in diameters.iter().zip(positions).enumerate() {
            let velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * self.velocity_spread;
            let mass = self.density * std::f64::consts::PI * d * d * d / 6.0;
            particles.push(Particle::solid_sphere(k as u64, position, velocity, 0.5 * d, mass));
        }
        let total_mass: f64 = particles.iter().map(Particle::mass).sum();
        if total_mass > 0.0 {
            let momentum: Vec3 = particles.iter().map(|p| p.velocity * p.mass()).sum();
            let mean = momentum / total_mass;
            for p in &mut particles {
                p.velocity -= mean;
            }
        }
        particles
    }
}

/// Attempts per particle of [`LatticeBed::place_random`] before it gives up.
pub const INSERTION_ATTEMPTS: usize = 100_000;

impl LatticeBed {
    /// Random sequential insertion: the diameters drawn as [`LatticeBed::place`] draws them,
    /// then each particle in turn at a uniformly random centre in `[0, lx) × [0, ly) × [bottom,
    /// bottom + height]` (`height` capped at `top − bottom`), kept if `inside(centre, R)` (the
    /// container: every boundary's [`crate::Boundary::contains`]) and it overlaps no particle
    /// placed before it (nearest images on periodic axes), else drawn again, at most
    /// [`INSERTION_ATTEMPTS`] times; then Gaussian velocities with zero total momentum. The same
    /// `rng` state gives the same bed. Random packings jam near a solid fraction of 0.38, so ask
    /// for a region at most half full.
    pub fn place_random(
        &self,
        domain: &PeriodicBox,
        rng: &mut Rng,
        inside: impl Fn(&Vec3, f64) -> bool,
        height: f64,
    ) -> Result<Vec<Particle>, PlacementError> {
        let diameters = self.draw_diameters(rng);
        let d_max = diameters.iter().copied().fold(self.diameter, f64::max);
        if d_max > domain.lx || d_max > domain.ly {
            return Err(PlacementError::BoxTooSmall { diameter: d_max, lx: domain.lx, ly: domain.ly });
        }
        let height = height.min(self.top - self.bottom).max(0.0);
        // A cell grid of side d_max over the region (cells hold indices of placed particles):
        // candidates are tested against the 27 cells around theirs.
        let cells = |length: f64| ((length / d_max).floor() as usize).max(1);
        let (nx, ny, nz) = (cells(domain.lx), cells(domain.ly), cells(height.max(d_max)));
        let cell_of = |p: &Vec3| {
            let ix = ((p.x / domain.lx * nx as f64) as usize).min(nx - 1);
            let iy = ((p.y / domain.ly * ny as f64) as usize).min(ny - 1);
            let iz = (((p.z - self.bottom) / height.max(d_max) * nz as f64).max(0.0) as usize).min(nz - 1);
            (ix, iy, iz)
        };
        let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * ny * nz];
        let mut placed: Vec<(Vec3, f64)> = Vec::with_capacity(self.count);
        for &d in &diameters {
            let radius = 0.5 * d;
            let mut attempts = 0;
            let centre = loop {
                if attempts == INSERTION_ATTEMPTS {
                    return Err(PlacementError::InsertionFailed { count: self.count, placed: placed.len(), attempts });
                }
                attempts += 1;
                let c = Vec3::new(
                    rng.uniform() * domain.lx,
                    rng.uniform() * domain.ly,
                    self.bottom + rng.uniform() * height,
                );
                if !inside(&c, radius) {
                    continue;
                }
                let (ix, iy, iz) = cell_of(&c);
                let neighbour_cells = |i: usize, n: usize, periodic: bool| {
                    let mut v = [i; 3];
                    let mut len = 1;
                    for j in [i as isize - 1, i as isize + 1] {
                        let j = if periodic { j.rem_euclid(n as isize) } else { j };
                        if (0..n as isize).contains(&j) && !v[..len].contains(&(j as usize)) {
                            v[len] = j as usize;
                            len += 1;
                        }
                    }
                    (v, len)
                };
                let ((xs, nxs), (ys, nys), (zs, nzs)) = (
                    neighbour_cells(ix, nx, domain.periodic_x()),
                    neighbour_cells(iy, ny, domain.periodic_y()),
                    neighbour_cells(iz, nz, false),
                );
                let free = xs[..nxs].iter().all(|&x| {
                    ys[..nys].iter().all(|&y| {
                        zs[..nzs].iter().all(|&z| {
                            grid[(z * ny + y) * nx + x].iter().all(|&k| {
                                let (other, r) = placed[k];
                                domain.separation_any(&c, &other).norm() >= radius + r
                            })
                        })
                    })
                });
                if free {
                    break c;
                }
            };
            let (ix, iy, iz) = cell_of(&centre);
            grid[(iz * ny + iy) * nx + ix].push(placed.len());
            placed.push((centre, radius));
        }
        Ok(self.particles_at(&diameters, placed.into_iter().map(|(c, _)| c).collect(), rng))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bed(count: usize, poly: f64) -> LatticeBed {
        LatticeBed {
            count,
            diameter: 1.0,
            polydispersity: poly,
            density: 6.0 / std::f64::consts::PI,
            bottom: 0.75,
            top: 999.0,
            layer_spacing: 1.5,
            velocity_spread: 1.0,
        }
    }

    #[test]
    fn paper_bed_is_four_layers_without_overlap() {
        let domain = PeriodicBox::new(40.0, 40.0);
        let ps = bed(6400, 0.0).place(&domain, &mut Rng::seed_from(1)).unwrap();
        assert_eq!(ps.len(), 6400);
        let zs: std::collections::BTreeSet<u64> = ps.iter().map(|p| (p.position.z * 1000.0) as u64).collect();
        assert_eq!(zs.len(), 4);
        assert!((ps[0].mass() - 1.0).abs() < 1e-12);
        let momentum: Vec3 = ps.iter().map(|p| p.velocity * p.mass()).sum();
        assert!(momentum.norm() < 1e-9);
        let pairs = crate::neighbour::brute_force_pairs(&ps, &domain, 0.0);
        assert!(pairs.is_empty(), "overlapping pairs {:?}", &pairs[..pairs.len().min(3)]);
    }

    #[test]
    fn polydisperse_does_not_overlap_and_is_reproducible() {
        let domain = PeriodicBox::new(10.0, 10.0);
        let a = bed(500, 0.2).place(&domain, &mut Rng::seed_from(3)).unwrap();
        let b = bed(500, 0.2).place(&domain, &mut Rng::seed_from(3)).unwrap();
        assert_eq!(a, b);
        assert!(crate::neighbour::brute_force_pairs(&a, &domain, 0.0).is_empty());
        assert!(a.iter().any(|p| p.radius > 0.55));
    }

    #[test]
    fn refuses_too_many() {
        let domain = PeriodicBox::new(4.0, 4.0);
        let mut b = bed(1000, 0.0);
        b.top = 10.0;
        let err = b.place(&domain, &mut Rng::seed_from(3)).unwrap_err();
        assert!(err.to_string().contains("1000 particles"), "{err}");
    }

    /// The lattice clipped to a cylinder of radius 5 about (6, 6): every centre at least a
    /// radius inside, the sites taken in order, and the open box's bed when everything is inside.
    #[test]
    fn lattice_clipped_to_a_cylinder() {
        let domain = PeriodicBox::with_periodicity(12.0, 12.0, false, false);
        let inside = |c: &Vec3, r: f64| ((c.x - 6.0).powi(2) + (c.y - 6.0).powi(2)).sqrt() <= 5.0 - r;
        let ps = bed(200, 0.0).place_within(&domain, &mut Rng::seed_from(3), inside).unwrap();
        assert_eq!(ps.len(), 200);
        for p in &ps {
            assert!(inside(&p.position, 0.5), "{:?}", p.position);
        }
        // Sites of the first layer: the 144 lattice points with ρ ≤ 4.5, counted here.
        let first_layer =
            (0..144).filter(|k| inside(&Vec3::new((k % 12) as f64 + 0.5, (k / 12) as f64 + 0.5, 0.0), 0.5)).count();
        assert_eq!(ps.iter().filter(|p| p.position.z == 0.75).count(), first_layer);
        let open = bed(200, 0.1).place(&domain, &mut Rng::seed_from(3)).unwrap();
        let all = bed(200, 0.1).place_within(&domain, &mut Rng::seed_from(3), |_, _| true).unwrap();
        assert_eq!(open, all);
        let full = bed(200, 0.0).place_within(&PeriodicBox::new(12.0, 12.0), &mut Rng::seed_from(3), |c, _| c.z < 2.0);
        assert!(matches!(full, Err(PlacementError::ContainerFull { placed: 144, .. })), "{full:?}");
    }

    /// Random insertion in a cylinder of radius 5: the count placed, every centre inside the
    /// region and the container, no two particles overlapping (checked by brute force over all
    /// pairs here), the same seed giving the same bed and another seed another; too many for
    /// the region is refused.
    #[test]
    fn random_insertion_in_a_cylinder() {
        let domain = PeriodicBox::with_periodicity(12.0, 12.0, false, false);
        let inside = |c: &Vec3, r: f64| ((c.x - 6.0).powi(2) + (c.y - 6.0).powi(2)).sqrt() <= 5.0 - r;
        let bed = bed(300, 0.2);
        let ps = bed.place_random(&domain, &mut Rng::seed_from(5), inside, 8.0).unwrap();
        assert_eq!(ps.len(), 300);
        for (k, p) in ps.iter().enumerate() {
            assert!(inside(&p.position, p.radius), "{:?}", p.position);
            assert!(p.position.z >= 0.75 && p.position.z <= 8.75);
            for q in &ps[k + 1..] {
                assert!((p.position - q.position).norm() >= p.radius + q.radius, "{} and {} overlap", p.id, q.id);
            }
        }
        assert_eq!(ps, bed.place_random(&domain, &mut Rng::seed_from(5), inside, 8.0).unwrap());
        assert_ne!(ps, bed.place_random(&domain, &mut Rng::seed_from(6), inside, 8.0).unwrap());
        let crowded = bed.place_random(&domain, &mut Rng::seed_from(5), inside, 1.0);
        assert!(matches!(crowded, Err(PlacementError::InsertionFailed { .. })), "{crowded:?}");
    }

    /// In a periodic box, particles near opposite faces are tested through the nearest image.
    #[test]
    fn random_insertion_respects_periodic_images() {
        let domain = PeriodicBox::new(4.0, 4.0);
        let ps = bed(40, 0.0).place_random(&domain, &mut Rng::seed_from(9), |_, _| true, 3.0).unwrap();
        for (k, p) in ps.iter().enumerate() {
            for q in &ps[k + 1..] {
                assert!(domain.separation_any(&p.position, &q.position).norm() >= 1.0, "{} and {} overlap", p.id, q.id);
            }
        }
    }
}
