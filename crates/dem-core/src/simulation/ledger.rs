//! The energy ledger: the work done by every wall and by the contact forces, split into what
//! the springs store and what the dashpots and friction dissipate.
//!
//! # What is booked
//!
//! At each force evaluation `t_k` the power of each force on each particle is taken with the
//! particle's *full-step* velocity `v_k` (known after the integrator's closing stage) and
//! integrated in time by the trapezoidal rule, `W += (P_{k−1} + P_k) Δt / 2`. For velocity
//! Verlet the kinetic energy changes over a step by exactly `Δt (F_k + F_{k+1})·(v_k + v_{k+1})/4`
//! (as `v_{k+1} − v_k = (F_k + F_{k+1}) Δt/(2m)`), which differs from the trapezoid by
//! `−Δt (F_{k+1} − F_k)·(v_{k+1} − v_k)/4 = −(|F_{k+1}|² − |F_k|²) Δt²/(8m)`: a difference of
//! squares, so the sum over a run telescopes to its two ends. Gravity's work is not booked (the
//! potential energy is part of the mechanical energy instead); its trapezoid exceeds the fall
//! of the potential energy by `g·(F_{k+1} − F_k) Δt²/4`, which telescopes too. So the books
//! close exactly but for `Σ_i [g·ΔF_i Δt²/4 − Δ|F_i|² Δt²/(8 m_i) − Δ|τ_i|² Δt²/(8 I_i)]`
//! (changes between the ledger's start and now): `O(Δt²)`, and zero between two states of free
//! flight, whatever happened in between. Other integrators (Gear) close to their own order.
//!
//! Channels, per particle `i` with full-step velocity `v_i`, spin `ω_i`, force `F_i`, torque
//! `τ_i`, weight `m_i g` and `T_i` the sum of the tangential forces of its contacts:
//!
//! * **normal**: `(F_i − m_i g − T_i)·v_i`, the normal forces' power (springs and dashpots);
//! * **tangential**: `T_i·v_i + τ_i·ω_i`, the tangential forces' and couples' power (every
//!   torque on a particle is theirs);
//! * **wall `w`**: `F_w·u_w` for each contact with wall `w` moving at `u_w`: the work the wall
//!   does. A wall contact's own channels take the relative velocity, so `F_{w,n}·u_w` and
//!   `F_{w,t}·u_w` are taken off the normal and tangential channels: the three sum to the
//!   contact's power on the particle.
//!
//! Then, with `U_n` and `U_t` the energies stored in the normal and tangential springs of the
//! contacts in progress ([`dem_contact::ContactModel::elastic_energy`]),
//! `dissipated_normal = −W_n − ΔU_n` and `dissipated_friction = −W_t − ΔU_t`, and the
//! mechanical energy `E = KE + PE + U_n + U_t` obeys `ΔE = Σ_w W_w − D_n − D_t + O(Δt²)`
//! (`tests/tests/ledger.rs` measures the residual at two time steps).
//!
//! # Cost and determinism
//!
//! The ledger is off unless asked for ([`SimulationBuilder::energy_ledger`](super::SimulationBuilder::energy_ledger)); the step
//! loop is compiled twice, so a run without it executes exactly the code it did before the
//! ledger existed. With it, nothing is added per particle: each contact adds its tangential
//! force to `T` of its particles and, the first time in a step, lists them; each wall contact
//! books the wall's power; and when a step's forces are complete the listed particles are
//! booked, with the full-step velocities that the integrator's closing stage will give them
//! (computed on a copy, [`Integrator::post_force`]). A bed in free flight pays for its contacts
//! only. Sums are kept per particle block (the two blocks of the two-thread step,
//! `crate::neighbour::block_boundary`), each in the order its particles were listed, and added
//! at the end, so one and two threads give the same ledger bit for bit.

use super::{SetupError, Simulation};
use crate::Vec3;
use crate::boundary::Boundary;
use crate::contact::{pair_contact, wall_contact};
use crate::particle::Particle;
use dem_contact::{ContactForce, ContactModel, ElasticEnergy};
use dem_integrators::Integrator;
use serde::{Deserialize, Serialize};

/// The most walls the ledger books apart (one channel each).
pub const MAX_LEDGER_WALLS: usize = 8;

