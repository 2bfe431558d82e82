//! Height profiles of the vibrated bed (seed §2.4 "Analysis of DEM data"; docs/physics.md §7.4).
//!
//! Heights `h = z − z_b` are measured from the **instantaneous** base position `z_b` given
//! with each sample; bin `b` covers `[b Δz, (b+1) Δz)` (Δz = 1 d by default) and has volume
//! `V_b = L_x L_y Δz`. Per bin the accumulator gives, averaged over all samples (an
//! "ensemble" average; with phase bins, also per phase of the base cycle):
//!
//! * `φ = (π d³/6)⟨n_b⟩/V_b`, particles counted by centre (each with its own diameter), or
//!   optionally the exact volume of each sphere inside the bin ([`VolumeFraction`]);
//! * `T = ½⟨|V′|²⟩` and `T_R = (2I/(m d²))⟨|Ω′|²⟩` (both in `m u_b²` per particle, i.e.
//!   dimensionless), with `V = v/u_b`, `Ω = dω/(2u_b)` and `V′ = V − ⟨V⟩_b` the fluctuation
//!   about the bin mean over the same set of samples (number-weighted);
//! * the stress tensor `σ_αβ = V_b⁻¹[Σ_i m v′_α v′_β + Σ_c r_ij,α F_ij,β]` (force/area,
//!   compressive positive), where the kinetic part uses the mass-weighted bin mean; and for
//!   `zz` also the moving-plane kinetic flux `Σ_i m v_z (v_z − u_base)/V_b`, the momentum
//!   carried across a plane moving with the base (docs/physics.md §7.4), which is the form that
//!   balances the weight above. `σ_zz` below is the moving-plane form, `σ_zz,paper` the
//!   bin-mean form of the seed. `σ_xx`, `σ_yy` use the bin-mean form;
//! * `p = tr σ/3` (moving-plane `σ_zz`) and the seed's printed `P = tr σ_paper/(N m g)`
//!   (bin-mean `σ_zz`, no 1/3; `N m g` the weight per unit area of all particles);
//! * the weight per unit area of the particles above `h`, averaged over the bin:
//!   `(g/(L_x L_y)) Σ_i m_i f_i` with `f_i = 1` for a centre above the bin and
//!   `f_i = (h_i − b Δz)/Δz` for a centre inside it.
//!
//! Contacts are given by the caller as [`ProfileContact`]s and assigned to the bin of their
//! contact point (no line splitting). Every quantity has a standard error from block
//! averaging ([`crate::stats`]): samples are grouped in blocks of `samples_per_block`
//! consecutive samples (docs/physics.md §7.4 advises blocks of ≥ 10 cycles), the quantity is computed
//! from each complete block's sums, and the error is the standard deviation of the block
//! values over √(number of blocks); `NaN` with fewer than two complete blocks. The means use
//! every sample, including those of an incomplete last block.

use crate::stats::RunningStats;
use dem_core::{Particle, Vec3};
use std::f64::consts::PI;

/// How the volume fraction counts particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum VolumeFraction {
    /// A particle's whole volume `π d³/6` goes to the bin holding its centre (the seed's form).
    #[default]
    CentreCount,
    /// Each bin gets the exact part of each sphere's volume that lies inside it.
    ExactVolume,
}

/// Which bins a contact's virial `r_ij F_ij` goes to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ContactAssignment {
    /// All of it to the bin of the contact point (docs/physics.md §7.4's first recommendation).
    #[default]
    ContactPoint,
    /// Split along the branch: each bin gets the fraction of the branch's height that lies in
    /// it (the "line splitting" refinement). The bin average of `σ_zz` is then exactly the
    /// mean over the bin of the force per area transmitted across each plane, which is what
    /// the momentum balance compares with the weight above.
    LineSplit,
}

/// Parameters of a [`ProfileAccumulator`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileConfig {
    /// Bin height Δz (length); 1 d in the seed.
    pub bin_width: f64,
    /// Number of bins, from the base upwards.
    pub bin_count: usize,
    /// Cross-section `L_x L_y` of the periodic box (length²).
    pub area: f64,
    /// Velocity scale `u_b = 2π A f`, the base's peak velocity (length/time).
    pub base_peak_velocity: f64,
    /// Gravitational acceleration `g` (length/time²), positive.
    pub gravity: f64,
    /// Samples per block for the standard errors (at least 1).
    pub samples_per_block: usize,
    /// Phase bins of the base cycle; 0 or 1 means no phase resolution.
    pub phase_bins: usize,
    /// How `φ` counts particles.
    pub volume_fraction: VolumeFraction,
    /// How contacts are assigned to bins.
    pub contact_assignment: ContactAssignment,
}

