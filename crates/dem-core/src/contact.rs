//! Contact kinematics and loads shared by every caller of a contact law: the engine's force
//! loops and the isolated binary collision ([`crate::collision`]). Pair and wall contacts are
//! built here and only here, so the two cannot drift apart.

use crate::Vec3;
use crate::boundary::Touch;
use crate::particle::Particle;
use dem_contact::{ContactForce, ContactModel, ContactPartner, ContactState};

/// A pair contact ready for the contact law: the state and the two lever arms (length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairContact {
    /// Geometry and kinematics, body i → body j.
    pub state: ContactState,
    /// Distance from i's centre to the contact point (length).
    pub lever_i: f64,
    /// Distance from j's centre to the contact point (length).
    pub lever_j: f64,
}

/// The contact between `pi` and `pj` whose minimum-image separation `x_j − x_i` is
/// `separation`, or `None` if they do not overlap. `dt` is the step the law advances by.
#[inline(always)]
pub fn pair_contact<M: ContactModel>(
    model: &M,
    pi: &Particle,
    pj: &Particle,
    separation: &Vec3,
    dt: f64,
) -> Option<PairContact> {
    let reach = pi.radius + pj.radius;
    let distance_sq = separation.norm_squared();
    if distance_sq >= reach * reach {
        return None;
    }
    let distance = distance_sq.sqrt();
    let normal = separation / distance;
    let overlap = reach - distance;
    let lever_i = model.lever_arm(pi.radius, overlap);
    let lever_j = model.lever_arm(pj.radius, overlap);
    let relative = pi.velocity - pj.velocity;
    let normal_velocity = relative.dot(&normal);
    let spin = lever_i * pi.angular_velocity + lever_j * pj.angular_velocity;
    let slip = (relative - normal_velocity * normal) + spin.cross(&normal);
    Some(PairContact {
        state: ContactState {
            normal,
            normal_overlap: overlap,
            normal_velocity,
            slip_velocity: slip,
            effective_mass: 1.0 / (pi.inverse_mass + pj.inverse_mass),
            effective_radius: pi.radius * pj.radius / reach,
            dt,
            relative_spin: pi.angular_velocity - pj.angular_velocity,
            radius_i: pi.radius,
            radius_j: pj.radius,
            first_id: pi.id,
            partner: ContactPartner::Particle(pj.id),
        },
        lever_i,
        lever_j,
    })
}

/// Force on i and torques on i and j from the law's answer `force` for `contact`; the force on
/// j is minus the force on i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairLoads {
    /// Force on i (force).
    pub force_on_i: Vec3,
    /// Torque on i (force × length).
    pub torque_on_i: Vec3,
    /// Torque on j (force × length).
    pub torque_on_j: Vec3,
}

/// Loads of a pair contact: lever arm `l_i n̂` from i's centre with force `F_t`, `−l_j n̂`
/// from j's with `−F_t`, so both torques are `l n̂ × F_t`; then the couple `C`
/// ([`ContactForce::couple`]) on i and `−C` on j. A couple with no non-zero component is not
/// added, so that laws without one give the torques bit for bit as before it existed.
#[inline(always)]
pub fn pair_loads(contact: &PairContact, force: &ContactForce) -> PairLoads {
    let normal = contact.state.normal;
    let n_cross_ft = normal.cross(&force.tangential);
    let mut loads = PairLoads {
        force_on_i: force.on_first(&normal),
        torque_on_i: contact.lever_i * n_cross_ft,
        torque_on_j: contact.lever_j * n_cross_ft,
    };
    if force.has_couple() {
        loads.torque_on_i += force.couple;
        loads.torque_on_j -= force.couple;
    }
    loads
}

/// A particle–wall contact: the state (particle = body i, wall = body j) and the particle's
/// lever arm (length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallContact {
    /// Geometry and kinematics, particle → wall.
    pub state: ContactState,
    /// Distance from the particle's centre to the contact point (length).
    pub lever: f64,
}

/// The contact between particle `p` and the wall of index `wall_index`, whose surface `touch`
/// found ([`Boundary::touch`](crate::Boundary::touch)) and which moves at `wall_velocity`
/// (length/time). The wall is an infinite-mass body that does not spin: `m* = m`, `R* = R`,
/// `R_j = ∞`, relative spin `ω_i`.
#[inline(always)]
pub fn wall_contact<M: ContactModel>(
    model: &M,
    p: &Particle,
    wall_index: usize,
    touch: &Touch,
    wall_velocity: &Vec3,
    dt: f64,
) -> WallContact {
    let Touch { normal, overlap } = *touch;
    let lever = model.wall_lever_arm(p.radius, overlap);
    let relative = p.velocity - wall_velocity;
    let normal_velocity = relative.dot(&normal);
    let slip = (relative - normal_velocity * normal) + lever * p.angular_velocity.cross(&normal);
    WallContact {
        state: ContactState {
            normal,
            normal_overlap: overlap,
            normal_velocity,
            slip_velocity: slip,
            effective_mass: 1.0 / p.inverse_mass,
            effective_radius: p.radius,
            dt,
            relative_spin: p.angular_velocity,
            radius_i: p.radius,
            radius_j: f64::INFINITY,
            first_id: p.id,
            partner: ContactPartner::Wall(wall_index),
        },
        lever,
    }
}

/// Force and torque on the particle of a wall contact: the torque is `l n̂ × F_t` plus the
/// couple ([`ContactForce::couple`]) when it has a non-zero component (as in [`pair_loads`]).
#[inline(always)]
pub fn wall_loads(contact: &WallContact, force: &ContactForce) -> (Vec3, Vec3) {
    let normal = contact.state.normal;
    let mut torque = contact.lever * normal.cross(&force.tangential);
    if force.has_couple() {
        torque += force.couple;
    }
    (force.on_first(&normal), torque)
}