/// Power sums (energy/time) or, cumulated, works (energy) of the ledger's channels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LedgerChannels {
    /// Normal contact forces (springs and dashpots), on the bodies in relative motion.
    pub normal: f64,
    /// Tangential contact forces and couples.
    pub tangential: f64,
    /// Each wall's work on the particles (`walls[w]` for wall `w`).
    pub walls: [f64; MAX_LEDGER_WALLS],
}

impl LedgerChannels {
    /// `self + other`, channel by channel.
    #[inline]
    fn plus(&self, other: &LedgerChannels) -> LedgerChannels {
        let mut out = *self;
        out.normal += other.normal;
        out.tangential += other.tangential;
        for (a, b) in out.walls.iter_mut().zip(&other.walls) {
            *a += b;
        }
        out
    }
}

/// One particle block's books: the work so far and the power at the last completed force
/// evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LedgerBlock {
    /// Work of each channel from the start of the ledger to the last completed step (energy).
    pub work: LedgerChannels,
    /// Power of each channel at the last completed step (energy/time).
    pub power: LedgerChannels,
}

impl LedgerBlock {
    /// Completes a step of length `dt` (time) whose force evaluation has the powers `power`:
    /// the trapezoid from the last step's power adds to the work.
    #[inline]
    pub(super) fn close_step(&mut self, power: &LedgerChannels, dt: f64) {
        let sum = self.power.plus(power);
        self.work.normal += 0.5 * dt * sum.normal;
        self.work.tangential += 0.5 * dt * sum.tangential;
        for (w, s) in self.work.walls.iter_mut().zip(&sum.walls) {
            *w += 0.5 * dt * s;
        }
        self.power = *power;
    }

    /// Sets the power at the current state without adding work (the start of the ledger, or
    /// forces recomputed by hand).
    pub(super) fn set_power(&mut self, power: &LedgerChannels) {
        self.power = *power;
    }
}

/// The ledger's dynamic state, saved with the simulation's ([`crate::SimulationState`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LedgerState {
    /// The books of the particle blocks `[0, middle)` and `[middle, n)`.
    pub blocks: [LedgerBlock; 2],
    /// Spring energies when the ledger started (energy); `None` if the contact law does not
    /// give them.
    pub initial_elastic: Option<ElasticEnergy>,
    /// Mechanical energy `KE + PE + U` when the ledger started (energy; `U` counted as 0 if
    /// the law does not give it).
    pub initial_mechanical: f64,
}

/// The ledger as read at the current state ([`super::Simulation::energy_ledger`]): cumulative
/// works since the ledger started, the energies stored in the springs now, and the
/// dissipation they imply. Energies in the simulation's units (mass × length²/time²).
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyLedger {
    /// Work done on the particles by each wall, in the order of
    /// [`super::Simulation::walls`] (energy).
    pub wall_work: Vec<f64>,
    /// Work of the normal contact forces on the bodies, in relative motion (energy; negative:
    /// the dashpots take energy out).
    pub normal_work: f64,
    /// Work of the tangential contact forces and couples (energy).
    pub tangential_work: f64,
    /// Energy in the springs of the contacts in progress now; `None` if the contact law does
    /// not give it ([`dem_contact::ContactModel::elastic_energy`]).
    pub elastic: Option<ElasticEnergy>,
    /// The same when the ledger started.
    pub initial_elastic: Option<ElasticEnergy>,
    /// Mechanical energy `KE + PE + U` when the ledger started (energy).
    pub initial_mechanical: f64,
}

impl EnergyLedger {
    /// Energy dissipated by the normal dashpots since the ledger started (energy):
    /// `−W_n − ΔU_n`.
    pub fn dissipated_normal(&self) -> Option<f64> {
        let (now, start) = (self.elastic?, self.initial_elastic?);
        Some(-self.normal_work - (now.normal - start.normal))
    }

    /// Energy dissipated by friction (tangential springs, dashpots and sliding, and rolling
    /// couples) since the ledger started (energy): `−W_t − ΔU_t`.
    pub fn dissipated_friction(&self) -> Option<f64> {
        let (now, start) = (self.elastic?, self.initial_elastic?);
        Some(-self.tangential_work - (now.tangential - start.tangential))
    }

    /// Energy stored in the springs now (energy).
    pub fn elastic_total(&self) -> Option<f64> {
        self.elastic.map(|e| e.normal + e.tangential)
    }

    /// Total work of the walls (energy).
    pub fn total_wall_work(&self) -> f64 {
        self.wall_work.iter().sum()
    }

