//! Tests of STL reading, mesh validation and the sphere–mesh contact query. Reference values
//! are analytic or come from a brute-force closest point written here.

use super::*;
use proptest::prelude::*;

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

/// A binary STL file: `header` padded to 80 bytes, the count, then each triangle with a
/// deliberately wrong stored normal (it must be ignored) and attribute 7.
fn binary_stl(header: &[u8], triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut bytes = header.to_vec();
    bytes.resize(80, b' ');
    bytes.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        for c in [9.0f32, -9.0, 9.0] {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        for corner in t {
            for c in corner {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&7u16.to_le_bytes());
    }
    bytes
}

/// Two triangles whose coordinates f32 holds exactly.
const SMALL: [[[f32; 3]; 3]; 2] =
    [[[0.0, 0.0, 0.0], [1.5, 0.0, 0.25], [1.5, 2.0, -0.5]], [[0.0, 0.0, 0.0], [1.5, 2.0, -0.5], [-0.125, 3.0, 4.0]]];

fn small_as_f64() -> Vec<[Vec3; 3]> {
    SMALL.iter().map(|t| t.map(|c| v(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))).collect()
}

#[test]
fn binary_round_trip() {
    let bytes = binary_stl(b"made by the mesh test", &SMALL);
    assert_eq!(bytes.len(), 84 + 100);
    assert_eq!(parse_stl(&bytes).unwrap(), small_as_f64());
}

#[test]
fn binary_whose_header_starts_with_solid() {
    let bytes = binary_stl(b"solid exported by a CAD tool", &SMALL);
    assert_eq!(parse_stl(&bytes).unwrap(), small_as_f64());
    // The same with trailing bytes: not the exact binary length, not text either.
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0, 0, 0]);
    assert_eq!(parse_stl(&longer).unwrap(), small_as_f64());
}

#[test]
fn ascii_round_trip() {
    let text = "solid test part\n\
        facet normal 0 0 1\n  outer loop\n    vertex 0 0 0\n    vertex 1.5 0 0.25\n    vertex 1.5E0 2 -5e-1\n  \
        endloop\nendfacet\n\
        FACET NORMAL 1 2 3\r\n OUTER LOOP\r\n VERTEX 0.0 0.0 0.0\r\n VERTEX 1.5 2.0 -0.5\r\n \
        VERTEX -0.125 3 4\r\n ENDLOOP\r\n ENDFACET\r\n\
        endsolid test part\n";
    assert_eq!(parse_stl(text.as_bytes()).unwrap(), small_as_f64());
    // Two solids in one file are one triangle list.
    let two = "solid a\nfacet normal 0 0 0 outer loop vertex 0 0 0 vertex 1.5 0 0.25 vertex 1.5 2 -0.5 endloop \
        endfacet\nendsolid a\nsolid b\nfacet normal 0 0 0 outer loop vertex 0 0 0 vertex 1.5 2 -0.5 \
        vertex -0.125 3 4 endloop endfacet\nendsolid b\n";
    assert_eq!(parse_stl(two.as_bytes()).unwrap(), small_as_f64());
}

#[test]
fn truncated_binary() {
    let bytes = binary_stl(b"binary", &SMALL);
    let cut = &bytes[..bytes.len() - 1];
    assert_eq!(parse_stl(cut), Err(StlError::Truncated { expected: 184, found: 183 }));
    // A header too short to hold the count.
    assert_eq!(parse_stl(&bytes[..40]), Err(StlError::Truncated { expected: 84, found: 40 }));
    // A binary file with "solid" in its header, cut: not text, so read (and refused) as binary.
    let solid = binary_stl(b"solid x", &SMALL);
    assert_eq!(parse_stl(&solid[..150]), Err(StlError::Truncated { expected: 184, found: 150 }));
    let message = parse_stl(cut).unwrap_err().to_string();
    assert!(message.contains("184") && message.contains("183"), "{message}");
}

