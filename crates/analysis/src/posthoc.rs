//! Post-hoc detection of collisions in a sequence of saved frames (seed Appendix A;
//! docs/physics.md §7.2), with the paper's quantities of each collision from
//! [`dem_contact::CollisionQuantities::measure`].
//!
//! Conventions (docs/physics.md §7.1): for a pair, `i` is the particle with the smaller id, `j`
//! the other, `r_ij = x_j − x_i` (minimum image in the periodic `x`, `y`), `r̂ = r_ij/|r_ij|`,
//! `v_ij = v_j − v_i`, and `d_ij = R_i + R_j`. For the base, the wall is `i` and the particle
//! `j`: `|r_ij|` is the height of the centre above the base plane, `r̂ = +ẑ` (from the wall to
//! the particle), `v_ij = v_j − u_base ẑ`, and `d_ij = R_j`. Per frame:
//!
//! 1. a pair not yet followed is **detected** if `d_ij ≤ |r_ij| ≤ d_ij + ε d` (`d = 2R_j` for
//!    the base, `R_i + R_j` for a pair; ε = 0.01 by default) and it approaches,
//!    `v_ij·r̂ < 0`; that frame is the pre-collision sample;
//! 2. a followed pair ends at the first later frame with `v_ij·r̂ > 0` **and**
//!    `|r_ij| > d_ij`: the post-collision sample. A pair whose particle disappears from the
//!    frames is dropped;
//! 3. a pair found overlapping (`|r_ij| < d_ij`) while not followed, i.e. already in contact
//!    when first seen, is **excluded** until it has been outside the shell
//!    (`|r_ij| > d_ij(1 + ε)` for a pair) at some frame, so an enduring or chattering contact
//!    is never taken for a fresh collision;
//! 4. a collision is **binary** if, at every frame from its pre- to its post-collision sample,
//!    neither of its particles overlapped a third body (particle or base) nor was part of
//!    another followed collision. The base itself is exempt (it touches many particles).
//!
//! The frames must be close enough in time that the shell is not jumped over
//! (stride · v_rel · Δt ≪ ε d; docs/physics.md §7.2). Each record also says whether an overlap was
//! seen between its samples: with a coarse stride the contact itself may fall between two
//! frames (`overlap_seen = false`), while a grazing pair that only passed through the shell
//! also ends up recorded that way; filter on `e_n_measured` or `overlap_seen` as needed.
//!
//! Records come in the order the collisions end (their `step_end`, i.e. frame order); those
//! ending at the same frame by their bodies: particle pairs by `(i, j)` ascending, then base
//! collisions by particle id. The order is the same on every run.
//!
//! The quantities use the pre-collision normal for the pre and the post sample alike (that is
//! what `CollisionQuantities::measure` takes). `e_n_post_normal` is docs/physics.md's
//! `e_meas = −(v_ij*·r̂*)/(v_ij·r̂)` with the post-collision normal `r̂*`.

use crate::coordination::{PeriodicXY, for_each_pair_within};
use dem_contact::{CollisionBody, CollisionQuantities};
use dem_core::{Particle, Vec3};
use std::collections::{HashMap, HashSet};

/// A wall that takes part in collisions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Wall {
    /// The vibrating base plane (normal +ẑ).
    Base,
    /// The lid (normal −ẑ); only the in-run tracker ([`crate::tracker`]) reports it.
    Lid,
    /// Another boundary (a scenario's `[[walls]]` entry), by its index among the engine's
    /// walls; only the in-run tracker reports it.
    Other(u8),
}

impl Wall {
    /// Name for outputs: `base`, `lid`, or `wall` for another boundary (its scenario name is
    /// [`Wall::label`]'s).
    pub fn name(&self) -> &'static str {
        match self {
            Wall::Base => "base",
            Wall::Lid => "lid",
            Wall::Other(_) => "wall",
        }
    }

    /// Name for outputs, another boundary named by `names` (the engine's walls' names, by
    /// index).
    pub fn label(&self, names: &[String]) -> String {
        match self {
            Wall::Other(w) => names.get(*w as usize).cloned().unwrap_or_else(|| format!("wall{w}")),
            _ => self.name().to_string(),
        }
    }
}