impl ProfileConfig {
    /// Reduced-unit defaults for a box of cross-section `area` and `bin_count` bins of 1 d:
    /// `g = 1`, blocks of 10 samples, no phase resolution, centre counting.
    pub fn new(area: f64, bin_count: usize, base_peak_velocity: f64) -> Self {
        Self {
            bin_width: 1.0,
            bin_count,
            area,
            base_peak_velocity,
            gravity: 1.0,
            samples_per_block: 10,
            phase_bins: 1,
            volume_fraction: VolumeFraction::CentreCount,
            contact_assignment: ContactAssignment::ContactPoint,
        }
    }
}

/// The base at the instant of a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BaseState {
    /// Height of the base plane `z_b` (length).
    pub z: f64,
    /// Vertical velocity of the base `u_base` (length/time).
    pub velocity: f64,
}

/// One contact for the contact virial.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileContact {
    /// Lab-frame height of the contact point (length); the bin is that of `z − z_b`.
    pub point_z: f64,
    /// Branch vector `r_ij = x_j − x_i` (length), minimum image.
    pub branch: Vec3,
    /// Lab-frame height of the branch's start, the centre of `i` (length); used by
    /// [`ContactAssignment::LineSplit`].
    pub start_z: f64,
    /// Force `F_ij` on `j` from `i` (force); repulsion gives `r_ij·F_ij > 0`.
    pub force: Vec3,
}

/// One bin of a profile. Every `_err` is the block-averaging standard error of the field
/// before it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(missing_docs)]
pub struct ProfileBin {
    /// Height of the bin centre above the base (length).
    pub height: f64,
    /// Mean number of particle centres in the bin per sample, `⟨n_b⟩`.
    pub mean_count: f64,
    pub mean_count_err: f64,
    /// Volume fraction `φ` (dimensionless).
    pub volume_fraction: f64,
    pub volume_fraction_err: f64,
    /// `T = ½⟨|V′|²⟩` (dimensionless, `u_b²`); `NaN` for an empty bin.
    pub temperature: f64,
    pub temperature_err: f64,
    /// `T_R = (2I/(m d²))⟨|Ω′|²⟩` (dimensionless); `NaN` for an empty bin.
    pub rotational_temperature: f64,
    pub rotational_temperature_err: f64,
    /// `σ_xx`, bin-mean kinetic part plus contact virial (force/area).
    pub sigma_xx: f64,
    pub sigma_xx_err: f64,
    /// `σ_yy`, bin-mean kinetic part plus contact virial (force/area).
    pub sigma_yy: f64,
    pub sigma_yy_err: f64,
    /// `σ_zz` with the moving-plane kinetic part `Σ m v_z (v_z − u_base)/V_b` (force/area).
    pub sigma_zz: f64,
    pub sigma_zz_err: f64,
    /// `σ_zz` with the seed's bin-mean kinetic part `Σ m v′_z²/V_b` (force/area).
    pub sigma_zz_paper: f64,
    pub sigma_zz_paper_err: f64,
    /// `p = (σ_xx + σ_yy + σ_zz)/3` with the moving-plane `σ_zz` (force/area).
    pub pressure: f64,
    pub pressure_err: f64,
    /// The seed's `P = (σ_xx + σ_yy + σ_zz,paper)/(N m g)` (dimensionless; no 1/3).
    pub pressure_paper: f64,
    pub pressure_paper_err: f64,
    /// Weight per unit area of the particles above, averaged over the bin (force/area).
    pub weight_above: f64,
    pub weight_above_err: f64,
}

/// Running sums of one bin over a set of samples.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
struct BinSums {
    count: f64,
    volume: f64,
    v: [f64; 3],
    v2: f64,
    omega: [f64; 3],
    /// Σ c, Σ c Ω, Σ c |Ω|² with c = 2I/(m d²).
    c: f64,
    c_omega: [f64; 3],
    c_omega2: f64,
    mass: f64,
    momentum: [f64; 3],
    /// Σ m v_α v_β.
    mvv: [[f64; 3]; 3],
    /// Σ m v_z (v_z − u_base).
    moving_zz: f64,
    /// Σ r_α F_β.
    virial: [[f64; 3]; 3],
    /// Σ m f_i over centres inside the bin.
    partial_mass: f64,
}