#[test]
fn empty_files() {
    assert_eq!(parse_stl(&binary_stl(b"nothing", &[])), Err(StlError::Empty));
    assert_eq!(parse_stl(b"solid nothing\nendsolid nothing\n"), Err(StlError::Empty));
    assert_eq!(parse_stl(b""), Err(StlError::Truncated { expected: 84, found: 0 }));
}

#[test]
fn garbage_ascii_names_the_line() {
    let bad_number = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 zero\n";
    let error = parse_stl(bad_number.as_bytes()).unwrap_err();
    assert_eq!(error, StlError::Syntax { line: 5, expected: "a number", found: "zero".into() });
    assert!(error.to_string().contains("line 5"), "{error}");

    let misspelt = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendlop\n";
    assert_eq!(
        parse_stl(misspelt.as_bytes()),
        Err(StlError::Syntax { line: 7, expected: "endloop", found: "endlop".into() })
    );

    let stray = "solid t\nhello world\n";
    assert!(matches!(parse_stl(stray.as_bytes()), Err(StlError::Syntax { line: 2, .. })));

    let cut = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n";
    assert!(matches!(parse_stl(cut.as_bytes()), Err(StlError::UnexpectedEnd { line: 5, expected: "vertex" })));
}

#[test]
fn non_finite_coordinates_name_triangle_and_vertex() {
    let text = "solid t\n\
        facet normal 0 0 1 outer loop vertex 0 0 0 vertex 1 0 0 vertex 0 1 0 endloop endfacet\n\
        facet normal 0 0 1 outer loop vertex 0 0 0 vertex 1 0 0 vertex 0 NaN 0 endloop endfacet\n\
        endsolid t\n";
    let error = parse_stl(text.as_bytes()).unwrap_err();
    assert!(matches!(error, StlError::NonFinite { triangle: 1, vertex: 2, value } if value.is_nan()), "{error:?}");
    assert!(error.to_string().contains("triangle 1 (0-based), vertex 2"), "{error}");

    let mut triangles = SMALL;
    triangles[1][1][0] = f32::INFINITY;
    let error = parse_stl(&binary_stl(b"b", &triangles)).unwrap_err();
    assert_eq!(error, StlError::NonFinite { triangle: 1, vertex: 1, value: f64::INFINITY });
}

// ---- Validation ----

fn square() -> Vec<[Vec3; 3]> {
    let (a, b, c, d) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0), v(0.0, 1.0, 0.0));
    vec![[a, b, c], [a, c, d]]
}

/// A 2 × 2 square of side 2 in z = 0, cells of side 1 each cut along their diagonal: eight
/// triangles, the centre vertex (1, 1, 0) shared by six of them.
fn square_of_eight() -> Vec<[Vec3; 3]> {
    let mut triangles = Vec::new();
    for i in 0..2 {
        for j in 0..2 {
            let (x, y) = (f64::from(i), f64::from(j));
            let (p00, p10, p11, p01) = (v(x, y, 0.0), v(x + 1.0, y, 0.0), v(x + 1.0, y + 1.0, 0.0), v(x, y + 1.0, 0.0));
            triangles.push([p00, p10, p11]);
            triangles.push([p00, p11, p01]);
        }
    }
    triangles
}

#[test]
fn welds_and_bounds() {
    let mesh = TriangleMesh::new(square_of_eight()).unwrap();
    assert_eq!(mesh.triangle_count(), 8);
    assert_eq!(mesh.vertex_count(), 9);
    assert_eq!(mesh.bounding_box(), (v(0.0, 0.0, 0.0), v(2.0, 2.0, 0.0)));
    // -0.0 and 0.0 are one vertex.
    let mut signed_zero = square();
    signed_zero[1][0] = v(-0.0, 0.0, -0.0);
    assert_eq!(TriangleMesh::new(signed_zero).unwrap().vertex_count(), 4);
}

