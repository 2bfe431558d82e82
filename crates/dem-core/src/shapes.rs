//! Boundaries of other shapes than the horizontal plane: a plane of any orientation, a
//! vertical cylinder the particles fill, a triangle mesh ([`crate::mesh`]), and [`AnyWall`],
//! the one type that holds any of them (a scenario's walls of several kinds).
//!
//! Each translates rigidly with its [`WallMotion`] and has its own contact law `L`. A geometry
//! chosen at run time (a scenario's boundary kind registered by another crate) is a
//! [`WallShape`] trait object inside a [`ShapeWall`], one of [`AnyWall`]'s variants.

use crate::Vec3;
use crate::boundary::{Boundary, PlaneWall, Touch, WallMotion, WallState};
use crate::mesh::TriangleMesh;
use dem_contact::ContactModel;
use std::sync::Arc;

/// Errors in a boundary's geometry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShapeError {
    /// A length or vector out of range, by name.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// The parameter as a user writes it.
        name: &'static str,
        /// The rejected value (a vector's norm for a vector).
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// The [`Boundary`] accessors of a shape that stores its `name`, `law` and `motion` as fields.
macro_rules! stored_parts {
    () => {
        fn name(&self) -> &str {
            &self.name
        }

        #[inline(always)]
        fn law(&self) -> &L {
            &self.law
        }

        fn motion(&self) -> &WallMotion {
            &self.motion
        }
    };
}

/// A plane of any orientation through `point` with unit normal `normal` pointing into the
/// particles' side (an inclined floor, a side wall of a walled box).
#[derive(Clone, Debug)]
pub struct Plane<L> {
    /// Name used in outputs and errors.
    pub name: String,
    point: Vec3,
    normal: Vec3,
    /// Motion of the plane (a velocity within the plane slides it within itself).
    pub motion: WallMotion,
    /// Contact law between a particle (body i) and the plane (body j).
    pub law: L,
}

impl<L> Plane<L> {
    /// The plane through `point` (length) with inward normal `normal` (any non-zero length:
    /// it is normalised).
    pub fn new(
        name: impl Into<String>,
        point: Vec3,
        normal: Vec3,
        motion: WallMotion,
        law: L,
    ) -> Result<Self, ShapeError> {
        let length = normal.norm();
        if !(length > 0.0 && length.is_finite()) {
            return Err(ShapeError::OutOfRange { name: "normal", value: length, allowed: "a finite, non-zero vector" });
        }
        if !point.iter().all(|c| c.is_finite()) {
            return Err(ShapeError::OutOfRange { name: "point", value: point.norm(), allowed: "finite coordinates" });
        }
        Ok(Self { name: name.into(), point, normal: normal / length, motion, law })
    }

    /// A point of the plane at its reference placement (length).
    pub fn point(&self) -> Vec3 {
        self.point
    }

    /// The unit normal into the particles' side.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }
}

impl<L: ContactModel> Boundary for Plane<L> {
    type Law = L;

    stored_parts!();

    #[inline]
    fn state(&self, t: f64) -> WallState {
        self.motion.state(self.point.z, t)
    }

    /// Signed distance `s = n̂·(x − p − u)` (`u` the displacement), overlap `R − s`, contact
    /// normal `−n̂`.
    #[inline(always)]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        let distance = self.normal.dot(&(centre - self.point - state.displacement));
        let overlap = radius - distance;
        (overlap > 0.0).then(|| Touch { normal: -self.normal, overlap })
    }

    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        self.normal.dot(&(point - self.point))
    }
}

/// A vertical circular cylinder of radius `R` about the axis through `center` (its x and y;
/// the axis is parallel to z), the particles inside: a container's side wall. Infinite along
/// the axis (a base and a lid close it).
#[derive(Clone, Debug)]
pub struct Cylinder<L> {
    /// Name used in outputs and errors.
    pub name: String,
    center: Vec3,
    radius: f64,
    /// Motion of the cylinder (vertically it slides along itself: the contacts' slip sees it).
    pub motion: WallMotion,
    /// Contact law between a particle (body i) and the wall (body j).
    pub law: L,
}

