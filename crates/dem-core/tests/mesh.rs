//! A closed mesh through the public API: a cube container written as ASCII STL, read, placed,
//! and queried inside (the particles' side) and outside (escaped) near faces, edges and
//! corners. Reference values are the cube's analytic distances.

use dem_core::{MeshFeature, TriangleMesh, Vec3, parse_stl};

/// The unit cube [0, 1]³ as twelve triangles with normals pointing inwards (a container).
fn cube_inward() -> Vec<[Vec3; 3]> {
    let mut triangles = Vec::new();
    for axis in 0..3 {
        let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0.0, 1.0] {
            let corner = |a: f64, b: f64| {
                let mut p = Vec3::zeros();
                p[axis] = side;
                p[u] = a;
                p[w] = b;
                p
            };
            let inward = if side == 0.0 { Vec3::ith(axis, 1.0) } else { Vec3::ith(axis, -1.0) };
            let (p00, p10, p11, p01) = (corner(0.0, 0.0), corner(1.0, 0.0), corner(1.0, 1.0), corner(0.0, 1.0));
            for mut t in [[p00, p10, p11], [p00, p11, p01]] {
                if (t[1] - t[0]).cross(&(t[2] - t[0])).dot(&inward) < 0.0 {
                    t.swap(1, 2);
                }
                triangles.push(t);
            }
        }
    }
    triangles
}

fn ascii_stl(triangles: &[[Vec3; 3]]) -> String {
    let mut text = String::from("solid cube\n");
    for t in triangles {
        text += "  facet normal 0 0 0\n    outer loop\n";
        for p in t {
            text += &format!("      vertex {} {} {}\n", p.x, p.y, p.z);
        }
        text += "    endloop\n  endfacet\n";
    }
    text + "endsolid cube\n"
}

#[test]
fn cube_container_inside_and_escaped() {
    let triangles = parse_stl(ascii_stl(&cube_inward()).as_bytes()).unwrap();
    assert_eq!(triangles, cube_inward());
    // Placed as the cube [-1, 1]³.
    let mesh = TriangleMesh::transformed(&triangles, 2.0, Vec3::repeat(-1.0)).unwrap();
    assert_eq!(mesh.vertex_count(), 8);
    assert_eq!(mesh.bounding_box(), (Vec3::repeat(-1.0), Vec3::repeat(1.0)));
    let r = 0.5;

    // Inside, 0.2 from the top face: pushed down by it.
    let touch = mesh.closest(&Vec3::new(0.1, -0.3, 0.8), r).unwrap();
    assert!((touch.normal - Vec3::z()).norm() < 1e-12, "{:?}", touch.normal);
    assert!((touch.overlap - 0.3).abs() < 1e-12);
    // Inside, clear of every face.
    assert!(mesh.closest(&Vec3::new(0.1, -0.3, 0.2), r).is_none());

    // Outside beyond an edge (escaped): the closest point is on the edge x = y = 1, the centre
    // 0.1·√2 behind it; the normal points from the edge outwards, into the solid.
    let touch = mesh.closest(&Vec3::new(1.1, 1.1, 0.5), r).unwrap();
    let d = 0.1 * 2f64.sqrt();
    assert!((touch.overlap - (r + d)).abs() < 1e-12, "{}", touch.overlap);
    assert!((touch.normal - Vec3::new(1.0, 1.0, 0.0) / 2f64.sqrt()).norm() < 1e-12, "{:?}", touch.normal);
    assert!(matches!(touch.feature, MeshFeature::Edge(_)), "{:?}", touch.feature);

    // Outside beyond a corner: 0.1·√3 behind the vertex (1, 1, 1).
    let touch = mesh.closest(&Vec3::repeat(1.1), r).unwrap();
    let d = 0.1 * 3f64.sqrt();
    assert!((touch.overlap - (r + d)).abs() < 1e-12, "{}", touch.overlap);
    assert!((touch.normal - Vec3::repeat(1.0) / 3f64.sqrt()).norm() < 1e-12, "{:?}", touch.normal);
    let MeshFeature::Vertex(i) = touch.feature else { panic!("{:?}", touch.feature) };
    assert_eq!(mesh.vertex(i), Vec3::repeat(1.0));

    // Behind the floor by less than a radius: escaped. Farther behind, no contact: the surface
    // is one-sided, and a centre a radius behind it cannot have crossed it unseen (a step
    // moves a particle by far less), so it is on the other side of an open mesh.
    let touch = mesh.closest(&Vec3::new(0.0, 0.0, -1.3), r).unwrap();
    assert!((touch.overlap - (r + 0.3)).abs() < 1e-12);
    assert!((touch.normal - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    assert!(mesh.closest(&Vec3::new(0.0, 0.0, -4.0), r).is_none());
    assert!(mesh.closest(&Vec3::new(0.0, 0.0, -1.0 - r - 1e-9), r).is_none());

    // Inside, near a corner: three faces 0.1 away, one contact with one of them.
    let touch = mesh.closest(&Vec3::repeat(0.9), r).unwrap();
    assert!((touch.overlap - 0.4).abs() < 1e-12);
    assert!([Vec3::x(), Vec3::y(), Vec3::z()].iter().any(|n| (touch.normal - n).norm() < 1e-12), "{:?}", touch.normal);

    // Clearance: a lower bound on the distance, inside and out.
    for (p, d) in [(Vec3::new(0.1, -0.3, 0.8), 0.2), (Vec3::repeat(1.1), 0.1 * 3f64.sqrt()), (Vec3::zeros(), 1.0)] {
        let c = mesh.clearance(&p);
        assert!(c <= d && c > d - 1e-9, "{c} vs {d}");
    }
}