#[test]
fn transformed_places_and_refuses_bad_scale() {
    let mesh = TriangleMesh::transformed(&square(), 2.5, v(1.0, -2.0, 3.0)).unwrap();
    assert_eq!(mesh.bounding_box(), (v(1.0, -2.0, 3.0), v(3.5, 0.5, 3.0)));
    let touch = mesh.closest(&v(2.0, -1.0, 3.25), 0.5).unwrap();
    assert!((touch.overlap - 0.25).abs() < 1e-12);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let error = TriangleMesh::transformed(&square(), bad, Vec3::zeros()).unwrap_err();
        assert!(matches!(error, MeshError::Scale { .. }), "{error:?}");
        assert!(error.to_string().contains("`scale`"), "{error}");
    }
    assert!(matches!(TriangleMesh::transformed(&square(), 1.0, v(0.0, f64::NAN, 0.0)), Err(MeshError::Offset { .. })));
}

#[test]
fn refuses_empty_and_non_finite() {
    assert_eq!(TriangleMesh::new(Vec::new()).unwrap_err(), MeshError::Empty);
    let mut t = square();
    t[1][2].y = f64::NEG_INFINITY;
    assert_eq!(
        TriangleMesh::new(t).unwrap_err(),
        MeshError::NonFinite { triangle: 1, vertex: 2, value: f64::NEG_INFINITY }
    );
}

#[test]
fn refuses_degenerate_triangles() {
    let mut t = square();
    // Collinear: zero area.
    t.push([v(0.0, 0.0, 1.0), v(1.0, 0.0, 1.0), v(2.0, 0.0, 1.0)]);
    let error = TriangleMesh::new(t).unwrap_err();
    assert!(matches!(error, MeshError::Degenerate { triangle: 2, area, .. } if area == 0.0), "{error:?}");
    assert!(error.to_string().contains("triangle 2 (0-based)"), "{error}");
    // A sliver of height 1e-13 over base 1: area 5e-14 < 1e-12 × 1.
    let sliver = vec![[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.5, 1e-13, 0.0)]];
    assert!(matches!(TriangleMesh::new(sliver), Err(MeshError::Degenerate { triangle: 0, .. })));
    // Height 1e-11: area 5e-12 >= 1e-12, accepted.
    let thin = vec![[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.5, 1e-11, 0.0)]];
    assert!(TriangleMesh::new(thin).is_ok());
    // Two vertices welded into one.
    let pinched = vec![[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 0.0, 0.0)]];
    assert!(matches!(TriangleMesh::new(pinched), Err(MeshError::Degenerate { triangle: 0, .. })));
}

#[test]
fn refuses_inconsistent_orientation() {
    let mut t = square_of_eight();
    // Reverse triangle 5, (1,0,0) (1,1,0) (2,1,0) once reversed: its first edge, from (1,0,0)
    // to (1,1,0), now runs the way triangle 0 runs along it.
    t[5].swap(1, 2);
    let error = TriangleMesh::new(t).unwrap_err();
    assert_eq!(error, MeshError::InconsistentOrientation { first: 0, second: 5 });
    assert!(error.to_string().contains("triangles 0 and 5"), "{error}");
    // A pair alone: the square with its second triangle reversed.
    let mut pair = square();
    pair[1].swap(1, 2);
    assert_eq!(TriangleMesh::new(pair).unwrap_err(), MeshError::InconsistentOrientation { first: 0, second: 1 });
}

#[test]
fn refuses_non_manifold_edge() {
    let (a, b) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
    let t = vec![[a, b, v(0.5, 1.0, 0.0)], [b, a, v(0.5, -1.0, 0.0)], [b, a, v(0.5, 0.0, 1.0)]];
    let error = TriangleMesh::new(t).unwrap_err();
    assert_eq!(error, MeshError::NonManifold { triangles: [0, 1, 2] });
    assert!(error.to_string().contains("[0, 1, 2]"), "{error}");
}

#[test]
fn stl_to_mesh() {
    let bytes = binary_stl(
        b"square",
        &[[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]],
    );
    let mesh = TriangleMesh::transformed(&parse_stl(&bytes).unwrap(), 4.0, v(0.0, 0.0, -1.0)).unwrap();
    assert_eq!(mesh.bounding_box(), (v(0.0, 0.0, -1.0), v(4.0, 4.0, -1.0)));
}

