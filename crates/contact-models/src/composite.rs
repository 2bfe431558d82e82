//! A contact law built from a normal part, a tangential part and a rolling part:
//! the normal force feeds the tangential part's Coulomb bound; the rolling part adds a couple;
//! the history is the tangential part's.

use crate::normal::NormalLaw;
use crate::rolling::{NoRolling, RollingLaw};
use crate::tangential::TangentialLaw;
use crate::{ContactForce, ContactModel, ContactState, ElasticEnergy};

/// Contact law `N + T + R`: normal force from `N`, tangential force from `T` bounded by `N`'s
/// force, couple from `R` (none by default). Monomorphised into the engine's force loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Composite<N, T, R = NoRolling> {
    /// Normal part.
    pub normal: N,
    /// Tangential part.
    pub tangential: T,
    /// Rolling part: the couple of [`crate::ContactForce::couple`].
    pub rolling: R,
}

impl<N: NormalLaw, T: TangentialLaw, R: RollingLaw> ContactModel for Composite<N, T, R> {
    type History = T::History;

    #[inline(always)]
    fn force(&self, contact: &ContactState, history: &mut T::History) -> ContactForce {
        let normal = self.normal.normal_force(contact);
        let (tangential, sliding) = self.tangential.tangential_force(contact, normal, history);
        let couple = self.rolling.couple(contact, &self.normal);
        ContactForce { normal, tangential, sliding, couple }
    }

    fn contact_time(&self, effective_mass: f64, effective_radius: f64, impact_speed: f64) -> f64 {
        self.normal.contact_time(effective_mass, effective_radius, impact_speed)
    }

    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        self.tangential.lever_arm(radius, normal_overlap)
    }

    #[inline]
    fn history_loaded(&self, history: &T::History) -> bool {
        self.tangential.history_loaded(history)
    }

    /// The normal part's spring energy plus the tangential part's (both must say).
    fn elastic_energy(&self, contact: &ContactState, history: &T::History) -> Option<ElasticEnergy> {
        Some(ElasticEnergy {
            normal: self.normal.elastic_energy(contact)?,
            tangential: self.tangential.elastic_energy(contact, history)?,
        })
    }
}