/// A body of a collision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Body {
    /// A particle, by id.
    Particle(u64),
    /// A wall.
    Wall(Wall),
}

/// One frame for the detector.
#[derive(Clone, Copy, Debug)]
pub struct PosthocFrame<'a> {
    /// Time step number of the frame.
    pub timestep: u64,
    /// The particles, in any order (ids unique).
    pub particles: &'a [Particle],
    /// Height of the base plane `z_b` (length).
    pub base_z: f64,
    /// Vertical velocity of the base `u_base` (length/time).
    pub base_velocity: f64,
}

/// Parameters of the detection and of the collision quantities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosthocConfig {
    /// The periodic cross-section.
    pub periodic: PeriodicXY,
    /// Shell width ε as a fraction of the contact distance d (0.01 in the seed).
    pub epsilon: f64,
    /// Whether to detect particle–base collisions.
    pub base: bool,
    /// Stiffness ratio κ for ψ₁, ψ₂.
    pub kappa: f64,
    /// Friction coefficient μ for ψ₁, ψ₂ and X.
    pub mu: f64,
    /// Nominal normal restitution `e_n` for X.
    pub restitution: f64,
}

impl PosthocConfig {
    /// The seed's detection (ε = 0.01, base collisions on) for a box of periods `lx`, `ly`.
    pub fn new(lx: f64, ly: f64, kappa: f64, mu: f64, restitution: f64) -> Self {
        Self { periodic: PeriodicXY { lx, ly }, epsilon: 0.01, base: true, kappa, mu, restitution }
    }
}

/// One detected collision.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollisionRecord {
    /// Time step of the pre-collision sample.
    pub step_begin: u64,
    /// Time step of the post-collision sample.
    pub step_end: u64,
    /// Body `i` (the smaller particle id, or the wall).
    pub i: Body,
    /// Body `j` (always a particle).
    pub j: Body,
    /// Neither particle touched a third body or took part in another collision meanwhile.
    pub binary: bool,
    /// Whether `|r_ij| < d_ij` was seen at some frame between the samples.
    pub overlap_seen: bool,
    /// Bodies `(i, j)` at the pre-collision sample (a wall with its velocity).
    pub pre: (CollisionBody, CollisionBody),
    /// Bodies `(i, j)` at the post-collision sample.
    pub post: (CollisionBody, CollisionBody),
    /// `r̂` from `i` to `j` at the pre-collision sample.
    pub normal: Vec3,
    /// `r̂*` from `i` to `j` at the post-collision sample.
    pub normal_post: Vec3,
    /// `v_n`, `v_s`, `v_s_post`, β, ψ₁, ψ₂, X, from `CollisionQuantities::measure` with the
    /// pre-collision normal.
    pub quantities: CollisionQuantities,
    /// `e_meas = −(v_ij*·r̂*)/(v_ij·r̂)` with the post-collision normal.
    pub e_n_post_normal: f64,
    /// Height of the contact point (length, lab frame) at the pre-collision sample. For a
    /// pair, the point at `R_i − δ/2` from the centre of `i` along `r̂`, with the overlap
    /// `δ = R_i + R_j − |r_ij|` (negative before touching): `z_i + (R_i − δ/2) r̂_z`, between the
    /// two centres' heights (their midpoint for equal spheres). For a wall, the particle's centre
    /// minus its radius towards the wall: `z_j − R_j r̂_z` (`r̂` points from the wall to the
    /// particle), the base's `z_j − R_j`.
    pub contact_z: f64,
}

/// [`CollisionRecord::contact_z`] of a pair: `z_i + (R_i − δ/2) n_z` with `δ = R_i + R_j − D`,
/// `D` the centres' distance and `n_z` the vertical component of the unit normal from `i` to
/// `j` (all lengths).
pub fn pair_contact_z(z_i: f64, radius_i: f64, radius_j: f64, distance: f64, normal_z: f64) -> f64 {
    let overlap = radius_i + radius_j - distance;
    z_i + (radius_i - 0.5 * overlap) * normal_z
}