impl<L> Cylinder<L> {
    /// The cylinder of radius `radius` (length, > 0) about the vertical axis through `center`
    /// (length; its z is the reference height reported in [`WallState::height`]).
    pub fn new(
        name: impl Into<String>,
        center: Vec3,
        radius: f64,
        motion: WallMotion,
        law: L,
    ) -> Result<Self, ShapeError> {
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(ShapeError::OutOfRange { name: "radius", value: radius, allowed: "a finite value > 0" });
        }
        if !center.iter().all(|c| c.is_finite()) {
            return Err(ShapeError::OutOfRange { name: "center", value: center.norm(), allowed: "finite coordinates" });
        }
        Ok(Self { name: name.into(), center, radius, motion, law })
    }

    /// A point of the axis at the reference placement (length).
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// The radius (length).
    pub fn radius(&self) -> f64 {
        self.radius
    }
}

impl<L: ContactModel> Boundary for Cylinder<L> {
    type Law = L;

    stored_parts!();

    #[inline]
    fn state(&self, t: f64) -> WallState {
        self.motion.state(self.center.z, t)
    }

    /// With `ρ` the distance of the centre from the (displaced) axis, the signed distance to
    /// the wall is `R_c − ρ`: overlap `R − (R_c − ρ)`, normal radially outwards (from the
    /// particle to the wall).
    #[inline(always)]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        let dx = centre.x - self.center.x - state.displacement.x;
        let dy = centre.y - self.center.y - state.displacement.y;
        let rho = (dx * dx + dy * dy).sqrt();
        let overlap = radius - (self.radius - rho);
        if overlap <= 0.0 {
            return None;
        }
        // On the axis itself (possible only for a cylinder narrower than the particle) any
        // radial direction is as good as another.
        let normal = if rho > 0.0 { Vec3::new(dx / rho, dy / rho, 0.0) } else { Vec3::x() };
        Some(Touch { normal, overlap })
    }

    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        let (dx, dy) = (point.x - self.center.x, point.y - self.center.y);
        self.radius - (dx * dx + dy * dy).sqrt()
    }
}

/// A triangle mesh ([`TriangleMesh`], for example read from STL) as a boundary: the particles
/// are on the side its triangles' normals point to. One contact per particle: where a sphere
/// touches an edge or a vertex several triangles share, the nearest point of the mesh is the
/// contact ([`TriangleMesh::closest`]).
#[derive(Clone, Debug)]
pub struct MeshWall<L> {
    /// Name used in outputs and errors.
    pub name: String,
    /// The triangles at the reference placement (shared, not copied, between clones).
    pub mesh: Arc<TriangleMesh>,
    /// Motion of the mesh.
    pub motion: WallMotion,
    /// Contact law between a particle (body i) and the mesh (body j).
    pub law: L,
}

impl<L: ContactModel> Boundary for MeshWall<L> {
    type Law = L;

    stored_parts!();

    #[inline]
    fn state(&self, t: f64) -> WallState {
        self.motion.state(0.0, t)
    }

    #[inline]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        let local = centre - state.displacement;
        self.mesh.closest(&local, radius).map(|t| Touch { normal: t.normal, overlap: t.overlap })
    }

    /// The mesh's lower bound on the distance ([`TriangleMesh::clearance`]): unsigned, which
    /// is what the proximity skip needs (a particle behind the mesh and far from it cannot
    /// touch it either).
    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        self.mesh.clearance(point)
    }

    /// On the particles' side of the mesh and clear of it: the nearest point is at least the
    /// radius away, and the centre is in front of the surface there.
    fn contains(&self, point: &Vec3, radius: f64) -> bool {
        // A probe sphere that surely reaches the surface: its overlap gives the signed distance.
        let probe = self.mesh.clearance(point) + radius + 1.0;
        match self.mesh.closest(point, probe) {
            Some(touch) => probe - touch.overlap >= radius,
            None => true,
        }
    }
}

