//! Triangle meshes as boundaries: a validated, oriented surface and the one contact a sphere
//! makes with it.
//!
//! A [`TriangleMesh`] is built from a triangle list (from [`parse_stl`] or made in code). Each
//! triangle's vertices run counter-clockwise seen from the side its normal points to (the
//! right-hand rule); that side is the particles' side, the other the wall's solid. The surface
//! is a parry3d-f64 [`TriMesh`] with its angle-weighted pseudo-normals, whose bounding-volume
//! hierarchy finds the closest point without allocating.
//!
//! Lengths are in the mesh's coordinates, which are the simulation's length unit once placed
//! with [`TriangleMesh::transformed`].
//!
//! ```
//! use dem_core::{MeshFeature, TriangleMesh, Vec3};
//!
//! // A unit square in z = 0 of two triangles, counter-clockwise seen from +z: particles above.
//! let (a, b, c, d) =
//!     (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
//! let mesh = TriangleMesh::new(vec![[a, b, c], [a, c, d]]).unwrap();
//! let touch = mesh.closest(&Vec3::new(0.3, 0.6, 0.4), 0.5).unwrap();
//! assert_eq!(touch.normal, Vec3::new(0.0, 0.0, -1.0));
//! assert!((touch.overlap - 0.1).abs() < 1e-12);
//! assert_eq!(touch.feature, MeshFeature::Face(1));
//! // A sphere clear of the surface makes no contact.
//! assert!(mesh.closest(&Vec3::new(0.3, 0.6, 0.7), 0.5).is_none());
//! ```

mod stl;

use std::collections::HashMap;
use std::fmt;

use parry3d_f64::math::Vector;
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{TriMesh, TriMeshFlags, TrianglePointLocation};

use crate::Vec3;

pub use stl::{StlError, parse_stl};

/// Relative area below which a triangle is degenerate: area < `DEGENERATE_AREA` × (longest
/// edge)².
pub const DEGENERATE_AREA: f64 = 1e-12;

/// Relative rounding (to the largest coordinate) within which an edge contact whose offset
/// is along a face normal is taken as that face's.
const EDGE_SNAP: f64 = 2e-15;

/// Why a triangle list or its placement was refused. Triangle indices are 0-based positions
/// in the list given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// No triangle at all.
    #[error("the mesh has no triangle")]
    Empty,
    /// A vertex coordinate that is NaN or infinite.
    #[error("mesh triangle {triangle} (0-based), vertex {vertex}: coordinate {value} is not finite")]
    NonFinite {
        /// 0-based triangle index.
        triangle: usize,
        /// 0-based vertex index within the triangle (0, 1 or 2).
        vertex: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A triangle of (almost) no area.
    #[error(
        "mesh triangle {triangle} (0-based) is degenerate: area {area:e} is below {DEGENERATE_AREA:e} × its longest edge squared ({longest_squared:e})"
    )]
    Degenerate {
        /// 0-based triangle index.
        triangle: usize,
        /// Its area (length²).
        area: f64,
        /// Its longest edge squared (length²).
        longest_squared: f64,
    },
    /// Two triangles sharing an edge run along it in the same direction, so their normals
    /// point to opposite sides.
    #[error(
        "mesh triangles {first} and {second} (0-based) are inconsistently oriented: they run along their shared edge in the same direction"
    )]
    InconsistentOrientation {
        /// 0-based index of the earlier triangle.
        first: usize,
        /// 0-based index of the later triangle.
        second: usize,
    },
    /// An edge shared by more than two triangles.
    #[error("mesh triangles {triangles:?} (0-based) share one edge: a mesh edge may belong to at most two triangles")]
    NonManifold {
        /// 0-based indices of three of the triangles on that edge.
        triangles: [usize; 3],
    },
    /// A scale that is not finite and positive.
    #[error("mesh `scale` = {value} must be finite and > 0")]
    Scale {
        /// The scale given.
        value: f64,
    },
    /// An offset with a coordinate that is not finite.
    #[error("mesh `offset` = ({}, {}, {}) must be finite", value.x, value.y, value.z)]
    Offset {
        /// The offset given.
        value: Vec3,
    },
    /// More vertices or triangles than 32-bit indices address.
    #[error("the mesh has {count} triangles: at most {} are supported", u32::MAX / 3)]
    TooLarge {
        /// Number of triangles given.
        count: usize,
    },
}

