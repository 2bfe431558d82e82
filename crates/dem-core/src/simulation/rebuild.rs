//! The neighbour-list build: its preparation pass, spatial re-ordering and the wall-proximity flags.

use super::Simulation;
use super::SimulationError;
use super::pass::finite_sum;
use super::walls::WallHistory;
use super::walls::proximity_bits;
use crate::boundary::Boundary;
use crate::domain::PeriodicBox;
use crate::neighbour::{Ahead, GridShape, SearchSplit, block_boundary};
use crate::particle::Particle;
use dem_contact::ContactModel;
use dem_integrators::Integrator;

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Checks the particles finite, wraps the positions into the box and rebuilds the
    /// neighbour list; every [`spatial_sort_interval`](Self::set_spatial_sort_interval)-th
    /// build first re-orders the particles by cell. `warm` (a two-thread run): the pool's
    /// thread takes half of the work and spins between its parts ([`StepPool::keep_warm`](crate::pool::StepPool::keep_warm)).
    ///
    /// On a non-finite particle it fails before the build, with the list, the proximity
    /// flags and that particle as they were; the other particles' positions may be wrapped
    /// by then (a particle that so crossed the box is flagged far at the next step, and a
    /// build follows).
    pub(super) fn rebuild(&mut self, warm: bool) -> Result<(), SimulationError> {
        let builds = self.neighbours.builds();
        let sorting = self.sort_interval > 0 && builds > 0 && builds % self.sort_interval == 0;
        // Without a re-ordering the wall proximity is known before the build: the wrapped
        // heights are the reference heights of the build to come.
        let ahead = match self.prepare_build(!sorting, warm) {
            Ok(ahead) => ahead,
            Err(e) => {
                // The list stays as it was: so must the proximity flags made from it.
                self.update_wall_proximity();
                return Err(e);
            }
        };
        if sorting {
            let order = self.neighbours.spatial_order(&self.particles, &self.domain);
            self.scratch.order.clear();
            self.scratch.order.extend(order.iter().map(|&k| k as usize));
            let order = std::mem::take(&mut self.scratch.order);
            self.reorder(&order);
            self.scratch.order = order;
        }
        let split = match &self.pool {
            Some(pool) => SearchSplit::Step { pool, keep_warm: warm },
            None => SearchSplit::Serial,
        };
        self.neighbours.rebuild_split(&self.particles, &self.domain, split, Some(ahead));
        if sorting {
            self.update_wall_proximity();
        }
        Ok(())
    }

    /// The start of a build: every position wrapped into the box and checked finite, the
    /// largest radius found, and with `proximity` [`Simulation::near_walls`](super::Simulation::near_walls) set from the
    /// wrapped heights and each particle's column of the neighbour grid computed (for the
    /// largest radius of the last build: [`NeighbourList::columns_ahead`](crate::neighbour::NeighbourList::columns_ahead)), in one pass over
    /// the records (five passes of about 15–50 µs each at N = 6400 before); in a two-thread
    /// run each thread takes one particle block. `proximity` is false before a spatial
    /// re-ordering, which invalidates both.
    pub(super) fn prepare_build(&mut self, proximity: bool, warm: bool) -> Result<Ahead, SimulationError> {
        let n = self.particles.len();
        let many_walls = self.walls.len() > MAX_PROXIMITY_WALLS;
        self.near_walls.clear();
        self.near_walls.resize(n, if many_walls { u8::MAX } else { 0 });
        let margin = self.neighbours.skin();
        let ahead = if proximity { self.neighbours.columns_ahead(&self.domain, n) } else { None };
        let (columns_for, column_shape, columns) = match ahead {
            Some((radius, shape, buffer)) => (Some(radius), Some(shape), buffer),
            None => (None, None, &mut [][..]),
        };
        let prepare = PrepareBuild {
            domain: self.domain,
            walls: &self.walls,
            margin,
            proximity: proximity && !many_walls,
            column_shape,
        };
        let mut histories: [&[WallHistory<B>]; MAX_PROXIMITY_WALLS] = Default::default();
        for (slot, h) in histories.iter_mut().zip(&self.wall_histories) {
            *slot = h;
        }
        let (first_bad, max_radius) = match &self.pool {
            Some(pool) if warm && n >= 2 => {
                let middle = block_boundary(n);
                let (particles_0, particles_1) = self.particles.split_at_mut(middle);
                let (near_0, near_1) = self.near_walls.split_at_mut(middle);
                let (columns_0, columns_1) = columns.split_at_mut(middle.min(columns.len()));
                let (mut histories_0, mut histories_1) = (histories, histories);
                for ((h, h0), h1) in histories.iter().zip(&mut histories_0).zip(&mut histories_1) {
                    (*h0, *h1) = h.split_at(middle.min(h.len()));
                }
                let prepare = &prepare;
                let ((bad_1, radius_1), (bad_0, radius_0)) = pool.join(
                    move || prepare.block(particles_1, near_1, columns_1, &histories_1),
                    move || prepare.block(particles_0, near_0, columns_0, &histories_0),
                );
                // The search follows within microseconds.
                pool.keep_warm();
                (bad_0.or(bad_1.map(|k| k + middle)), radius_0.max(radius_1))
            }
            _ => prepare.block(&mut self.particles, &mut self.near_walls, columns, &histories),
        };
        match first_bad {
            None => Ok(Ahead { max_radius, columns_for }),
            Some(k) => Err(self.non_finite_error(k)),
        }
    }

    /// Recomputes [`Simulation::near_walls`](super::Simulation::near_walls) from the reference positions of the last build
    /// and the wall histories.
    pub(super) fn update_wall_proximity(&mut self) {
        let margin = self.neighbours.skin();
        let reference = self.neighbours.reference_positions();
        self.near_walls.clear();
        if self.walls.len() > MAX_PROXIMITY_WALLS {
            self.near_walls.resize(self.particles.len(), u8::MAX);
            return;
        }
        for (index, (p, z)) in self.particles.iter().zip(reference).enumerate() {
            let loaded = |w: usize| self.wall_histories[w][index];
            self.near_walls.push(proximity_bits(&self.walls, loaded, p.radius, z, margin));
        }
    }

    /// Re-orders the particles in memory by neighbour cell (columns of the x–y plane, then height),
    /// for cache locality. Global ids, pair and wall histories follow the particles; the
    /// trajectory is unchanged up to the order of floating-point additions of forces.
    pub fn sort_spatially(&mut self) {
        for p in &mut self.particles {
            self.domain.wrap(&mut p.position);
        }
        let order: Vec<usize> =
            self.neighbours.spatial_order(&self.particles, &self.domain).iter().map(|&k| k as usize).collect();
        self.reorder(&order);
        self.neighbours.rebuild(&self.particles, &self.domain);
        self.update_wall_proximity();
    }

    /// Re-orders the particles: new index `k` holds the particle that had index `order[k]`.
    /// `order` must be a permutation of `0..n`.
    pub fn permute(&mut self, order: &[usize]) {
        assert_eq!(order.len(), self.particles.len(), "permutation length");
        // The cell search needs positions inside the box: one that has drifted across an edge
        // since the last build would miss its neighbours across that edge.
        for p in &mut self.particles {
            self.domain.wrap(&mut p.position);
        }
        self.reorder(order);
        self.neighbours.rebuild(&self.particles, &self.domain);
        self.update_wall_proximity();
    }

    /// Moves particles and wall histories into `order`, keeping the pair histories by id for
    /// the next build (which the caller makes).
    pub(super) fn reorder(&mut self, order: &[usize]) {
        self.neighbours.detach(&self.particles);
        let mut moved = std::mem::take(&mut self.scratch.particles);
        moved.clear();
        moved.extend(order.iter().map(|&k| self.particles[k]));
        self.scratch.particles = std::mem::replace(&mut self.particles, moved);
        for histories in &mut self.wall_histories {
            self.scratch.histories.clear();
            self.scratch.histories.extend(order.iter().map(|&k| histories[k]));
            std::mem::swap(histories, &mut self.scratch.histories);
        }
        self.scratch.far_copy.clear();
        self.scratch.far_copy.extend(order.iter().map(|&k| self.scratch.far[k]));
        std::mem::swap(&mut self.scratch.far, &mut self.scratch.far_copy);
        // The ledger's book of the step in progress follows its particles.
        self.scratch.ledger.reorder(order);
        self.scratch.body_states.clear();
        self.scratch.body_states.extend(order.iter().map(|&k| self.body_states[k]));
        std::mem::swap(&mut self.body_states, &mut self.scratch.body_states);
        // The step's worst contacts, named by index in its error, follow their particles.
        let new_index = |old: usize| order.iter().position(|&k| k == old).expect("a permutation");
        self.scratch.worst_wall = self.scratch.worst_wall.map(|(w, p)| (w, new_index(p)));
        self.scratch.worst_pair = self.scratch.worst_pair.map(|(i, j)| (new_index(i), new_index(j)));
    }
}