/// The geometry of a boundary alone, without its law or motion: what a shape chosen at run time
/// implements (a boundary kind an outside crate registers for scenario files). [`ShapeWall`]
/// gives it a name, a motion and a law and makes it a [`Boundary`].
///
/// The methods mean what [`Boundary`]'s of the same names mean, at the reference placement
/// displaced by `state.displacement`. A `ShapeWall` calls [`WallShape::touch`] through a
/// pointer, once per particle within the proximity skin of the wall per step (the contact
/// law stays inlined); a program that wants the shape inlined too implements [`Boundary`] for
/// its own type.
///
/// ```
/// use dem_core::{Touch, Vec3, WallShape, WallState};
///
/// /// A fixed sphere of radius `radius` (length) at `centre` that particles stay outside of.
/// #[derive(Debug)]
/// struct Boulder { centre: Vec3, radius: f64 }
///
/// impl WallShape for Boulder {
///     fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
///         let offset = centre - (self.centre + state.displacement);
///         let distance = offset.norm();
///         let overlap = radius - (distance - self.radius);
///         (overlap > 0.0).then(|| Touch { normal: -offset / distance, overlap })
///     }
///     fn clearance(&self, point: &Vec3) -> f64 { (point - self.centre).norm() - self.radius }
///     fn reference_height(&self) -> f64 { self.centre.z }
/// }
///
/// let boulder = Boulder { centre: Vec3::new(0.0, 0.0, 1.0), radius: 2.0 };
/// let touch = boulder.touch(&WallState::at_rest(1.0), &Vec3::new(0.0, 0.0, 3.4), 0.5).unwrap();
/// assert!((touch.overlap - 0.1).abs() < 1e-12 && touch.normal == Vec3::new(0.0, 0.0, -1.0));
/// ```
pub trait WallShape: std::fmt::Debug + Send + Sync {
    /// The contact of a sphere of radius `radius` (length) centred at `centre` with the shape
    /// displaced by `state.displacement`, or `None` if they do not overlap ([`Boundary::touch`]).
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch>;

    /// A lower bound on the distance (length) from the surface at the reference placement to
    /// `point`, positive on the particles' side; never above the true distance
    /// ([`Boundary::clearance`]).
    fn clearance(&self, point: &Vec3) -> f64;

    /// Whether a sphere of radius `radius` at `point` lies wholly on the particles' side at the
    /// reference placement (placement checks; default from the clearance).
    fn contains(&self, point: &Vec3, radius: f64) -> bool {
        self.clearance(point) >= radius
    }

    /// Height (length) of the shape's reference point, reported as [`WallState::height`]
    /// plus the vertical displacement; default 0.
    fn reference_height(&self) -> f64 {
        0.0
    }
}

/// A [`WallShape`] chosen at run time with its name, motion and law: a [`Boundary`].
#[derive(Clone, Debug)]
pub struct ShapeWall<L> {
    /// Name used in outputs and errors.
    pub name: String,
    /// The geometry (shared between clones).
    pub shape: Arc<dyn WallShape>,
    /// Motion of the shape.
    pub motion: WallMotion,
    /// Contact law between a particle (body i) and the shape (body j).
    pub law: L,
}

impl<L: ContactModel> Boundary for ShapeWall<L> {
    type Law = L;

    stored_parts!();

    #[inline]
    fn state(&self, t: f64) -> WallState {
        self.motion.state(self.shape.reference_height(), t)
    }

    #[inline]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        self.shape.touch(state, centre, radius)
    }

    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        self.shape.clearance(point)
    }

    fn contains(&self, point: &Vec3, radius: f64) -> bool {
        self.shape.contains(point, radius)
    }
}

#[inline(never)]
fn shape_touch<L: ContactModel>(wall: &ShapeWall<L>, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
    wall.touch(state, centre, radius)
}

/// Any of the built-in boundaries or a shape chosen at run time, for a set of walls of several
/// kinds (a scenario's): one branch per contact selects the shape, whose code is inlined for
/// the built-in ones ([`AnyWall::Shape`] calls its [`WallShape`] through a pointer). A program
/// with walls of one kind uses that kind directly; one with a shape of its own that wants it
/// inlined implements [`Boundary`] (for its own enum, if it mixes kinds).
#[derive(Clone, Debug)]
pub enum AnyWall<L> {
    /// A horizontal plane (the paper bed's base and lid: the fastest test).
    Horizontal(PlaneWall<L>),
    /// A plane of any orientation.
    Plane(Plane<L>),
    /// A vertical cylinder, particles inside.
    Cylinder(Cylinder<L>),
    /// A triangle mesh.
    Mesh(MeshWall<L>),
    /// A shape chosen at run time ([`WallShape`]).
    Shape(ShapeWall<L>),
}

macro_rules! each_wall {
    ($self:expr, $w:ident => $body:expr) => {
        match $self {
            AnyWall::Horizontal($w) => $body,
            AnyWall::Plane($w) => $body,
            AnyWall::Cylinder($w) => $body,
            AnyWall::Mesh($w) => $body,
            AnyWall::Shape($w) => $body,
        }
    };
}

impl<L: ContactModel> Boundary for AnyWall<L> {
    type Law = L;

    fn name(&self) -> &str {
        each_wall!(self, w => w.name())
    }