/// [`CollisionRecord::contact_z`] of a wall contact: the centre's height `z` minus `radius`
/// along `normal_z`, the vertical component of the unit normal from the wall to the particle
/// (lengths).
pub fn wall_contact_z(z: f64, radius: f64, normal_z: f64) -> f64 {
    z - radius * normal_z
}

/// Key of a followed or excluded pair: particle ids `(a, b)` with `a < b`, or the base and a
/// particle.
///
/// Ordered pairs first (by `a`, then `b`), then base contacts (by particle id): the order in
/// which the collisions that end at the same frame are recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Key {
    Pair(u64, u64),
    Base(u64),
}

#[derive(Clone, Copy, Debug)]
struct Followed {
    step_begin: u64,
    pre: (CollisionBody, CollisionBody),
    normal: Vec3,
    /// `v_ij·r̂` at the pre-collision sample.
    approach: f64,
    /// [`CollisionRecord::contact_z`].
    contact_z: f64,
    binary: bool,
    overlap_seen: bool,
    /// Whether the pair was seen at the current frame.
    seen: bool,
}

/// Geometry of a pair at one frame.
#[derive(Clone, Copy, Debug)]
struct Geometry {
    distance: f64,
    contact: f64,
    normal: Vec3,
    normal_velocity: f64,
}

fn body_of(p: &Particle) -> CollisionBody {
    CollisionBody {
        velocity: p.velocity,
        angular_velocity: p.angular_velocity,
        radius: p.radius,
        inverse_mass: p.inverse_mass,
        inverse_inertia: p.inverse_inertia,
    }
}

/// Detects collisions frame by frame; see the module documentation.
#[derive(Clone, Debug)]
pub struct PosthocDetector {
    config: PosthocConfig,
    followed: HashMap<Key, Followed>,
    excluded: HashSet<Key>,
    records: Vec<CollisionRecord>,
    // Per-frame scratch, reused.
    index: HashMap<u64, usize>,
    overlaps: Vec<u32>,
    events: Vec<u32>,
    near: Vec<(Key, Geometry)>,
    last_timestep: Option<u64>,
}

impl PosthocDetector {
    /// A detector with no history.
    pub fn new(config: PosthocConfig) -> Self {
        Self {
            config,
            followed: HashMap::new(),
            excluded: HashSet::new(),
            records: Vec::new(),
            index: HashMap::new(),
            overlaps: Vec::new(),
            events: Vec::new(),
            near: Vec::new(),
            last_timestep: None,
        }
    }

    /// Collisions being followed (pre-collision sample taken, no post-collision sample yet).
    pub fn in_progress(&self) -> usize {
        self.followed.len()
    }

    /// Takes the records completed so far.
    pub fn take_records(&mut self) -> Vec<CollisionRecord> {
        std::mem::take(&mut self.records)
    }

    /// The completed records, dropping collisions still in progress.
    pub fn finish(self) -> Vec<CollisionRecord> {
        self.records
    }