/// The most walls whose proximity [`Simulation::near_walls`](super::Simulation::near_walls) records (one bit each); with
/// more, every particle visits every wall.
pub(super) const MAX_PROXIMITY_WALLS: usize = 8;

/// The per-particle work at the start of a build ([`Simulation::prepare_build`](super::Simulation::prepare_build)).
pub(super) struct PrepareBuild<'a, B> {
    pub(super) domain: PeriodicBox,
    pub(super) walls: &'a [B],
    /// The proximity margin: the skin (length).
    pub(super) margin: f64,
    /// Set the proximity bits (else left as they are).
    pub(super) proximity: bool,
    /// Compute each particle's column for this shape ([`NeighbourList::columns_ahead`](crate::neighbour::NeighbourList::columns_ahead)).
    pub(super) column_shape: Option<GridShape>,
}

impl<B: Boundary> PrepareBuild<'_, B> {
    /// Over a block: `near[k]`, `columns[k]` (empty without a column shape) and
    /// `histories[w][k]` belong to `particles[k]`. Returns the first particle (index in the
    /// block) that was not finite, and the largest radius (of the finite ones). Particles not
    /// finite are left untouched (their state is reported as it was).
    pub(super) fn block(
        &self,
        particles: &mut [Particle],
        near: &mut [u8],
        columns: &mut [u32],
        histories: &[&[WallHistory<B>]],
    ) -> (Option<usize>, f64) {
        let (mut first_bad, mut max_radius) = (None, 0.0f64);
        for (k, (p, near)) in particles.iter_mut().zip(near).enumerate() {
            if !finite_sum(p) {
                first_bad.get_or_insert(k);
                continue;
            }
            self.domain.wrap(&mut p.position);
            max_radius = max_radius.max(p.radius);
            if self.proximity {
                *near = proximity_bits(self.walls, |w| histories[w][k], p.radius, &p.position, self.margin);
            }
            if let Some(shape) = &self.column_shape {
                columns[k] = shape.column_of(&p.position);
            }
        }
        (first_bad, max_radius)
    }
}