/// The feature of a mesh on which a closest point lies.
///
/// Vertex indices are those of the welded vertex list ([`TriangleMesh::vertex`]): vertices of
/// equal coordinates are one vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFeature {
    /// The interior of the triangle with this 0-based index (in the list given).
    Face(usize),
    /// The edge between these two welded vertices (ascending).
    Edge([usize; 2]),
    /// The welded vertex with this index.
    Vertex(usize),
}

/// The one contact of a sphere with a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshTouch {
    /// Unit contact normal, from the sphere's centre towards the wall (particle → wall):
    /// towards the closest point of the surface when the centre is in front of it, away from
    /// it (further into the solid) when the centre is behind.
    pub normal: Vec3,
    /// Radius minus the signed distance of the centre from the surface (length); greater
    /// than the radius when the centre is behind the surface (an escaped particle).
    pub overlap: f64,
    /// Where on the mesh the closest point lies.
    pub feature: MeshFeature,
}

/// A validated, consistently oriented triangle surface (lengths in the simulation's unit).
///
/// Built on parry3d-f64's [`TriMesh`] with its pseudo-normals ([`TriMeshFlags::ORIENTED`]).
/// The triangles' normals (right-hand rule) point to the particles' side.
#[derive(Clone)]
pub struct TriangleMesh {
    mesh: TriMesh,
    /// Unit normal of each triangle, in triangle order.
    face_normals: Vec<Vector>,
    /// Corners of the axis-aligned bounding box.
    lower: Vec3,
    upper: Vec3,
    /// Largest absolute coordinate: the scale of the rounding in the distances.
    magnitude: f64,
}

impl fmt::Debug for TriangleMesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TriangleMesh")
            .field("triangles", &self.mesh.num_triangles())
            .field("vertices", &self.mesh.vertices().len())
            .field("lower", &self.lower)
            .field("upper", &self.upper)
            .finish()
    }
}