    /// Processes the next frame (frames in increasing time; a frame at or before the previous
    /// time step is ignored).
    pub fn push(&mut self, frame: &PosthocFrame) {
        if self.last_timestep.is_some_and(|t| frame.timestep <= t) {
            return;
        }
        self.last_timestep = Some(frame.timestep);
        let ps = frame.particles;
        let eps = self.config.epsilon;
        self.index.clear();
        self.index.extend(ps.iter().enumerate().map(|(k, p)| (p.id, k)));
        self.overlaps.clear();
        self.overlaps.resize(ps.len(), 0);
        self.events.clear();
        self.events.resize(ps.len(), 0);
        // Every pair within the shell (or overlapping), and every particle near the base.
        let mut near = std::mem::take(&mut self.near);
        near.clear();
        for_each_pair_within(ps, self.config.periodic, eps, |i, j, r| {
            let (a, b) = if ps[i].id < ps[j].id { (i, j) } else { (j, i) };
            let r = if a == i { r } else { -r };
            let g = pair_geometry(&ps[a], &ps[b], r);
            near.push((Key::Pair(ps[a].id, ps[b].id), g));
        });
        if self.config.base {
            for p in ps {
                let h = p.position.z - frame.base_z;
                if h <= p.radius + eps * 2.0 * p.radius {
                    let g = Geometry {
                        distance: h,
                        contact: p.radius,
                        normal: Vec3::z(),
                        normal_velocity: p.velocity.z - frame.base_velocity,
                    };
                    near.push((Key::Base(p.id), g));
                }
            }
        }
        for (key, g) in &near {
            if g.distance < g.contact {
                for id in ids(key) {
                    self.overlaps[self.index[&id]] += 1;
                }
            }
        }
        for f in self.followed.values_mut() {
            f.seen = false;
        }
        // Exclusions end once the pair has left the shell, i.e. is no longer near.
        let mut still_excluded = HashSet::with_capacity(self.excluded.len());
        for (key, g) in &near {
            let shell_top = match key {
                Key::Pair(..) => g.contact * (1.0 + eps),
                Key::Base(_) => g.contact + eps * 2.0 * g.contact,
            };
            if self.followed.contains_key(key) {
                continue;
            }
            if g.distance < g.contact || (self.excluded.contains(key) && g.distance <= shell_top) {
                still_excluded.insert(*key);
            } else if g.distance <= shell_top && g.normal_velocity < 0.0 {
                let (bi, bj) = self.bodies(key, frame);
                let contact_z = match *key {
                    Key::Pair(a, b) => {
                        let (pa, pb) = (&ps[self.index[&a]], &ps[self.index[&b]]);
                        pair_contact_z(pa.position.z, pa.radius, pb.radius, g.distance, g.normal.z)
                    }
                    Key::Base(a) => {
                        let p = &ps[self.index[&a]];
                        wall_contact_z(p.position.z, p.radius, g.normal.z)
                    }
                };
                self.followed.insert(
                    *key,
                    Followed {
                        step_begin: frame.timestep,
                        pre: (bi, bj),
                        normal: g.normal,
                        approach: g.normal_velocity,
                        contact_z,
                        binary: true,
                        overlap_seen: false,
                        seen: false,
                    },
                );
            }
        }
        self.excluded = still_excluded;
        // Count followed collisions per particle, then update and close them.
        for key in self.followed.keys() {
            for id in ids(key) {
                if let Some(&k) = self.index.get(&id) {
                    self.events[k] += 1;
                }
            }
        }
        let mut finished = Vec::new();
        let mut dropped = Vec::new();
        for (key, f) in self.followed.iter_mut() {
            let Some(g) = geometry_now(key, ps, &self.index, frame, self.config.periodic) else {
                dropped.push(*key);
                continue;
            };
            f.seen = true;
            let own_overlap = (g.distance < g.contact) as u32;
            if own_overlap == 1 {
                f.overlap_seen = true;
            }
            for id in ids(key) {
                let k = self.index[&id];
                // Overlaps and followed collisions of this particle other than this one.
                if i64::from(self.overlaps[k]) - i64::from(own_overlap) + i64::from(self.events[k]) - 1 > 0 {
                    f.binary = false;
                }
            }
            if frame.timestep > f.step_begin && g.normal_velocity > 0.0 && g.distance > g.contact {
                finished.push((*key, g));
            }
        }
        for key in dropped {
            self.followed.remove(&key);
        }
        // The map's iteration order differs from run to run: record in key order.
        finished.sort_unstable_by_key(|(key, _)| *key);
        for (key, g) in finished {
            let f = self.followed.remove(&key).expect("followed pair");
            let post = self.bodies(&key, frame);
            let (i, j) = match key {
                Key::Pair(a, b) => (Body::Particle(a), Body::Particle(b)),
                Key::Base(a) => (Body::Wall(Wall::Base), Body::Particle(a)),
            };
            // CollisionQuantities takes the first body → second body normal; for a pair that
            // is (i, j) with r̂, for the base (particle, wall) with −r̂ (its convention puts a
            // wall second). Magnitudes and β are the same either way (collision.rs).
            let quantities = match key {
                Key::Pair(..) => CollisionQuantities::measure(
                    (&f.pre.0, &f.pre.1),
                    (&post.0, &post.1),
                    &f.normal,
                    self.config.kappa,
                    self.config.mu,
                    self.config.restitution,
                ),
                Key::Base(_) => CollisionQuantities::measure(
                    (&f.pre.1, &f.pre.0),
                    (&post.1, &post.0),
                    &(-f.normal),
                    self.config.kappa,
                    self.config.mu,
                    self.config.restitution,
                ),
            };
            self.records.push(CollisionRecord {
                step_begin: f.step_begin,
                step_end: frame.timestep,
                i,
                j,
                binary: f.binary,
                overlap_seen: f.overlap_seen,
                pre: f.pre,
                post,
                normal: f.normal,
                normal_post: g.normal,
                quantities,
                e_n_post_normal: -g.normal_velocity / f.approach,
                contact_z: f.contact_z,
            });
        }
        self.near = near;
    }