#[test]
fn mesh_is_send_sync_clone_debug() {
    fn check<T: Send + Sync + Clone + std::fmt::Debug>() {}
    check::<TriangleMesh>();
    let mesh = TriangleMesh::new(square()).unwrap();
    let copy = mesh.clone();
    assert!(format!("{copy:?}").contains("triangles: 2"));
}

// ---- Contacts ----

fn assert_flat_touch(mesh: &TriangleMesh, centre: Vec3, radius: f64) -> MeshTouch {
    let touch = mesh.closest(&centre, radius).unwrap_or_else(|| panic!("no touch at {centre:?}"));
    assert!((touch.normal - v(0.0, 0.0, -1.0)).norm() < 1e-12, "normal {:?} at {centre:?}", touch.normal);
    // r − z for a centre in front, r + |z| behind: r − z both ways.
    assert!((touch.overlap - (radius - centre.z)).abs() < 1e-12, "overlap {} at {centre:?}", touch.overlap);
    touch
}

#[test]
fn flat_square_of_two() {
    let mesh = TriangleMesh::new(square()).unwrap();
    let r = 0.5;
    // Above the interior of triangle 0 (below the diagonal y = x) and of triangle 1.
    assert_eq!(assert_flat_touch(&mesh, v(0.7, 0.2, 0.3), r).feature, MeshFeature::Face(0));
    assert_eq!(assert_flat_touch(&mesh, v(0.2, 0.7, 0.3), r).feature, MeshFeature::Face(1));
    // Exactly above the shared diagonal.
    for s in [0.25, 0.5, 0.75, 0.1, 0.9, 1.0 / 3.0] {
        let touch = assert_flat_touch(&mesh, v(s, s, 0.3), r);
        assert!(matches!(touch.feature, MeshFeature::Face(_) | MeshFeature::Edge([0, 2])), "{:?}", touch.feature);
    }
    // Exactly above the two vertices the triangles share.
    for corner in [v(0.0, 0.0, 0.0), v(1.0, 1.0, 0.0)] {
        let touch = assert_flat_touch(&mesh, corner + v(0.0, 0.0, 0.3), r);
        let MeshFeature::Vertex(i) = touch.feature else { panic!("{:?}", touch.feature) };
        assert_eq!(mesh.vertex(i), corner);
    }
    // Out of reach: no contact.
    assert!(mesh.closest(&v(0.5, 0.5, 0.5), r).is_none());
    assert!(mesh.closest(&v(0.5, 0.5, 0.7), r).is_none());
}

#[test]
fn flat_square_of_eight_everywhere() {
    let mesh = TriangleMesh::new(square_of_eight()).unwrap();
    let r = 0.5;
    // The centre vertex, shared by six triangles.
    let touch = assert_flat_touch(&mesh, v(1.0, 1.0, 0.2), r);
    let MeshFeature::Vertex(i) = touch.feature else { panic!("{:?}", touch.feature) };
    assert_eq!(mesh.vertex(i), v(1.0, 1.0, 0.0));
    // Interior edges between cells and diagonals.
    for (x, y) in [(1.0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 1.0), (0.5, 0.5), (1.5, 1.5), (1.25, 0.25)] {
        let touch = assert_flat_touch(&mesh, v(x, y, 0.2), r);
        assert!(!matches!(touch.feature, MeshFeature::Vertex(_)), "{:?} at ({x}, {y})", touch.feature);
    }
    // Grids over the whole square at pitches 1/16 and 1/30 (points on the diagonals that
    // binary fractions do not hold): faces, edges and vertices alike, close to the surface too.
    for n in [16, 30] {
        for i in 0..=2 * n {
            for j in 0..=2 * n {
                let (x, y) = (f64::from(i) / f64::from(n), f64::from(j) / f64::from(n));
                for z in [1e-9, 1e-7, 0.01, 0.3, 0.499] {
                    assert_flat_touch(&mesh, v(x, y, z), r);
                }
            }
        }
    }
}