impl BinSums {
    fn add(&mut self, o: &BinSums) {
        self.count += o.count;
        self.volume += o.volume;
        self.v2 += o.v2;
        self.c += o.c;
        self.c_omega2 += o.c_omega2;
        self.mass += o.mass;
        self.moving_zz += o.moving_zz;
        self.partial_mass += o.partial_mass;
        for a in 0..3 {
            self.v[a] += o.v[a];
            self.omega[a] += o.omega[a];
            self.c_omega[a] += o.c_omega[a];
            self.momentum[a] += o.momentum[a];
            for b in 0..3 {
                self.mvv[a][b] += o.mvv[a][b];
                self.virial[a][b] += o.virial[a][b];
            }
        }
    }
}

/// Sums of one phase over a set of samples: per-bin sums and the totals.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct PhaseSums {
    samples: u64,
    bins: Vec<BinSums>,
    /// Σ m of all particles (for N m g).
    total_mass: f64,
    /// Σ m of the particles above the top bin.
    overflow_mass: f64,
}

impl PhaseSums {
    fn new(bins: usize) -> Self {
        Self { bins: vec![BinSums::default(); bins], ..Default::default() }
    }

    fn add(&mut self, o: &PhaseSums) {
        self.samples += o.samples;
        self.total_mass += o.total_mass;
        self.overflow_mass += o.overflow_mass;
        for (a, b) in self.bins.iter_mut().zip(&o.bins) {
            a.add(b);
        }
    }

    fn clear(&mut self) {
        self.samples = 0;
        self.total_mass = 0.0;
        self.overflow_mass = 0.0;
        self.bins.iter_mut().for_each(|b| *b = BinSums::default());
    }
}

const QUANTITIES: usize = 11;

/// Accumulates height profiles sample by sample. See the module documentation.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ProfileAccumulator {
    config: ProfileConfig,
    /// Sums of the current (incomplete) block, one per phase bin.
    current: Vec<PhaseSums>,
    /// Sums of all complete blocks, one per phase bin.
    complete: Vec<PhaseSums>,
    /// Block statistics per phase (the last entry: all phases together) and bin.
    blocks: Vec<Vec<[RunningStats; QUANTITIES]>>,
    samples_in_block: usize,
    samples: u64,
    /// Scratch sums of all phases of a block.
    combined: PhaseSums,
}