    /// Bodies `(i, j)` of `key` at `frame`.
    fn bodies(&self, key: &Key, frame: &PosthocFrame) -> (CollisionBody, CollisionBody) {
        let ps = frame.particles;
        match *key {
            Key::Pair(a, b) => (body_of(&ps[self.index[&a]]), body_of(&ps[self.index[&b]])),
            Key::Base(a) => {
                (CollisionBody::wall(Vec3::new(0.0, 0.0, frame.base_velocity)), body_of(&ps[self.index[&a]]))
            }
        }
    }
}

/// Geometry of particles `a` (i) and `b` (j) separated by `r = x_b − x_a`.
fn pair_geometry(a: &Particle, b: &Particle, r: Vec3) -> Geometry {
    let distance = r.norm();
    let normal = if distance > 0.0 { r / distance } else { Vec3::z() };
    Geometry { distance, contact: a.radius + b.radius, normal, normal_velocity: (b.velocity - a.velocity).dot(&normal) }
}

fn ids(key: &Key) -> impl Iterator<Item = u64> {
    let (a, b) = match *key {
        Key::Pair(a, b) => (a, Some(b)),
        Key::Base(a) => (a, None),
    };
    std::iter::once(a).chain(b)
}

/// Geometry of a followed pair at this frame, `None` if a particle is missing.
fn geometry_now(
    key: &Key,
    ps: &[Particle],
    index: &HashMap<u64, usize>,
    frame: &PosthocFrame,
    periodic: PeriodicXY,
) -> Option<Geometry> {
    match *key {
        Key::Pair(a, b) => {
            let (pa, pb) = (&ps[*index.get(&a)?], &ps[*index.get(&b)?]);
            Some(pair_geometry(pa, pb, periodic.separation(&pa.position, &pb.position)))
        }
        Key::Base(a) => {
            let p = &ps[*index.get(&a)?];
            Some(Geometry {
                distance: p.position.z - frame.base_z,
                contact: p.radius,
                normal: Vec3::z(),
                normal_velocity: p.velocity.z - frame.base_velocity,
            })
        }
    }
}