fn to_parry(v: &Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn from_parry(v: Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// The exact-equality key of a point (`-0.0` and `0.0` are one key).
fn weld_key(v: &Vec3) -> [u64; 3] {
    [(v.x + 0.0).to_bits(), (v.y + 0.0).to_bits(), (v.z + 0.0).to_bits()]
}

impl TriangleMesh {
    /// Builds a mesh from triangles (vertices in length units, counter-clockwise seen from the
    /// particles' side).
    ///
    /// Vertices with exactly equal coordinates are welded into one.
    ///
    /// # Errors
    /// [`MeshError`]: no triangle, a coordinate not finite, a degenerate triangle (area below
    /// [`DEGENERATE_AREA`] × its longest edge squared), two triangles running along a shared
    /// edge in the same direction, or an edge shared by more than two triangles.
    pub fn new(triangles: Vec<[Vec3; 3]>) -> Result<Self, MeshError> {
        Self::build(&triangles)
    }

    /// Builds a mesh from triangles placed by `x' = scale·x + offset` (`scale` dimensionless,
    /// `offset` in length units; the triangles in the file's unit).
    ///
    /// # Errors
    /// [`MeshError::Scale`] unless `scale` is finite and > 0, [`MeshError::Offset`] unless
    /// `offset` is finite, then as [`TriangleMesh::new`] for the placed triangles.
    pub fn transformed(triangles: &[[Vec3; 3]], scale: f64, offset: Vec3) -> Result<Self, MeshError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(MeshError::Scale { value: scale });
        }
        if !offset.iter().all(|c| c.is_finite()) {
            return Err(MeshError::Offset { value: offset });
        }
        // A non-finite input coordinate stays non-finite and is named by `build`.
        let placed: Vec<[Vec3; 3]> = triangles.iter().map(|t| t.map(|v| v * scale + offset)).collect();
        Self::build(&placed)
    }

    fn build(triangles: &[[Vec3; 3]]) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        if triangles.len() > (u32::MAX / 3) as usize {
            return Err(MeshError::TooLarge { count: triangles.len() });
        }
        for (triangle, corners) in triangles.iter().enumerate() {
            for (vertex, corner) in corners.iter().enumerate() {
                if let Some(&value) = corner.iter().find(|c| !c.is_finite()) {
                    return Err(MeshError::NonFinite { triangle, vertex, value });
                }
            }
            let [a, b, c] = corners;
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            let longest_squared = (b - a).norm_squared().max((c - b).norm_squared()).max((a - c).norm_squared());
            // Also refuses three coincident vertices (0 > 0 is false).
            if !(area >= DEGENERATE_AREA * longest_squared && area > 0.0) {
                return Err(MeshError::Degenerate { triangle, area, longest_squared });
            }
        }

        // Weld vertices by exact equality.
        let mut index_of: HashMap<[u64; 3], u32> = HashMap::with_capacity(triangles.len());
        let mut vertices: Vec<Vector> = Vec::with_capacity(triangles.len());
        let mut indices: Vec<[u32; 3]> = Vec::with_capacity(triangles.len());
        for corners in triangles {
            indices.push(corners.map(|corner| {
                *index_of.entry(weld_key(&corner)).or_insert_with(|| {
                    vertices.push(to_parry(&corner));
                    (vertices.len() - 1) as u32
                })
            }));
        }

        check_topology(&indices)?;

        let mut lower = Vec3::repeat(f64::INFINITY);
        let mut upper = Vec3::repeat(f64::NEG_INFINITY);
        for v in &vertices {
            let v = from_parry(*v);
            lower = lower.inf(&v);
            upper = upper.sup(&v);
        }
        let magnitude = lower.abs().max().max(upper.abs().max());

        let face_normals = indices
            .iter()
            .map(|idx| {
                let [a, b, c] = idx.map(|i| vertices[i as usize]);
                let n = (b - a).cross(c - a);
                // Divided, not multiplied by a reciprocal: an axis-aligned normal comes out exact.
                n / n.length()
            })
            .collect();
        // Non-empty indices: the only error `with_flags` returns is impossible here.
        let mesh = TriMesh::with_flags(vertices, indices, TriMeshFlags::ORIENTED).map_err(|_| MeshError::Empty)?;
        Ok(TriangleMesh { mesh, face_normals, lower, upper, magnitude })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.mesh.num_triangles()
    }

    /// Number of welded vertices.
    pub fn vertex_count(&self) -> usize {
        self.mesh.vertices().len()
    }

    /// Position (length) of the welded vertex `index`, as [`MeshFeature`] numbers them.
    ///
    /// # Panics
    /// If `index >= self.vertex_count()`.
    pub fn vertex(&self, index: usize) -> Vec3 {
        from_parry(self.mesh.vertices()[index])
    }

    /// The axis-aligned bounding box of the vertices: (lower corner, upper corner), lengths.
    pub fn bounding_box(&self) -> (Vec3, Vec3) {
        (self.lower, self.upper)
    }

    /// The underlying parry3d-f64 mesh (with pseudo-normals).
    pub fn trimesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// A lower bound on the unsigned distance (length) from `point` to the surface: the
    /// closest-point distance less a rounding margin of `1e-12` × the largest coordinate
    /// magnitude, never below zero. Zero for a point that is not finite.
    pub fn clearance(&self, point: &Vec3) -> f64 {
        if !point.iter().all(|c| c.is_finite()) {
            return 0.0;
        }
        let point_p = to_parry(point);
        // Unsigned: parry's `distance_to_local_point` is negative behind an oriented mesh.
        let distance = (self.mesh.project_local_point(point_p, false).point - point_p).length();
        let margin = 1e-12 * self.magnitude.max(point.abs().max());
        (distance - margin).max(0.0)
    }

    /// The one contact of a sphere (centre, radius in length units) with the mesh, or `None`
    /// when the overlap is <= 0 (or the centre is not finite).
    ///
    /// The closest point is taken over the whole mesh, so a sphere on an edge or a vertex
    /// shared by several triangles makes one contact. The signed distance of the centre is
    /// positive in front of the surface (the side the normals point to) and negative behind,
    /// its sign at an edge or a vertex given by the angle-weighted pseudo-normal; the overlap
    /// is `radius − signed distance`. The normal (unit) points from a centre in front towards
    /// the closest point, and from a centre behind away from it (further into the solid), so
    /// that an overlap above `radius` marks an escaped particle. A centre more than `radius`
    /// behind the surface touches nothing (`None`): the surface is one-sided, and such a
    /// centre is on the far side of an open mesh (a plate) rather than through it, since a
    /// particle crossing the surface is seen within its first steps behind it (the whole mesh
    /// is searched; [`TriangleMesh::clearance`] is there to skip far particles first).
    ///
    /// On a face interior the normal is minus the face's unit normal and the signed distance
    /// that to its plane, exact when the face is axis-aligned; an edge between coplanar faces
    /// is answered the same way, so a flat mesh gives one exact answer everywhere. No
    /// allocation (parry's traversal stack lives on the stack up to depth 32).
    pub fn closest(&self, centre: &Vec3, radius: f64) -> Option<MeshTouch> {
        let point = to_parry(centre);
        let (projection, (triangle, location)) =
            self.mesh.project_local_point_and_get_location_with_max_dist(point, false, f64::MAX)?;
        let triangle = triangle as usize;
        let indices = self.mesh.indices()[triangle];
        let pseudo = self.mesh.pseudo_normals()?;
        let (pseudo_normal, feature) = match location {
            TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
                let n = self.face_normals[triangle];
                let a = self.mesh.vertices()[indices[0] as usize];
                let signed = (point - a).dot(n);
                let overlap = radius - signed;
                return (overlap > 0.0 && signed >= -radius).then(|| MeshTouch {
                    normal: from_parry(-n),
                    overlap,
                    feature: MeshFeature::Face(triangle),
                });
            }
            TrianglePointLocation::OnEdge(edge, _) => {
                // parry's edges: 0 = AB, 1 = BC, 2 = CA.
                let (i, j) = (indices[edge as usize] as usize, indices[(edge as usize + 1) % 3] as usize);
                (pseudo.edges_pseudo_normal[triangle][edge as usize], MeshFeature::Edge([i.min(j), i.max(j)]))
            }
            TrianglePointLocation::OnVertex(vertex) => {
                let i = indices[vertex as usize] as usize;
                (pseudo.vertices_pseudo_normal[i], MeshFeature::Vertex(i))
            }
        };
        let offset = point - projection.point;
        if let MeshFeature::Edge(_) = feature {
            // On an edge between coplanar faces (a flat mesh), the offset is along the face
            // normal but for the rounding of the projected point: take the face's exact
            // plane distance and normal, as a face interior gives them.
            let n = self.face_normals[triangle];
            let along = offset.dot(n);
            if (offset - n * along).length() <= EDGE_SNAP * self.magnitude.max(centre.abs().max()) {
                let overlap = radius - along;
                return (overlap > 0.0 && along >= -radius).then(|| MeshTouch {
                    normal: from_parry(-n),
                    overlap,
                    feature,
                });
            }
        }
        let distance = offset.length();
        let (normal, overlap) = if offset.dot(pseudo_normal) > 0.0 {
            // In front: towards the closest point.
            (-offset / distance, radius - distance)
        } else if distance > 0.0 {
            // Behind: away from the surface, into the solid.
            (offset / distance, radius + distance)
        } else {
            // On the surface itself (a knife edge's pseudo-normal may vanish: the face's then).
            (-pseudo_normal.try_normalize().unwrap_or(self.face_normals[triangle]), radius)
        };
        (overlap > 0.0 && overlap <= 2.0 * radius).then(|| MeshTouch { normal: from_parry(normal), overlap, feature })
    }
}