impl ProfileAccumulator {
    /// An empty accumulator. `samples_per_block` 0 is treated as 1.
    pub fn new(config: ProfileConfig) -> Self {
        let phases = config.phase_bins.max(1);
        let n = config.bin_count;
        Self {
            config,
            current: vec![PhaseSums::new(n); phases],
            complete: vec![PhaseSums::new(n); phases],
            blocks: vec![vec![[RunningStats::default(); QUANTITIES]; n]; phases + 1],
            samples_in_block: 0,
            samples: 0,
            combined: PhaseSums::new(n),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ProfileConfig {
        &self.config
    }

    /// Number of samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    fn bin_of(&self, h: f64) -> Option<usize> {
        if h < 0.0 || !h.is_finite() {
            return None;
        }
        let b = (h / self.config.bin_width) as usize;
        (b < self.config.bin_count).then_some(b)
    }

    /// Adds one sample: the particles (lab frame), the base at that instant, the phase of the
    /// base cycle in `[0, 1)` (wrapped; ignored without phase bins) and the contacts.
    /// Allocation-free.
    pub fn add_sample(&mut self, particles: &[Particle], base: BaseState, phase: f64, contacts: &[ProfileContact]) {
        let phases = self.current.len();
        let k = if phases > 1 { ((phase.rem_euclid(1.0) * phases as f64) as usize).min(phases - 1) } else { 0 };
        let (dz, u_b, bins) = (self.config.bin_width, self.config.base_peak_velocity, self.config.bin_count);
        let exact = self.config.volume_fraction == VolumeFraction::ExactVolume;
        let top = dz * bins as f64;
        let mut sums = std::mem::take(&mut self.current[k]);
        sums.samples += 1;
        for p in particles {
            let m = p.mass();
            sums.total_mass += m;
            let h = p.position.z - base.z;
            let r = p.radius;
            if exact {
                // Σ over the bins the sphere spans of the slab volume ∫ π(R² − t²) dt.
                let first = ((h - r) / dz).floor().max(0.0);
                let mut b = first as usize;
                while b < bins && (b as f64) * dz < h + r {
                    let lo = (b as f64 * dz - h).clamp(-r, r);
                    let hi = ((b + 1) as f64 * dz - h).clamp(-r, r);
                    let f = |t: f64| PI * (r * r * t - t * t * t / 3.0);
                    sums.bins[b].volume += f(hi) - f(lo);
                    b += 1;
                }
            }
            if h >= top {
                sums.overflow_mass += m;
                continue;
            }
            let Some(b) = self.bin_of(h) else { continue };
            let s = &mut sums.bins[b];
            let d = 2.0 * r;
            s.count += 1.0;
            if !exact {
                s.volume += PI * d * d * d / 6.0;
            }
            let v = p.velocity;
            let big_v = v / u_b;
            let omega = p.angular_velocity * (d / (2.0 * u_b));
            let c = 2.0 * p.inertia() / (m * d * d);
            s.v2 += big_v.norm_squared();
            s.c += c;
            s.c_omega2 += c * omega.norm_squared();
            s.mass += m;
            s.moving_zz += m * v.z * (v.z - base.velocity);
            s.partial_mass += m * (h - b as f64 * dz) / dz;
            for a in 0..3 {
                s.v[a] += big_v[a];
                s.omega[a] += omega[a];
                s.c_omega[a] += c * omega[a];
                s.momentum[a] += m * v[a];
                for bb in 0..3 {
                    s.mvv[a][bb] += m * v[a] * v[bb];
                }
            }
        }
        for c in contacts {
            let add = |s: &mut BinSums, weight: f64| {
                for a in 0..3 {
                    for bb in 0..3 {
                        s.virial[a][bb] += weight * c.branch[a] * c.force[bb];
                    }
                }
            };
            let rz = c.branch.z;
            if self.config.contact_assignment == ContactAssignment::LineSplit && rz.abs() > 0.0 {
                // The branch spans heights [lo, hi] above the base; each bin gets its share.
                let (a, b) = (c.start_z - base.z, c.start_z + rz - base.z);
                let (lo, hi) = (a.min(b), a.max(b));
                let first = (lo.max(0.0) / dz) as usize;
                let mut k = first;
                while k < bins && (k as f64) * dz < hi {
                    let (bin_lo, bin_hi) = (k as f64 * dz, (k + 1) as f64 * dz);
                    let share = (hi.min(bin_hi) - lo.max(bin_lo)).max(0.0) / (hi - lo);
                    if share > 0.0 {
                        add(&mut sums.bins[k], share);
                    }
                    k += 1;
                }
            } else if let Some(b) = self.bin_of(c.point_z - base.z) {
                add(&mut sums.bins[b], 1.0);
            }
        }
        self.current[k] = sums;
        self.samples += 1;
        self.samples_in_block += 1;
        if self.samples_in_block >= self.config.samples_per_block.max(1) {
            self.close_block();
        }
    }

    fn close_block(&mut self) {
        let phases = self.current.len();
        self.combined.clear();
        for k in 0..phases {
            let sums = &self.current[k];
            if sums.samples > 0 {
                for b in 0..self.config.bin_count {
                    let q = quantities(&self.config, sums, b);
                    push_block(&mut self.blocks[k][b], &q);
                }
            }
            self.combined.add(sums);
            self.complete[k].add(sums);
        }
        for b in 0..self.config.bin_count {
            let q = quantities(&self.config, &self.combined, b);
            push_block(&mut self.blocks[phases][b], &q);
        }
        self.current.iter_mut().for_each(PhaseSums::clear);
        self.samples_in_block = 0;
    }

    fn profile_of(&self, phase: Option<usize>) -> Vec<ProfileBin> {
        let mut total = PhaseSums::new(self.config.bin_count);
        let (range, stats) = match phase {
            Some(k) => (k..k + 1, &self.blocks[k]),
            None => (0..self.current.len(), &self.blocks[self.current.len()]),
        };
        for k in range {
            total.add(&self.complete[k]);
            total.add(&self.current[k]);
        }
        (0..self.config.bin_count)
            .map(|b| {
                let q = quantities(&self.config, &total, b);
                let e: [f64; QUANTITIES] = std::array::from_fn(|i| stats[b][i].std_error());
                ProfileBin {
                    height: (b as f64 + 0.5) * self.config.bin_width,
                    mean_count: q[0],
                    mean_count_err: e[0],
                    volume_fraction: q[1],
                    volume_fraction_err: e[1],
                    temperature: q[2],
                    temperature_err: e[2],
                    rotational_temperature: q[3],
                    rotational_temperature_err: e[3],
                    sigma_xx: q[4],
                    sigma_xx_err: e[4],
                    sigma_yy: q[5],
                    sigma_yy_err: e[5],
                    sigma_zz: q[6],
                    sigma_zz_err: e[6],
                    sigma_zz_paper: q[7],
                    sigma_zz_paper_err: e[7],
                    pressure: q[8],
                    pressure_err: e[8],
                    pressure_paper: q[9],
                    pressure_paper_err: e[9],
                    weight_above: q[10],
                    weight_above_err: e[10],
                }
            })
            .collect()
    }

    /// The profile averaged over all samples (all phases together; the bin means subtracted
    /// for `T`, `T_R` and the kinetic stress are then the all-phase means).
    pub fn profile(&self) -> Vec<ProfileBin> {
        self.profile_of(None)
    }

    /// The profile of phase bin `phase` (`0 ≤ phase < phase_bins`), with bin means taken
    /// within that phase; `None` out of range or without phase bins.
    pub fn phase_profile(&self, phase: usize) -> Option<Vec<ProfileBin>> {
        (self.config.phase_bins > 1 && phase < self.config.phase_bins).then(|| self.profile_of(Some(phase)))
    }
}

fn push_block(stats: &mut [RunningStats; QUANTITIES], q: &[f64; QUANTITIES]) {
    for (s, &v) in stats.iter_mut().zip(q) {
        if v.is_finite() {
            s.push(v);
        }
    }
}

/// The bin quantities of bin `b` from `sums` (see [`ProfileBin`] for their order).
fn quantities(config: &ProfileConfig, sums: &PhaseSums, b: usize) -> [f64; QUANTITIES] {
    let s = &sums.bins[b];
    let ns = sums.samples as f64;
    let vb = config.area * config.bin_width;
    let norm = 1.0 / (ns * vb);
    let n = s.count;
    let mean_v: [f64; 3] = std::array::from_fn(|a| s.v[a] / n);
    let mean_w: [f64; 3] = std::array::from_fn(|a| s.omega[a] / n);
    let dot = |x: &[f64; 3], y: &[f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let (temperature, rotational) = if n > 0.0 {
        (
            0.5 * (s.v2 / n - dot(&mean_v, &mean_v)),
            (s.c_omega2 - 2.0 * dot(&mean_w, &s.c_omega) + dot(&mean_w, &mean_w) * s.c) / n,
        )
    } else {
        (f64::NAN, f64::NAN)
    };
    let kinetic = |a: usize, c: usize| {
        if s.mass > 0.0 { (s.mvv[a][c] - s.momentum[a] * s.momentum[c] / s.mass) * norm } else { 0.0 }
    };
    let sxx = kinetic(0, 0) + s.virial[0][0] * norm;
    let syy = kinetic(1, 1) + s.virial[1][1] * norm;
    let szz = (s.moving_zz + s.virial[2][2]) * norm;
    let szz_paper = kinetic(2, 2) + s.virial[2][2] * norm;
    let weight_per_area = config.gravity * sums.total_mass / (ns * config.area);
    let above: f64 = sums.bins[b + 1..].iter().map(|x| x.mass).sum::<f64>() + sums.overflow_mass + s.partial_mass;
    [
        n / ns,
        s.volume * norm,
        temperature,
        rotational,
        sxx,
        syy,
        szz,
        szz_paper,
        (sxx + syy + szz) / 3.0,
        (sxx + syy + szz_paper) / weight_per_area,
        config.gravity * above / (ns * config.area),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Rng;

    fn sphere(id: u64, x: f64, y: f64, z: f64, v: Vec3) -> Particle {
        Particle::solid_sphere(id, Vec3::new(x, y, z), v, 0.5, 1.0)
    }

    /// Layers of an 8 × 8 square lattice (spacing 1.25) in a 10 × 10 box: 64 unit spheres per
    /// layer, φ = 64 (π/6)/100 in a bin that holds a whole layer.
    #[test]
    fn lattice_volume_fraction_and_weight_above() {
        let base_heights = [0.0, 0.3, -0.2, 0.1];
        // Layer centres above the base: 0.5 (bin 0), 1.5 (bin 1) and 3.25 (bin 3, the sphere
        // spanning 2.75..3.75).
        let layers = [0.5, 1.5, 3.25];
        let mut centre =
            ProfileAccumulator::new(ProfileConfig { samples_per_block: 2, ..ProfileConfig::new(100.0, 5, 1.0) });
        let mut exact =
            ProfileAccumulator::new(ProfileConfig { volume_fraction: VolumeFraction::ExactVolume, ..*centre.config() });
        for &zb in &base_heights {
            let mut ps = Vec::new();
            for (l, &h) in layers.iter().enumerate() {
                for i in 0..8 {
                    for j in 0..8 {
                        let id = (l * 64 + i * 8 + j) as u64;
                        ps.push(sphere(id, 1.25 * i as f64, 1.25 * j as f64, zb + h, Vec3::zeros()));
                    }
                }
            }
            let base = BaseState { z: zb, velocity: 0.0 };
            centre.add_sample(&ps, base, 0.0, &[]);
            exact.add_sample(&ps, base, 0.0, &[]);
        }
        let layer_phi = 64.0 * PI / 6.0 / 100.0;
        let c = centre.profile();
        let expected = [layer_phi, layer_phi, 0.0, layer_phi, 0.0];
        for (bin, want) in c.iter().zip(expected) {
            assert!((bin.volume_fraction - want).abs() < 1e-14, "{bin:?}");
            assert!(bin.volume_fraction_err.abs() < 1e-14);
        }
        assert_eq!(c[3].mean_count, 64.0);
        assert_eq!(c[2].height, 2.5);
        // Exact volume: the layer at 3.25 puts a cap of height t = 0.25 into bin 2,
        // V_cap = π t² (3R − t)/3.
        let cap = PI * 0.0625 * (1.5 - 0.25) / 3.0;
        let sphere_volume = PI / 6.0;
        let e = exact.profile();
        let expected = [layer_phi, layer_phi, 64.0 * cap / 100.0, 64.0 * (sphere_volume - cap) / 100.0, 0.0];
        for (bin, want) in e.iter().zip(expected) {
            assert!((bin.volume_fraction - want).abs() < 1e-13, "{bin:?} vs {want}");
        }
        // Weight above per unit area (g = m = 1, 64 per layer over 100 = 0.64), averaged over
        // the bin: a layer at the bin's middle counts ½, the one at 3.25 counts ¼ in bin 3.
        let w = 0.64;
        let expected = [2.5 * w, 1.5 * w, w, 0.25 * w, 0.0];
        for (bin, want) in c.iter().zip(expected) {
            assert!((bin.weight_above - want).abs() < 1e-14, "{bin:?} vs {want}");
        }
        // At rest: no kinetic stress, T = 0 in occupied bins, NaN in empty ones.
        assert_eq!(c[0].temperature, 0.0);
        assert!(c[2].temperature.is_nan());
        assert_eq!(c[0].sigma_zz, 0.0);
    }

    /// Maxwellian velocities about a drift: T, T_R and both kinetic σ_zz within statistical
    /// tolerances derived from the Gaussian moments.
    #[test]
    fn maxwellian_temperatures_and_kinetic_stress() {
        let (u_b, sigma, sigma_w, drift_z, u_base) = (2.0, 0.6, 3.0, 0.3, 0.5);
        let per_bin = 200;
        let samples = 200;
        let mut acc =
            ProfileAccumulator::new(ProfileConfig { samples_per_block: 10, ..ProfileConfig::new(16.0, 2, u_b) });
        let mut rng = Rng::seed_from(2024);
        let mut ps = Vec::with_capacity(2 * per_bin);
        for _ in 0..samples {
            ps.clear();
            for i in 0..2 * per_bin {
                let h = if i < per_bin { 0.1 + 0.8 * rng.uniform() } else { 1.1 + 0.8 * rng.uniform() };
                let v = Vec3::new(sigma * rng.normal(), sigma * rng.normal(), drift_z + sigma * rng.normal());
                let mut p = sphere(i as u64, 4.0 * rng.uniform(), 4.0 * rng.uniform(), 10.0 + h, v);
                p.angular_velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma_w;
                ps.push(p);
            }
            acc.add_sample(&ps, BaseState { z: 10.0, velocity: u_base }, 0.0, &[]);
        }
        let n = (per_bin * samples) as f64;
        let s2 = (sigma / u_b).powi(2);
        // T = ½ · 3 s²; var(½|V′|²) = ¼ · 3 · 2 s⁴ per particle.
        let t_true = 1.5 * s2;
        let t_se = (1.5 * s2 * s2 / n).sqrt();
        // Ω = (d/2) ω/u_b, T_R = 0.2 · 3 s_Ω²; var(0.2|Ω′|²) = 0.04 · 6 s_Ω⁴.
        let sw2 = (0.5 * sigma_w / u_b).powi(2);
        let tr_true = 0.6 * sw2;
        let tr_se = (0.24 * sw2 * sw2 / n).sqrt();
        // Number density n = 200/16 per unit volume; kinetic σ_zz,paper = n m σ², the
        // moving-plane form n m ⟨v_z (v_z − u_base)⟩ = n m (σ² + w² − w u_base). Per particle,
        // var(m v′_z²) = 2σ⁴.
        let density = per_bin as f64 / 16.0;
        let paper_true = density * sigma * sigma;
        let moving_true = density * (sigma * sigma + drift_z * drift_z - drift_z * u_base);
        let paper_se = density * (2.0 * sigma.powi(4) / n).sqrt();
        // v_z(v_z − u) = (w + σε)(w − u + σε): variance σ²(2w − u)² + 2σ⁴.
        let moving_se = density * ((sigma * sigma * (2.0 * drift_z - u_base).powi(2) + 2.0 * sigma.powi(4)) / n).sqrt();
        for bin in acc.profile() {
            assert!((bin.temperature - t_true).abs() < 5.0 * t_se, "{bin:?} vs {t_true} ± {t_se}");
            assert!((bin.rotational_temperature - tr_true).abs() < 5.0 * tr_se, "{bin:?}");
            assert!((bin.sigma_zz_paper - paper_true).abs() < 5.0 * paper_se, "{bin:?} vs {paper_true}");
            assert!((bin.sigma_zz - moving_true).abs() < 5.0 * moving_se, "{bin:?} vs {moving_true}");
            assert!((bin.sigma_xx - paper_true).abs() < 5.0 * paper_se, "{bin:?}");
            // Block errors (20 blocks of independent samples) agree with the derived ones
            // within the scatter of a 20-block estimate (≈ 16 %); allow a factor 2.
            for (got, want) in [(bin.temperature_err, t_se), (bin.sigma_zz_err, moving_se)] {
                assert!(got > want / 2.0 && got < want * 2.0, "{got} vs {want}");
            }
            assert!((bin.mean_count - per_bin as f64).abs() < 1e-9);
        }
    }

    /// Line splitting: each bin gets the fraction of the branch's height inside it, so a bin's
    /// σ_zz is the bin mean of the force per area across its planes.
    #[test]
    fn line_split_shares_the_virial_along_the_branch() {
        let config = ProfileConfig {
            samples_per_block: 1,
            contact_assignment: ContactAssignment::LineSplit,
            ..ProfileConfig::new(2.0, 4, 1.0)
        };
        let mut acc = ProfileAccumulator::new(config);
        let base = BaseState { z: 1.0, velocity: 0.0 };
        let contacts = [
            // From h = 0.5 up to h = 2.0: a third of the height in bin 0, two thirds in bin 1.
            ProfileContact {
                point_z: 2.0,
                start_z: 1.5,
                branch: Vec3::new(0.0, 0.0, 1.5),
                force: Vec3::new(0.0, 0.0, 6.0),
            },
            // From h = 3.75 down to h = 2.75: a quarter in bin 2, three quarters in bin 3.
            ProfileContact {
                point_z: 4.0,
                start_z: 4.75,
                branch: Vec3::new(0.3, 0.0, -1.0),
                force: Vec3::new(1.0, 0.0, -4.0),
            },
            // Horizontal: all of it to the contact point's bin (h = 1.2: bin 1).
            ProfileContact {
                point_z: 2.2,
                start_z: 2.2,
                branch: Vec3::new(1.0, 0.0, 0.0),
                force: Vec3::new(5.0, 0.0, 0.0),
            },
        ];
        acc.add_sample(&[], base, 0.0, &contacts);
        let p = acc.profile();
        // V_b = area × Δz = 2; r_z F_z = 9 for the first contact, 4 for the second.
        let vb = 2.0;
        let expected_zz = [9.0 / 3.0, 9.0 * 2.0 / 3.0, 4.0 / 4.0, 4.0 * 3.0 / 4.0];
        for (bin, want) in p.iter().zip(expected_zz) {
            assert!((bin.sigma_zz - want / vb).abs() < 1e-12, "h = {}: {} vs {}", bin.height, bin.sigma_zz, want / vb);
        }
        // r_x F_x: 0.3 split 1/4 : 3/4 over bins 2 and 3; 5 in bin 1.
        assert!((p[1].sigma_xx - 5.0 / vb).abs() < 1e-12);
        assert!((p[2].sigma_xx - 0.3 / 4.0 / vb).abs() < 1e-12);
        assert!((p[3].sigma_xx - 0.3 * 0.75 / vb).abs() < 1e-12);
    }

    /// A hand-made contact set: the virial goes to the bin of the contact point.
    #[test]
    fn contact_virial_and_pressures() {
        let mut acc =
            ProfileAccumulator::new(ProfileConfig { samples_per_block: 1, ..ProfileConfig::new(4.0, 8, 1.0) });
        let contacts = [
            ProfileContact {
                point_z: 1.0 + 2.5,
                start_z: 3.5,
                branch: Vec3::new(1.0, 0.0, 0.0),
                force: Vec3::new(2.0, 0.0, 0.5),
            },
            ProfileContact {
                point_z: 1.0 + 2.2,
                start_z: 2.7,
                branch: Vec3::new(0.0, 0.0, 1.0),
                force: Vec3::new(0.0, 0.0, 3.0),
            },
            // Below the base: ignored.
            ProfileContact {
                point_z: 0.9,
                start_z: 0.4,
                branch: Vec3::new(0.0, 0.0, 1.0),
                force: Vec3::new(0.0, 0.0, 9.0),
            },
        ];
        // One particle at rest at h = 7.5 (weight per area g m/A = 1/4).
        let ps = [sphere(0, 0.0, 0.0, 8.5, Vec3::zeros())];
        for _ in 0..3 {
            acc.add_sample(&ps, BaseState { z: 1.0, velocity: 0.0 }, 0.0, &contacts);
        }
        let p = acc.profile();
        let vb = 4.0;
        assert!((p[2].sigma_xx - 2.0 / vb).abs() < 1e-15);
        assert_eq!(p[2].sigma_yy, 0.0);
        assert!((p[2].sigma_zz - 3.0 / vb).abs() < 1e-15);
        assert!((p[2].sigma_zz_paper - 3.0 / vb).abs() < 1e-15);
        assert!((p[2].pressure - 5.0 / (3.0 * vb)).abs() < 1e-15);
        assert!((p[2].pressure_paper - (5.0 / vb) / 0.25).abs() < 1e-14);
        assert_eq!(p[2].pressure_err, 0.0);
        assert_eq!(p[0].sigma_zz, 0.0);
        assert!((p[7].weight_above - 0.5 * 0.25).abs() < 1e-15);
    }

    /// Two phase bins with opposite uniform velocities: no fluctuation within a phase, but
    /// T = ½ (1/u_b)² over the whole cycle.
    #[test]
    fn phase_resolved() {
        let u_b = 2.0;
        let mut acc = ProfileAccumulator::new(ProfileConfig { phase_bins: 2, ..ProfileConfig::new(1.0, 1, u_b) });
        for s in 0..20 {
            let (phase, vz) = if s % 2 == 0 { (0.25, 1.0) } else { (1.75, -1.0) };
            let ps = [sphere(0, 0.0, 0.0, 0.5, Vec3::new(0.0, 0.0, vz))];
            acc.add_sample(&ps, BaseState::default(), phase, &[]);
        }
        assert!(acc.phase_profile(2).is_none());
        for k in 0..2 {
            let p = acc.phase_profile(k).unwrap();
            assert_eq!(p[0].temperature, 0.0);
            assert_eq!(p[0].mean_count, 1.0);
        }
        let all = acc.profile();
        assert!((all[0].temperature - 0.5 / (u_b * u_b)).abs() < 1e-15);
        assert_eq!(acc.samples(), 20);
    }
}