/// Runs a [`PosthocDetector`] over `frames` and returns the completed collisions.
pub fn detect_collisions<'a>(
    frames: impl IntoIterator<Item = PosthocFrame<'a>>,
    config: PosthocConfig,
) -> Vec<CollisionRecord> {
    let mut detector = PosthocDetector::new(config);
    for f in frames {
        detector.push(&f);
    }
    detector.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body following `x(t) = x0 + v t` until `t_c`, then `x(t_c) + v* (t − t_c)`, with
    /// spin `ω` before and `ω*` after.
    #[derive(Clone, Copy)]
    struct Ballistic {
        id: u64,
        x0: Vec3,
        v: Vec3,
        w: Vec3,
        v_post: Vec3,
        w_post: Vec3,
    }

    impl Ballistic {
        fn at(&self, t: f64, t_c: f64, lx: f64) -> Particle {
            let (x, v, w) = if t < t_c {
                (self.x0 + self.v * t, self.v, self.w)
            } else {
                (self.x0 + self.v * t_c + self.v_post * (t - t_c), self.v_post, self.w_post)
            };
            let x = Vec3::new(x.x.rem_euclid(lx), x.y.rem_euclid(lx), x.z);
            let mut p = Particle::solid_sphere(self.id, x, v, 0.5, 1.0);
            p.angular_velocity = w;
            p
        }
    }

    const LX: f64 = 10.0;
    const DT: f64 = 0.004;

    fn frames(
        bodies: &[Ballistic],
        t_c: f64,
        count: usize,
        base: impl Fn(f64) -> (f64, f64),
    ) -> Vec<(u64, Vec<Particle>, f64, f64)> {
        (0..count)
            .map(|k| {
                let t = k as f64 * DT;
                let (zb, ub) = base(t);
                (100 * k as u64, bodies.iter().map(|b| b.at(t, t_c, LX)).collect(), zb, ub)
            })
            .collect()
    }

    fn run(frames: &[(u64, Vec<Particle>, f64, f64)], config: PosthocConfig) -> Vec<CollisionRecord> {
        detect_collisions(
            frames.iter().map(|(s, ps, zb, ub)| PosthocFrame {
                timestep: *s,
                particles: ps,
                base_z: *zb,
                base_velocity: *ub,
            }),
            config,
        )
    }

    fn config() -> PosthocConfig {
        PosthocConfig::new(LX, LX, 0.75, 0.5, 0.9)
    }

    /// Two spheres approaching head-on along x at relative speed 1 (same y drift, so r̂ = x̂
    /// throughout), gap 0.0285 at t = 0: in the shell (|r| ≤ 1.01) first at frame 5
    /// (|r| = 1.0085), in contact at t_c = 7.125 frames, normal velocities swapped and A's spin
    /// changed; frame 8 (|r| = 1.0035, separating) is the post-collision sample. Run at two
    /// x offsets, one putting the pair across the periodic boundary.
    #[test]
    fn binary_pair_with_known_pre_and_post() {
        let t_c = 7.125 * DT;
        for offset in [2.0, LX - 0.6] {
            let a = Ballistic {
                id: 3,
                x0: Vec3::new(offset, 5.0, 5.0),
                v: Vec3::new(0.5, 0.1, 0.0),
                w: Vec3::new(0.0, 0.0, 2.0),
                v_post: Vec3::new(-0.5, 0.1, 0.0),
                w_post: Vec3::new(0.0, 0.0, -1.0),
            };
            let b = Ballistic {
                id: 8,
                x0: Vec3::new(offset + 1.0285, 5.0, 5.0),
                v: Vec3::new(-0.5, 0.1, 0.0),
                w: Vec3::zeros(),
                v_post: Vec3::new(0.5, 0.1, 0.0),
                w_post: Vec3::zeros(),
            };
            let fs = frames(&[b, a], t_c, 14, |_| (-10.0, 0.0));
            let records = run(&fs, config());
            assert_eq!(records.len(), 1, "offset {offset}: {records:?}");
            let r = &records[0];
            assert_eq!((r.step_begin, r.step_end), (500, 800));
            assert_eq!((r.i, r.j), (Body::Particle(3), Body::Particle(8)));
            assert!(r.binary);
            assert!(!r.overlap_seen);
            assert!((r.normal - Vec3::x()).norm() < 1e-12);
            assert!((r.pre.0.velocity - a.v).norm() < 1e-15 && (r.pre.0.angular_velocity - a.w).norm() < 1e-15);
            assert!((r.post.0.angular_velocity - a.w_post).norm() < 1e-15);
            assert!((r.post.1.velocity - b.v_post).norm() < 1e-15);
            // By hand: v_ij = (−1, 0, 0), v_n = 1; slip R x̂ × ω_A = 0.5 x̂ × 2ẑ = −ŷ, v_s = 1,
            // k̂_s = −ŷ; after, 0.5 x̂ × (−ẑ) = +0.5 ŷ, v_s*·k̂_s = −0.5, β = 0.5.
            let q = r.quantities;
            assert!((q.v_n - 1.0).abs() < 1e-12, "{q:?}");
            assert!((q.v_s - 1.0).abs() < 1e-12);
            assert!((q.v_s_post + 0.5).abs() < 1e-12);
            assert!((q.beta - 0.5).abs() < 1e-12);
            assert!((q.psi1 - 0.75 / 0.5).abs() < 1e-12);
            assert!((q.psi2 + 0.5 * 1.5).abs() < 1e-12);
            assert!((q.x - 3.5 * 0.5 * 1.9).abs() < 1e-12);
            assert!((q.e_n_measured - 1.0).abs() < 1e-12);
            assert!((r.e_n_post_normal - 1.0).abs() < 1e-12);
            // Both centres at z = 5 at the pre-collision sample: the contact point too.
            assert!((r.contact_z - 5.0).abs() < 1e-12, "{}", r.contact_z);
        }
    }

    /// A sphere falling at −1 onto a base rising at +0.3: approach 1.3 (0.0052 per frame),
    /// gap 0.03 at t = 0, in the shell (gap ≤ 0.01) first at frame 4 (0.0092), contact at
    /// 5.77 frames, then receding at 0.8 · 1.3: frame 6 (gap 0.00096) is the post sample. By hand, with the wall as i and
    /// r̂ = ẑ: slip before (0.4, 0, 0) + 0.5 ẑ × (0, −1, 0) = (0.9, 0, 0); after
    /// (0.1, 0, 0) + 0.5 ẑ × (0, 0.4, 0) = (−0.1, 0, 0): β = 1/9, e = 0.8.
    #[test]
    fn base_collision() {
        let u = 0.3;
        let (z0, gap0) = (1.0, 0.03);
        let t_c = gap0 / 1.3;
        let p = Ballistic {
            id: 1,
            x0: Vec3::new(5.0, 5.0, z0 + 0.5 + gap0),
            v: Vec3::new(0.4, 0.0, -1.0),
            w: Vec3::new(0.0, -1.0, 0.0),
            v_post: Vec3::new(0.1, 0.0, u + 0.8 * 1.3),
            w_post: Vec3::new(0.0, 0.4, 0.0),
        };
        let fs = frames(&[p], t_c, 20, |t| (z0 + u * t, u));
        let records = run(&fs, config());
        assert_eq!(records.len(), 1, "{records:?}");
        let r = &records[0];
        assert_eq!((r.step_begin, r.step_end), (400, 600));
        assert_eq!((r.i, r.j), (Body::Wall(Wall::Base), Body::Particle(1)));
        assert_eq!(r.i, Body::Wall(Wall::Base));
        assert_eq!(Wall::Base.name(), "base");
        assert!(r.binary && r.pre.0.is_wall());
        assert!((r.pre.0.velocity - Vec3::new(0.0, 0.0, u)).norm() < 1e-15);
        let q = r.quantities;
        assert!((q.v_n - 1.3).abs() < 1e-12, "{q:?}");
        assert!((q.v_s - 0.9).abs() < 1e-12);
        assert!((q.beta - 1.0 / 9.0).abs() < 1e-12);
        assert!((q.e_n_measured - 0.8).abs() < 1e-12);
        assert!((r.e_n_post_normal - 0.8).abs() < 1e-12);
        // The pre-collision sample is frame 4: the centre at z0 + 0.5 + gap0 − 4 Δt, its lowest
        // point (the contact point's height) 0.5 below.
        let lowest = z0 + gap0 - 4.0 * DT;
        assert!((r.contact_z - lowest).abs() < 1e-12, "contact z {} vs {lowest}", r.contact_z);
        // Without base detection nothing is found.
        assert!(run(&fs, PosthocConfig { base: false, ..config() }).is_empty());
    }

    /// A (left) and C (right) hit the resting B at the same time: both collisions are found
    /// and neither is binary. A fourth pair far away collides alone and is binary.
    #[test]
    fn triple_is_not_binary() {
        let t_c = 0.0285 / 0.5;
        let still = Vec3::zeros();
        let mk = |id, x: f64, y: f64, v: f64, v_post: f64| Ballistic {
            id,
            x0: Vec3::new(x, y, 5.0),
            v: Vec3::new(v, 0.0, 0.0),
            w: still,
            v_post: Vec3::new(v_post, 0.0, 0.0),
            w_post: still,
        };
        let bodies = [
            mk(0, 2.0, 2.0, 0.5, -0.5),
            mk(1, 3.0285, 2.0, 0.0, 0.0),
            mk(2, 4.057, 2.0, -0.5, 0.5),
            mk(10, 2.0, 7.0, 0.5, -0.5),
            mk(11, 3.0285, 7.0, 0.0, 0.0),
        ];
        let fs = frames(&bodies, t_c, 40, |_| (-10.0, 0.0));
        let mut records = run(&fs, config());
        records.sort_by_key(|r| match r.i {
            Body::Particle(id) => id,
            Body::Wall(_) => u64::MAX,
        });
        let pairs: Vec<_> = records.iter().map(|r| (r.i, r.j, r.binary)).collect();
        assert_eq!(
            pairs,
            vec![
                (Body::Particle(0), Body::Particle(1), false),
                (Body::Particle(1), Body::Particle(2), false),
                (Body::Particle(10), Body::Particle(11), true),
            ]
        );
    }

    /// Twelve pairs far apart, all ending in the same frame, are recorded in key order
    /// (by the ids of `i`, then `j`), whatever the hash order.
    #[test]
    fn simultaneous_collisions_in_key_order() {
        let t_c = 7.125 * DT;
        let mut bodies = Vec::new();
        // Ids chosen so that neither insertion order nor id order of the first body alone
        // gives the sorted order by accident.
        for k in 0..12u64 {
            let (x, y) = ((k % 4) as f64 * 2.5 + 0.2, (k / 4) as f64 * 3.0 + 1.0);
            let (a, b) = (100 - 7 * k, 200 + 13 * ((k * 5) % 12));
            let mk = |id, x0: f64, v: f64| Ballistic {
                id,
                x0: Vec3::new(x0, y, 5.0),
                v: Vec3::new(v, 0.0, 0.0),
                w: Vec3::zeros(),
                v_post: Vec3::new(-v, 0.0, 0.0),
                w_post: Vec3::zeros(),
            };
            bodies.push(mk(b, x + 1.0285, -0.5));
            bodies.push(mk(a, x, 0.5));
        }
        let fs = frames(&bodies, t_c, 14, |_| (-10.0, 0.0));
        let records = run(&fs, config());
        assert_eq!(records.len(), 12, "{records:?}");
        let keys: Vec<(Body, Body)> = records.iter().map(|r| (r.i, r.j)).collect();
        let mut sorted = keys.clone();
        sorted.sort_by_key(|(i, j)| match (i, j) {
            (Body::Particle(a), Body::Particle(b)) => (*a, *b),
            _ => (u64::MAX, 0),
        });
        assert_eq!(keys, sorted);
        assert!(records.iter().all(|r| r.step_end == 800));
    }

    /// A pair already overlapping in the first frame, separating and re-approaching inside
    /// the shell, is never recorded; once it has left the shell it can be detected again.
    #[test]
    fn overlapping_at_first_sight_is_excluded() {
        let mk = |z: f64, vz: f64, id| {
            let mut p = Particle::solid_sphere(id, Vec3::new(5.0, 5.0, z), Vec3::new(0.0, 0.0, vz), 0.5, 1.0);
            p.angular_velocity = Vec3::zeros();
            p
        };
        // Gap per frame of the pair (a at z = 5, b above): overlapping, then inside the shell
        // approaching, then outside, then approaching in the shell, then separated.
        let gaps = [(-0.001, 1.0), (0.005, -1.0), (0.002, 1.0), (0.02, -1.0), (0.008, -1.0), (0.004, 1.0)];
        let fs: Vec<_> = gaps
            .iter()
            .enumerate()
            .map(|(k, &(gap, vz))| (k as u64, vec![mk(5.0, 0.0, 0), mk(6.0 + gap, vz, 1)], -10.0, 0.0))
            .collect();
        let records = run(&fs, config());
        assert_eq!(records.len(), 1, "{records:?}");
        assert_eq!((records[0].step_begin, records[0].step_end), (4, 5));
    }
}