#[test]
fn centre_below_flat_mesh_signals_escape() {
    let r = 0.5;
    for mesh in [TriangleMesh::new(square()).unwrap(), TriangleMesh::new(square_of_eight()).unwrap()] {
        for (x, y) in [(0.3, 0.4), (0.5, 0.5), (1.0, 1.0), (1.0, 0.5), (0.0, 0.0)] {
            let touch = assert_flat_touch(&mesh, v(x, y, -0.1), r);
            assert!((touch.overlap - 0.6).abs() < 1e-12 && touch.overlap > r);
        }
    }
}

/// Two faces meeting at 90° along the y axis, like a box's top edge: the top face z = 0 for
/// x in [−1, 0] (normal +z) and the side face x = 0 for z in [−1, 0] (normal +x).
fn convex_edge() -> Vec<[Vec3; 3]> {
    let (p0, p1, p2, p3) = (v(-1.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(-1.0, 1.0, 0.0));
    let (q0, q1) = (v(0.0, 0.0, -1.0), v(0.0, 1.0, -1.0));
    vec![[p0, p1, p2], [p0, p2, p3], [q0, q1, p2], [q0, p2, p1]]
}

#[test]
fn convex_edge_contact() {
    let mesh = TriangleMesh::new(convex_edge()).unwrap();
    let r = 0.6;
    // The centre (0.3, y, 0.4) is 0.5 from the edge line, towards (0, y, 0): normal (−0.6, 0, −0.8).
    for y in [0.2, 0.5, 0.8] {
        let touch = mesh.closest(&v(0.3, y, 0.4), r).unwrap();
        assert!((touch.normal - v(-0.6, 0.0, -0.8)).norm() < 1e-12, "{:?}", touch.normal);
        assert!((touch.overlap - 0.1).abs() < 1e-12, "{}", touch.overlap);
        assert!(matches!(touch.feature, MeshFeature::Edge(_)), "{:?}", touch.feature);
    }
    // In front of the side face: its inward normal (−1, 0, 0).
    let touch = mesh.closest(&v(0.2, 0.5, -0.5), r).unwrap();
    assert!((touch.normal - v(-1.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((touch.overlap - 0.4).abs() < 1e-12);
    // Inside the solid, nearer the side face (0.1) than the top (0.2): behind the side face,
    // the normal points further in and the overlap exceeds the radius.
    let touch = mesh.closest(&v(-0.1, 0.5, -0.2), r).unwrap();
    assert!((touch.normal - v(-1.0, 0.0, 0.0)).norm() < 1e-12, "{:?}", touch.normal);
    assert!((touch.overlap - 0.7).abs() < 1e-12);
    // Clear of both faces.
    assert!(mesh.closest(&v(0.5, 0.5, 0.5), r).is_none());
}

#[test]
fn clearance_is_the_distance_from_below() {
    let mesh = TriangleMesh::new(convex_edge()).unwrap();
    for (p, d) in [(v(0.3, 0.5, 0.4), 0.5), (v(-0.5, 0.5, 2.0), 2.0), (v(-0.1, 0.5, -0.2), 0.1)] {
        let c = mesh.clearance(&p);
        assert!(c <= d && c > d - 1e-9, "{c} vs {d}");
    }
}

// ---- Against a brute-force closest point ----

/// The closest point of triangle (a, b, c) to p: the projection on the plane if it lies
/// inside, else the closest of the three edges' closest points.
fn closest_on_triangle(p: &Vec3, [a, b, c]: &[Vec3; 3]) -> Vec3 {
    let n = (b - a).cross(&(c - a));
    let on_plane = p - n * ((p - a).dot(&n) / n.norm_squared());
    // Inside when on the inner side of each edge.
    let inside = [(a, b), (b, c), (c, a)].iter().all(|(s, e)| (*e - *s).cross(&(on_plane - *s)).dot(&n) >= 0.0);
    if inside {
        return on_plane;
    }
    let on_segment = |s: &Vec3, e: &Vec3| {
        let d = e - s;
        let t = ((p - s).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        s + d * t
    };
    [on_segment(a, b), on_segment(b, c), on_segment(c, a)]
        .into_iter()
        .min_by(|x, y| (x - p).norm().total_cmp(&(y - p).norm()))
        .unwrap()
}

const CELLS: usize = 8;

/// A height field z = h(i, j) over an 8 × 8 grid of unit cells, each cut along its diagonal,
/// counter-clockwise seen from above.
fn height_field(heights: &[f64]) -> Vec<[Vec3; 3]> {
    let p = |i: usize, j: usize| v(i as f64, j as f64, heights[i * (CELLS + 1) + j]);
    let mut triangles = Vec::new();
    for i in 0..CELLS {
        for j in 0..CELLS {
            triangles.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            triangles.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    triangles
}

/// The surface's height under (x, y): the plane of the triangle (x, y) lies in.
fn surface_height(triangles: &[[Vec3; 3]], x: f64, y: f64) -> f64 {
    let (i, j) = (x.floor() as usize, y.floor() as usize);
    let lower = x - i as f64 >= y - j as f64;
    let [a, b, c] = triangles[2 * (i * CELLS + j) + usize::from(!lower)];
    let n = (b - a).cross(&(c - a));
    a.z - (n.x * (x - a.x) + n.y * (y - a.y)) / n.z
}

proptest! {
    #[test]
    fn closest_matches_brute_force(
        heights in prop::collection::vec(-0.3f64..0.3, (CELLS + 1) * (CELLS + 1)),
        cell in (2usize..6, 2usize..6, 0usize..2),
        bary in (0.0f64..1.0, 0.0f64..1.0),
        direction in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        reach in 0.0f64..0.4,
        radius in 0.05f64..0.5,
    ) {
        let triangles = height_field(&heights);
        let mesh = TriangleMesh::new(triangles.clone()).unwrap();
        // A point of the chosen triangle, moved by up to `reach` in a random direction.
        let [a, b, c] = triangles[2 * (cell.0 * CELLS + cell.1) + cell.2];
        let (mut s, mut t) = bary;
        if s + t > 1.0 {
            (s, t) = (1.0 - s, 1.0 - t);
        }
        let on_surface = a + (b - a) * s + (c - a) * t;
        let d = v(direction.0, direction.1, direction.2);
        let centre = if d.norm() > 1e-3 { on_surface + d.normalize() * reach } else { on_surface };

        let nearest = triangles
            .iter()
            .map(|t| (closest_on_triangle(&centre, t) - centre).norm())
            .fold(f64::INFINITY, f64::min);
        let above = centre.z > surface_height(&triangles, centre.x, centre.y);
        let signed = if above { nearest } else { -nearest };

        let clearance = mesh.clearance(&centre);
        prop_assert!(clearance <= nearest && clearance > nearest - 1e-9, "clearance {} vs {}", clearance, nearest);

        match mesh.closest(&centre, radius) {
            Some(touch) => {
                prop_assert!(signed > -radius - 1e-9, "a touch {} behind the surface", -signed);
                prop_assert!(((touch.overlap - radius).abs() - nearest).abs() < 1e-9,
                    "overlap {} radius {} distance {}", touch.overlap, radius, nearest);
                prop_assert!((touch.normal.norm() - 1.0).abs() < 1e-12);
                if nearest > 1e-9 {
                    prop_assert!((touch.overlap - (radius - signed)).abs() < 1e-9,
                        "overlap {} expected {}", touch.overlap, radius - signed);
                    // The normal leads from the centre to the surface in front, away behind.
                    let side = if above { 1.0 } else { -1.0 };
                    let foot = centre + touch.normal * (side * nearest);
                    let foot_distance = triangles
                        .iter()
                        .map(|t| (closest_on_triangle(&foot, t) - foot).norm())
                        .fold(f64::INFINITY, f64::min);
                    prop_assert!(foot_distance < 1e-9, "the normal misses the surface by {}", foot_distance);
                }
            }
            // No touch: clear in front, or more than a radius behind (the surface is one-sided).
            None => prop_assert!(radius - signed < 1e-9 || signed < -radius + 1e-9, "no touch, yet overlap {}", radius - signed),
        }
    }
}
