//! Laws for boundaries: the smooth linear law (a frictionless spring and dashpot, the paper's
//! elastic lid) and [`WallLaw`], the choice between it and a particle law that a set of
//! boundaries of mixed laws shares.

use crate::composite::Composite;
use crate::damping::NormalDamping;
use crate::normal::LinearNormal;
use crate::rolling::NoRolling;
use crate::tangential::Frictionless;
use crate::{ContactForce, ContactModel, ContactState, ElasticEnergy, ParameterError};
use serde::{Deserialize, Serialize};

/// A smooth (frictionless) linear spring–dashpot: `F_n = k_n δ + c_n dδ/dt`, no tangential
/// force, no couple and no history. With restitution 1 it is elastic: the paper's lid.
pub type SmoothLinear = Composite<LinearNormal, Frictionless, NoRolling>;

impl Composite<LinearNormal, Frictionless, NoRolling> {
    /// A smooth linear law of stiffness `k_n` (force per length) and normal damping `damping`;
    /// errors name the parameter.
    pub fn smooth(stiffness: f64, damping: NormalDamping) -> Result<Self, ParameterError> {
        Ok(Composite { normal: LinearNormal::new(stiffness, damping)?, tangential: Frictionless, rolling: NoRolling })
    }

    /// The elastic smooth law of stiffness `k_n` (force per length): restitution 1, no
    /// dashpot.
    pub fn elastic(stiffness: f64) -> Result<Self, ParameterError> {
        Self::smooth(stiffness, NormalDamping::Restitution(1.0))
    }
}

/// The law of one boundary in a set whose boundaries share one type
/// (`dem_core::AnyWall<WallLaw<M>>`): the particle law's type `M` with the boundary's own
/// parameters, or a smooth linear law. The choice is one branch per wall contact.
#[derive(Clone, Debug, PartialEq)]
pub enum WallLaw<M> {
    /// A law of the particles' type (its own parameters: friction, stiffness, ...).
    Model(M),
    /// A smooth linear law.
    Smooth(SmoothLinear),
}

/// The history of a [`WallLaw`] contact: the particle law's history, and whether the contact
/// is in progress. The flag lets an engine see a smooth contact (which has no history of its
/// own) begin and end, as it sees every other contact: by the history turning loaded and
/// being reset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLawHistory<H> {
    /// The particle law's history (left at its default by a smooth contact).
    pub inner: H,
    /// Set by every force evaluation: the contact is in progress.
    pub touching: bool,
}

impl<M: ContactModel> ContactModel for WallLaw<M> {
    type History = WallLawHistory<M::History>;

    #[inline(always)]
    fn force(&self, contact: &ContactState, history: &mut Self::History) -> ContactForce {
        history.touching = true;
        match self {
            WallLaw::Model(m) => m.force(contact, &mut history.inner),
            WallLaw::Smooth(s) => s.force(contact, &mut ()),
        }
    }

    fn contact_time(&self, effective_mass: f64, effective_radius: f64, impact_speed: f64) -> f64 {
        match self {
            WallLaw::Model(m) => m.contact_time(effective_mass, effective_radius, impact_speed),
            WallLaw::Smooth(s) => s.contact_time(effective_mass, effective_radius, impact_speed),
        }
    }

    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        match self {
            WallLaw::Model(m) => m.lever_arm(radius, normal_overlap),
            WallLaw::Smooth(s) => s.lever_arm(radius, normal_overlap),
        }
    }

    #[inline]
    fn wall_lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        match self {
            WallLaw::Model(m) => m.wall_lever_arm(radius, normal_overlap),
            WallLaw::Smooth(s) => s.wall_lever_arm(radius, normal_overlap),
        }
    }

    /// Always: the flag is history.
    #[inline]
    fn has_history(&self) -> bool {
        true
    }

    /// The flag (set whenever the contact is in progress, so it answers for the inner history
    /// too).
    #[inline]
    fn history_loaded(&self, history: &Self::History) -> bool {
        history.touching
    }

    fn elastic_energy(&self, contact: &ContactState, history: &Self::History) -> Option<ElasticEnergy> {
        match self {
            WallLaw::Model(m) => m.elastic_energy(contact, &history.inner),
            WallLaw::Smooth(s) => s.elastic_energy(contact, &()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LsdParameters;
    use approx::assert_relative_eq;

    /// The elastic smooth law: `F = k δ` whatever the normal and slip velocities, no
    /// tangential force; contact time `π √(m/k)` (half a period of the undamped spring).
    #[test]
    fn elastic_smooth_is_a_bare_spring() {
        let law = SmoothLinear::elastic(2.0e6).unwrap();
        let mut c = ContactState::head_on(1.5e-3, 0.8, 0.5, 1e-5);
        c.normal_velocity = -3.0;
        c.slip_velocity = crate::Vec3::new(0.4, -0.2, 0.0);
        let f = law.force(&c, &mut ());
        assert_eq!(f.normal, 2.0e6 * 1.5e-3);
        assert_eq!(f.tangential, crate::Vec3::zeros());
        // It slips, so it slides (μ = 0); without slip it does not.
        assert!(f.sliding && !f.has_couple());
        c.slip_velocity = crate::Vec3::zeros();
        assert!(!law.force(&c, &mut ()).sliding);
        let expected = std::f64::consts::PI * (0.8f64 / 2.0e6).sqrt();
        assert_relative_eq!(law.contact_time(0.8, 0.5, 1.0), expected, max_relative = 1e-12);
        assert!(SmoothLinear::elastic(-1.0).is_err());
    }

    /// `WallLaw` forwards to the law it holds: the particle law's force and history, or the
    /// smooth law's without touching the history.
    #[test]
    fn wall_law_forwards() {
        let lsd = LsdParameters::paper().build().unwrap();
        let mut c = ContactState::head_on(1e-4, 0.5, 0.5, 1e-6);
        c.slip_velocity = crate::Vec3::new(0.3, 0.0, 0.0);
        let (mut h1, mut h2) = (Default::default(), WallLawHistory::default());
        let direct = lsd.force(&c, &mut h1);
        let wall = WallLaw::Model(lsd);
        assert!(!wall.history_loaded(&h2));
        let wrapped = wall.force(&c, &mut h2);
        assert_eq!(direct, wrapped);
        assert_eq!(h1, h2.inner);
        assert!(wall.history_loaded(&h2));
        let smooth = WallLaw::<crate::LinearSpringDashpot>::Smooth(SmoothLinear::elastic(1e8).unwrap());
        let mut h3 = WallLawHistory::default();
        let f = smooth.force(&c, &mut h3);
        assert_eq!(f.normal, 1e8 * 1e-4);
        // The smooth contact is seen in progress; the particle law's history is untouched.
        assert!(smooth.history_loaded(&h3) && h3.inner == Default::default());
    }
}