/// A triangle on an edge, and whether it runs along it from the lower vertex index.
type EdgeUse = (usize, bool);

/// Refuses an edge run twice in one direction (inconsistent orientation) or shared by more
/// than two triangles (non-manifold), naming the earliest triangles found.
fn check_topology(indices: &[[u32; 3]]) -> Result<(), MeshError> {
    // Per undirected edge: how many triangles run along it, the first two, and whether each
    // runs from the lower vertex index to the higher.
    let mut edges: HashMap<(u32, u32), (u8, [EdgeUse; 2])> = HashMap::with_capacity(indices.len() * 2);
    for (triangle, idx) in indices.iter().enumerate() {
        for k in 0..3 {
            let (from, to) = (idx[k], idx[(k + 1) % 3]);
            let forward = from < to;
            let (seen, first) = edges.entry((from.min(to), from.max(to))).or_insert((0, [(usize::MAX, false); 2]));
            match *seen {
                0 => first[0] = (triangle, forward),
                1 if first[0].1 == forward => {
                    return Err(MeshError::InconsistentOrientation { first: first[0].0, second: triangle });
                }
                1 => first[1] = (triangle, forward),
                _ => return Err(MeshError::NonManifold { triangles: [first[0].0, first[1].0, triangle] }),
            }
            *seen += 1;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