    /// What the books leave unexplained, given the mechanical energy `mechanical` (`KE + PE +
    /// U`, [`Simulation::mechanical_energy`]) now (energy): `E − E₀ − Σ W_w + D_n + D_t`, that
    /// is `ΔKE + ΔPE − Σ W_w − W_n − W_t` (the spring energies cancel against the dissipation's
    /// `−ΔU`; a law that does not give them counts them as 0 on both sides). For velocity
    /// Verlet it is exactly `Σ_i [g·ΔF_i Δt²/4 − Δ|F_i|² Δt²/(8 m_i) − Δ|τ_i|² Δt²/(8 I_i)]`, the
    /// changes taken between the start and now (module docs): `O(Δt²)`, and not accumulating.
    pub fn residual(&self, mechanical: f64) -> f64 {
        let stored = |e: Option<ElasticEnergy>| e.map_or(0.0, |e| e.normal + e.tangential);
        let stored_change = stored(self.elastic) - stored(self.initial_elastic);
        mechanical
            - self.initial_mechanical
            - stored_change
            - self.total_wall_work()
            - self.normal_work
            - self.tangential_work
    }
}

/// The per-particle book's storage ([`Book`]), kept between steps in the simulation's
/// scratch: empty without the ledger, and with it all zero between runs (every step books
/// and clears what it marked).
#[derive(Clone, Debug, Default)]
pub(super) struct LedgerScratch {
    pub(super) tangential: Vec<Vec3>,
    pub(super) touched: Vec<u8>,
    pub(super) lists: [Vec<u32>; 2],
}

impl LedgerScratch {
    /// Storage for `n` particles, cleared.
    pub(super) fn sized(n: usize) -> Self {
        Self { tangential: vec![Vec3::zeros(); n], touched: vec![0; n], lists: [Vec::new(), Vec::new()] }
    }

    /// The book over all particles, ledger blocks split at `split`.
    pub(super) fn whole(&mut self, split: usize) -> Book<'_> {
        Book {
            tangential: &mut self.tangential,
            touched: &mut self.touched,
            lists: &mut self.lists,
            first_block: 0,
            split,
            offset: 0,
        }
    }

    /// The books of the two particle blocks `[0, middle)` and `[middle, n)` (two threads).
    pub(super) fn sides(&mut self, middle: usize) -> (Book<'_>, Book<'_>) {
        let booked = middle.min(self.touched.len());
        let (tangential_0, tangential_1) = self.tangential.split_at_mut(booked);
        let (touched_0, touched_1) = self.touched.split_at_mut(booked);
        let (lists_0, lists_1) = self.lists.split_at_mut(1);
        (
            Book {
                tangential: tangential_0,
                touched: touched_0,
                lists: lists_0,
                first_block: 0,
                split: middle,
                offset: 0,
            },
            Book {
                tangential: tangential_1,
                touched: touched_1,
                lists: lists_1,
                first_block: 1,
                split: middle,
                offset: middle,
            },
        )
    }

    /// Moves the book into a new particle order (new index `k` holds old index `order[k]`),
    /// marks and lists included (a build re-sorts while a step's book is open).
    pub(super) fn reorder(&mut self, order: &[usize]) {
        if self.touched.is_empty() {
            return;
        }
        self.tangential = order.iter().map(|&k| self.tangential[k]).collect();
        self.touched = order.iter().map(|&k| self.touched[k]).collect();
        let mut new_index = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new as u32;
        }
        for list in &mut self.lists {
            for k in list.iter_mut() {
                *k = new_index[*k as usize];
            }
        }
    }
}

/// The per-particle book of the force evaluation in progress, over a run of particles
/// (`tangential[k]` and `touched[k]` belong to the particle of global index `offset + k`): the
/// sum of the tangential forces of each particle's contacts, a mark on every particle in
/// contact, and the marked particles' global indices in the order they were first marked, one
/// list per ledger block (`lists[b − first_block]` for block `b`; a particle of global index
/// `k` is in block `(k ≥ split) as usize`). Empty slices when the ledger is off.
pub(super) struct Book<'a> {
    pub(super) tangential: &'a mut [Vec3],
    pub(super) touched: &'a mut [u8],
    pub(super) lists: &'a mut [Vec<u32>],
    pub(super) first_block: usize,
    pub(super) split: usize,
    pub(super) offset: usize,
}