    #[inline(always)]
    fn law(&self) -> &L {
        each_wall!(self, w => w.law())
    }

    fn motion(&self) -> &WallMotion {
        each_wall!(self, w => w.motion())
    }

    #[inline]
    fn state(&self, t: f64) -> WallState {
        each_wall!(self, w => w.state(t))
    }

    #[inline(always)]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        match self {
            AnyWall::Horizontal(w) => w.touch(state, centre, radius),
            AnyWall::Plane(w) => w.touch(state, centre, radius),
            AnyWall::Cylinder(w) => w.touch(state, centre, radius),
            AnyWall::Mesh(w) => w.touch(state, centre, radius),
            // Out of line: the dynamic call's code stays out of the force loop of the built-in
            // shapes.
            AnyWall::Shape(w) => shape_touch(w, state, centre, radius),
        }
    }

    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        each_wall!(self, w => w.clearance(point))
    }

    fn contains(&self, point: &Vec3, radius: f64) -> bool {
        each_wall!(self, w => w.contains(point, radius))
    }
}

impl<L> AnyWall<L> {
    /// The horizontal plane inside, if this is one.
    pub fn as_horizontal(&self) -> Option<&PlaneWall<L>> {
        match self {
            AnyWall::Horizontal(w) => Some(w),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::WallFacing;
    use dem_contact::SmoothLinear;

    fn law() -> SmoothLinear {
        SmoothLinear::elastic(1e5).unwrap()
    }

    /// A plane through (1, 2, 3) with normal (0, 3, 4)/5: the distance of a point is the
    /// projection on the unit normal, computed here by hand.
    #[test]
    fn inclined_plane_distance_and_normal() {
        let plane =
            Plane::new("p", Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 3.0, 4.0), WallMotion::Fixed, law()).unwrap();
        let state = plane.state(0.0);
        let centre = Vec3::new(7.0, 2.0 + 0.3 * 0.6, 3.0 + 0.3 * 0.8);
        let touch = plane.touch(&state, &centre, 0.5).unwrap();
        assert!((touch.overlap - 0.2).abs() < 1e-12, "{}", touch.overlap);
        assert!((touch.normal - Vec3::new(0.0, -0.6, -0.8)).norm() < 1e-15);
        assert!(plane.touch(&state, &(centre + Vec3::new(0.0, 0.6, 0.8)), 0.5).is_none());
        assert!((plane.clearance(&centre) - 0.3).abs() < 1e-12);
        assert!(Plane::new("p", Vec3::zeros(), Vec3::zeros(), WallMotion::Fixed, law()).is_err());
    }

    /// A plane with normal +z is the horizontal plane: the same overlap and normal.
    #[test]
    fn upward_plane_equals_horizontal_wall() {
        let plane = Plane::new("p", Vec3::new(0.0, 0.0, 1.5), Vec3::z(), WallMotion::Fixed, law()).unwrap();
        let flat = PlaneWall {
            name: "f".into(),
            height: 1.5,
            facing: WallFacing::Up,
            motion: WallMotion::Fixed,
            model: law(),
        };
        for z in [1.6, 1.9, 1.7] {
            let c = Vec3::new(0.4, -3.0, z);
            let (a, b) = (plane.touch(&plane.state(0.0), &c, 0.5), flat.touch(&flat.state(0.0), &c, 0.5));
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!((a.overlap - b.overlap).abs() < 1e-15 && (a.normal - b.normal).norm() < 1e-15);
        }
    }

    /// Cylinder of radius 3 about (1, 1): a centre at distance 2.8 from the axis, radius 0.5,
    /// overlaps by 0.3 with the normal along the radius; a moved cylinder carries its axis.
    #[test]
    fn cylinder_overlap_follows_the_axis() {
        // 0.5 sin(2π t/4) along x: displaced by 0.5 at t = 1.
        let motion = WallMotion::custom(crate::motion::Sinusoid::new(Vec3::x(), 0.5, 0.25, 0.0).unwrap());
        let cyl = Cylinder::new("c", Vec3::new(1.0, 1.0, 0.0), 3.0, motion, law()).unwrap();
        let direction = Vec3::new(0.6, 0.8, 0.0);
        let centre = Vec3::new(1.0, 1.0, 4.0) + 2.8 * direction;
        let touch = cyl.touch(&cyl.state(0.0), &centre, 0.5).unwrap();
        assert!((touch.overlap - 0.3).abs() < 1e-12);
        assert!((touch.normal - direction).norm() < 1e-12);
        assert!((cyl.clearance(&centre) - 0.2).abs() < 1e-12);
        // At t = 1 the axis has moved by 0.5 along x: recompute the distance by hand.
        let moved = cyl.state(1.0);
        let (dx, dy) = (centre.x - 1.5, centre.y - 1.0);
        let expected = 0.5 - (3.0 - (dx * dx + dy * dy).sqrt());
        let touch = cyl.touch(&moved, &centre, 0.5);
        if expected > 0.0 {
            assert!((touch.unwrap().overlap - expected).abs() < 1e-12);
        } else {
            assert!(touch.is_none());
        }
        assert!(Cylinder::new("c", Vec3::zeros(), 0.0, WallMotion::Fixed, law()).is_err());
    }

    /// A run-time shape inside [`AnyWall::Shape`]: an upward plane at height 1.5 written as a
    /// [`WallShape`] touches, clears and moves exactly as the built-in [`Plane`] through the
    /// same point (overlap R − (z − 1.5 − Δz) by hand).
    #[test]
    fn shape_wall_equals_the_builtin_plane() {
        #[derive(Debug)]
        struct Floor(f64);
        impl WallShape for Floor {
            fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
                let overlap = radius - (centre.z - self.0 - state.displacement.z);
                (overlap > 0.0).then(|| Touch { normal: -Vec3::z(), overlap })
            }
            fn clearance(&self, point: &Vec3) -> f64 {
                point.z - self.0
            }
            fn reference_height(&self) -> f64 {
                self.0
            }
        }
        let shake = WallMotion::Sinusoidal { amplitude: 0.2, frequency: 0.5, phase: 0.0 };
        let shape = AnyWall::Shape(ShapeWall {
            name: "floor".into(),
            shape: Arc::new(Floor(1.5)),
            motion: shake.clone(),
            law: law(),
        });
        let plane = AnyWall::Plane(Plane::new("p", Vec3::new(0.0, 0.0, 1.5), Vec3::z(), shake, law()).unwrap());
        assert_eq!(shape.name(), "floor");
        for t in [0.0, 0.5, 1.3] {
            let (a, b) = (shape.state(t), plane.state(t));
            assert_eq!((a.height, a.displacement, a.velocity), (b.height, b.displacement, b.velocity));
            let dz = 0.2 * (std::f64::consts::TAU * 0.5 * t).sin();
            for z in [1.7, 1.95, 2.3] {
                let c = Vec3::new(0.3, 0.1, z);
                let expected = 0.5 - (z - 1.5 - dz);
                match (shape.touch(&a, &c, 0.5), plane.touch(&b, &c, 0.5)) {
                    (Some(p), Some(q)) => {
                        assert!((p.overlap - expected).abs() < 1e-12 && (q.overlap - expected).abs() < 1e-12);
                        assert_eq!(p.normal, -Vec3::z());
                    }
                    (None, None) => assert!(expected <= 0.0),
                    other => panic!("t = {t}, z = {z}: {other:?}"),
                }
            }
        }
        assert_eq!(shape.clearance(&Vec3::new(0.0, 0.0, 2.0)), 0.5);
        assert!(shape.contains(&Vec3::new(0.0, 0.0, 2.0), 0.5) && !shape.contains(&Vec3::new(0.0, 0.0, 1.9), 0.5));
    }

    /// A mesh contains a sphere in front of it and clear of it, not one touching it or behind.
    #[test]
    fn mesh_contains_what_is_in_front() {
        let (a, b, c, d) =
            (Vec3::zeros(), Vec3::new(2.0, 0.0, 0.0), Vec3::new(2.0, 2.0, 0.0), Vec3::new(0.0, 2.0, 0.0));
        let mesh = Arc::new(TriangleMesh::new(vec![[a, b, c], [a, c, d]]).unwrap());
        let wall = MeshWall { name: "m".into(), mesh, motion: WallMotion::Fixed, law: law() };
        assert!(wall.contains(&Vec3::new(1.0, 0.7, 0.7), 0.5));
        assert!(!wall.contains(&Vec3::new(1.0, 0.7, 0.3), 0.5));
        assert!(!wall.contains(&Vec3::new(1.0, 0.7, -0.7), 0.5));
        assert!(wall.contains(&Vec3::new(1.0, 1.0, 1e-9), 0.0) && !wall.contains(&Vec3::new(1.0, 1.0, -1e-9), 0.0));
    }
}