impl Book<'_> {
    /// A contact's tangential force `force` on the particle of local index `k`.
    #[inline(always)]
    pub(super) fn add(&mut self, k: usize, force: Vec3) {
        self.tangential[k] += force;
        if self.touched[k] == 0 {
            self.touched[k] = 1;
            let global = self.offset + k;
            self.lists[self.block(k) - self.first_block].push(global as u32);
        }
    }

    /// The ledger block of the particle of local index `k`.
    #[inline(always)]
    pub(super) fn block(&self, k: usize) -> usize {
        (self.offset + k >= self.split) as usize
    }

    /// The same book, borrowed again.
    pub(super) fn reborrow(&mut self) -> Book<'_> {
        Book {
            tangential: &mut *self.tangential,
            touched: &mut *self.touched,
            lists: &mut *self.lists,
            first_block: self.first_block,
            split: self.split,
            offset: self.offset,
        }
    }
}

/// Books every particle marked in `book` at the end of a force evaluation, block by block in
/// the order of the book's lists, into `sums[b]` for block `b`, and clears the book:
/// `particles[k]` (with integrator state `body_states[k]`) has global index `book.offset + k`.
/// A particle's full-step velocities are those the integrator's closing stage will give it,
/// computed on a copy ([`Integrator::post_force`]); its weight is `gravity × m`, the force the
/// evaluation started from.
pub(super) fn book_touched<I: Integrator>(
    integrator: &I,
    particles: &[Particle],
    body_states: &[I::BodyState],
    gravity: Vec3,
    dt: f64,
    book: &mut Book<'_>,
    sums: &mut [LedgerChannels; 2],
) {
    let stateless = std::mem::size_of::<I::BodyState>() == 0;
    for (slot, list) in book.lists.iter_mut().enumerate() {
        let block = book.first_block + slot;
        for &global in list.iter() {
            let k = global as usize - book.offset;
            let mut full = particles[k];
            let mut state = if stateless { I::BodyState::default() } else { body_states[k] };
            integrator.post_force(&mut full.body(), &mut state, dt);
            let tangential = book.tangential[k];
            let normal = full.force - gravity * full.mass() - tangential;
            let channels = &mut sums[block];
            channels.normal += normal.dot(&full.velocity);
            channels.tangential += tangential.dot(&full.velocity) + full.torque.dot(&full.angular_velocity);
            book.tangential[k] = Vec3::zeros();
            book.touched[k] = 0;
        }
        list.clear();
    }
}

/// Books a wall contact's force `force_on_particle` (of which `tangential` is tangential) with
/// wall `wall` moving at `wall_velocity` into `sums`: the wall's work, taken off the contact's
/// own channels (module docs).
#[inline(always)]
pub(super) fn book_wall(
    wall: usize,
    force_on_particle: Vec3,
    tangential: Vec3,
    wall_velocity: Vec3,
    sums: &mut LedgerChannels,
) {
    let power = force_on_particle.dot(&wall_velocity);
    let tangential_power = tangential.dot(&wall_velocity);
    sums.walls[wall.min(MAX_LEDGER_WALLS - 1)] += power;
    sums.normal -= power - tangential_power;
    sums.tangential -= tangential_power;
}

/// Books a contact of the particle of local index `index` with wall `wall` in state `state`
/// whose law answered `force`: its tangential force into `book`, the wall's power into `sums`
/// ([`book_wall`]). Out of line: wall contacts are rare in a pass, and the fused pass keeps
/// its registers (inlined, the ledger's pointers cost the pass a few instructions per particle).
#[cold]
#[inline(never)]
pub(super) fn book_wall_contact(
    book: &mut Book<'_>,
    sums: &mut PassBooks,
    wall: usize,
    index: usize,
    force: &ContactForce,
    normal: &Vec3,
    state: &crate::boundary::WallState,
) {
    let wall_velocity = state.velocity_vector();
    book.add(index, force.tangential);
    let block = &mut sums[book.block(index)];
    book_wall(wall, force.on_first(normal), force.tangential, wall_velocity, block);
}

/// The wall contacts' powers of one pass, per ledger block.
pub(super) type PassBooks = [LedgerChannels; 2];

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Starts the energy ledger at the current state ([`SimulationBuilder::energy_ledger`](super::SimulationBuilder::energy_ledger)
    /// calls it at time 0): the forces are recomputed as at set-up (the same forces, bit for
    /// bit, with the histories untouched) to book their powers, and the spring and mechanical
    /// energies now are the ledger's origin. Fails with more than [`MAX_LEDGER_WALLS`] walls.
    pub(super) fn start_energy_ledger(&mut self) -> Result<(), SetupError> {
        if self.walls.len() > MAX_LEDGER_WALLS {
            return Err(SetupError::OutOfRange {
                name: "walls (with the energy ledger)",
                value: self.walls.len() as f64,
                allowed: "at most 8",
            });
        }
        let n = self.particles.len();
        self.scratch.ledger = LedgerScratch::sized(n);
        self.ledger = Some(LedgerState::default());
        self.compute_forces()?;
        let initial_elastic = self.elastic_energy();
        let initial_mechanical = self.mechanical_energy();
        if let Some(ledger) = &mut self.ledger {
            ledger.initial_elastic = initial_elastic;
            ledger.initial_mechanical = initial_mechanical;
        }
        Ok(())
    }

    /// Whether the energy ledger is kept ([`SimulationBuilder::energy_ledger`](super::SimulationBuilder::energy_ledger)).
    pub fn has_energy_ledger(&self) -> bool {
        self.ledger.is_some()
    }

    /// The energy ledger at the current state, `None` if it is not kept: the works since it
    /// started and the spring energies now (module docs of `simulation::ledger` for what is
    /// booked and how exactly). Between runs the books are complete up to the current step.
    /// Reading it walks the pair list and the walls' contacts once (for the spring energies).
    pub fn energy_ledger(&self) -> Option<EnergyLedger> {
        let state = self.ledger.as_ref()?;
        let [a, b] = &state.blocks;
        let walls = self.walls.len();
        Some(EnergyLedger {
            wall_work: (0..walls).map(|w| a.work.walls[w] + b.work.walls[w]).collect(),
            normal_work: a.work.normal + b.work.normal,
            tangential_work: a.work.tangential + b.work.tangential,
            elastic: self.elastic_energy(),
            initial_elastic: state.initial_elastic,
            initial_mechanical: state.initial_mechanical,
        })
    }

    /// The energy stored in the springs of the contacts in progress at the current state
    /// (energy; pairs of the list and wall contacts, from their stored histories), or `None` if
    /// the contact law does not give it for some contact
    /// ([`ContactModel::elastic_energy`]).
    pub fn elastic_energy(&self) -> Option<ElasticEnergy> {
        let mut total = ElasticEnergy::default();
        let mut add = |e: ElasticEnergy| {
            total.normal += e.normal;
            total.tangential += e.tangential;
        };
        for (pair, history) in self.neighbours.pairs.iter().zip(&self.neighbours.histories) {
            let (pi, pj) = (&self.particles[pair.i as usize], &self.particles[pair.j as usize]);
            let separation = self.domain.separation(&pi.position, &pj.position);
            if let Some(contact) = pair_contact(&self.model, pi, pj, &separation, 0.0) {
                add(self.model.elastic_energy(&contact.state, history)?);
            }
        }
        let time = self.time();
        for (w, wall) in self.walls.iter().enumerate() {
            let state = wall.state(time);
            for (p, history) in self.particles.iter().zip(&self.wall_histories[w]) {
                if let Some(touch) = wall.touch(&state, &p.position, p.radius) {
                    let contact = wall_contact(wall.law(), p, w, &touch, &state.velocity, 0.0);
                    add(wall.law().elastic_energy(&contact.state, history)?);
                }
            }
        }
        Some(total)
    }

    /// Mechanical energy at the current state (energy): kinetic (translation and rotation,
    /// `m v²/2 + I ω²/2`), potential in gravity (`−m g·x`, zero at the origin) and the springs'
    /// ([`Simulation::elastic_energy`], counted as 0 if the law does not give it). With the
    /// energy ledger its change is the walls' work less the dissipation
    /// ([`EnergyLedger::residual`]). Velocities are full-step values between runs.
    pub fn mechanical_energy(&self) -> f64 {
        let mut energy = 0.0;
        for p in &self.particles {
            let mass = p.mass();
            let inertia = 1.0 / p.inverse_inertia;
            energy += 0.5 * mass * p.velocity.norm_squared() + 0.5 * inertia * p.angular_velocity.norm_squared()
                - mass * self.gravity.dot(&p.position);
        }
        energy + self.elastic_energy().map_or(0.0, |e| e.normal + e.tangential)
    }
}
