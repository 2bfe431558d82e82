//! Per-axis periodicity of the box: along a walled axis there are no images (separations are
//! plain differences, `wrap` leaves the coordinate alone, the cell grid does not wrap), and the
//! neighbour list still holds exactly the pairs within `R_i + R_j + skin`. The reference pairs
//! are computed here by trying every image explicitly, independently of the engine's
//! minimum-image code.

use dem_core::neighbour::brute_force_pairs;
use dem_core::{NeighbourList, Particle, PeriodicBox, Rng, Vec3};
use proptest::prelude::*;
use serde::Deserialize;
use serde::de::value::{Error as ValueError, MapDeserializer};

/// Every pair within `R_i + R_j + skin` of some image of the other: images shifted by −1, 0
/// and +1 periods along a periodic axis (positions within one period of each other need no
/// more), none along a walled one. Sorted `(smaller id, larger id)` keys.
fn pairs_by_images(particles: &[Particle], domain: &PeriodicBox, skin: f64) -> Vec<(u64, u64)> {
    let shifts = |periodic: bool| if periodic { vec![-1.0, 0.0, 1.0] } else { vec![0.0] };
    let (sx, sy) = (shifts(domain.periodic_x()), shifts(domain.periodic_y()));
    let mut out = Vec::new();
    for (k, a) in particles.iter().enumerate() {
        for b in &particles[k + 1..] {
            let reach = a.radius + b.radius + skin;
            let close = sx.iter().any(|&kx| {
                sy.iter().any(|&ky| {
                    let image = b.position + Vec3::new(kx * domain.lx, ky * domain.ly, 0.0);
                    (image - a.position).norm_squared() < reach * reach
                })
            });
            if close {
                out.push((a.id.min(b.id), a.id.max(b.id)));
            }
        }
    }
    out.sort_unstable();
    out
}

/// The list's pairs as sorted `(smaller id, larger id)` keys, each stored smaller id first and
/// listed once.
fn list_keys(list: &NeighbourList<()>, particles: &[Particle]) -> Vec<(u64, u64)> {
    let mut keys: Vec<(u64, u64)> = list
        .pairs
        .iter()
        .map(|pair| {
            let (a, b) = (particles[pair.i as usize].id, particles[pair.j as usize].id);
            assert!(a < b, "pair stored with the larger id first: {a} {b}");
            (a, b)
        })
        .collect();
    keys.sort_unstable();
    let distinct = keys.windows(2).all(|w| w[0] != w[1]);
    assert!(distinct, "a pair listed twice");
    keys
}

fn sphere(id: u64, x: f64, y: f64, z: f64, radius: f64) -> Particle {
    Particle::solid_sphere(id, Vec3::new(x, y, z), Vec3::zeros(), radius, 1.0)
}

#[test]
fn particles_at_opposite_walled_ends_are_not_neighbours() {
    let (lx, ly, skin) = (6.0, 7.0, 0.1);
    // Centres 0.4 apart through the periodic boundary, lx − 0.4 apart directly; radius 0.5.
    let particles = vec![sphere(0, 0.2, 3.0, 1.0, 0.5), sphere(1, lx - 0.2, 3.0, 1.0, 0.5)];
    for (periodic_x, expected) in [(true, vec![(0, 1)]), (false, vec![])] {
        let domain = PeriodicBox::with_periodicity(lx, ly, periodic_x, true);
        let mut list = NeighbourList::<()>::new(skin);
        list.check_box(&domain, 0.5).unwrap();
        list.rebuild(&particles, &domain);
        assert_eq!(list_keys(&list, &particles), expected, "periodic_x = {periodic_x}");
        assert_eq!(brute_force_pairs(&particles, &domain, skin), expected, "periodic_x = {periodic_x}");
        let d = domain.separation(&particles[0].position, &particles[1].position);
        let expected_dx = if periodic_x { -0.4 } else { lx - 0.4 };
        assert!((d.x - expected_dx).abs() < 1e-12 && d.y == 0.0 && d.z == 0.0, "{d:?}");
        let d = domain.separation_any(&particles[0].position, &particles[1].position);
        assert!((d.x - expected_dx).abs() < 1e-12 && d.y == 0.0 && d.z == 0.0, "{d:?}");
    }
    // The same along y.
    let particles = vec![sphere(0, 3.0, 0.2, 1.0, 0.5), sphere(1, 3.0, ly - 0.2, 1.0, 0.5)];
    let walled_y = PeriodicBox::with_periodicity(lx, ly, true, false);
    let mut list = NeighbourList::<()>::new(skin);
    list.rebuild(&particles, &walled_y);
    assert!(list.pairs.is_empty());
    assert!((walled_y.separation(&particles[0].position, &particles[1].position).y - (ly - 0.4)).abs() < 1e-12);
    list.rebuild(&particles, &PeriodicBox::new(lx, ly));
    assert_eq!(list_keys(&list, &particles), vec![(0, 1)]);
}

#[test]
fn wrap_is_the_identity_on_a_walled_axis() {
    let (lx, ly) = (5.0, 3.0);
    let cases = [(-0.5, -1.25), (7.5, 4.0), (2.0, 1.0), (-1e-18, 3.0), (5.0, 0.0)];
    let walled_x = PeriodicBox::with_periodicity(lx, ly, false, true);
    let walled_y = PeriodicBox::with_periodicity(lx, ly, true, false);
    let walled = PeriodicBox::with_periodicity(lx, ly, false, false);
    for (x, y) in cases {
        let mut p = Vec3::new(x, y, 0.75);
        walled.wrap(&mut p);
        assert_eq!((p.x, p.y, p.z), (x, y, 0.75));
        let mut p = Vec3::new(x, y, 0.75);
        walled_x.wrap(&mut p);
        assert_eq!(p.x, x);
        assert!((0.0..ly).contains(&p.y) && ((p.y - y) / ly - ((p.y - y) / ly).round()).abs() < 1e-12);
        let mut p = Vec3::new(x, y, 0.75);
        walled_y.wrap(&mut p);
        assert_eq!(p.y, y);
        assert!((0.0..lx).contains(&p.x) && ((p.x - x) / lx - ((p.x - x) / lx).round()).abs() < 1e-12);
    }
}

#[test]
fn accessors_and_constructors() {
    let b = PeriodicBox::new(4.0, 5.0);
    assert!(b.periodic_x() && b.periodic_y());
    assert_eq!(b, PeriodicBox::with_periodicity(4.0, 5.0, true, true));
    assert_eq!((b.lx, b.ly, b.area()), (4.0, 5.0, 20.0));
    let w = PeriodicBox::with_periodicity(4.0, 5.0, false, true);
    assert!(!w.periodic_x() && w.periodic_y());
    assert_ne!(b, w);
}

/// In a periodic box the separation is what the minimum image computed before per-axis
/// periodicity, bit for bit: half a period as `0.5 * l`, then one comparison each way.
#[test]
fn periodic_separation_is_bit_identical_to_the_plain_minimum_image() {
    fn image(d: f64, period: f64) -> f64 {
        let half = 0.5 * period;
        if d > half {
            d - period
        } else if d < -half {
            d + period
        } else {
            d
        }
    }
    let mut rng = Rng::seed_from(16);
    for _ in 0..20_000 {
        let (lx, ly) = (1.0 + 30.0 * rng.uniform(), 1.0 + 30.0 * rng.uniform());
        let domain = PeriodicBox::new(lx, ly);
        let a = Vec3::new(lx * rng.uniform(), ly * rng.uniform(), 3.0 * rng.uniform());
        // Half the cases exactly half a period apart along an axis (the comparisons' edge).
        let b = if rng.uniform() < 0.5 {
            Vec3::new(lx * rng.uniform(), ly * rng.uniform(), 3.0 * rng.uniform())
        } else {
            Vec3::new(a.x + 0.5 * lx, a.y - 0.5 * ly, a.z)
        };
        let d = domain.separation(&a, &b);
        let raw = b - a;
        assert_eq!(d.x.to_bits(), image(raw.x, lx).to_bits());
        assert_eq!(d.y.to_bits(), image(raw.y, ly).to_bits());
        assert_eq!(d.z.to_bits(), raw.z.to_bits());
        let any = domain.separation_any(&a, &b);
        assert_eq!(any.x.to_bits(), (raw.x - lx * (raw.x / lx).round()).to_bits());
        assert_eq!(any.y.to_bits(), (raw.y - ly * (raw.y / ly).round()).to_bits());
    }
}

#[test]
fn check_box_needs_twice_the_cutoff_only_along_periodic_sides() {
    // Radius 0.5, skin 0.1: cutoff 1.1, so a periodic side must exceed 2.2.
    let list = NeighbourList::<()>::new(0.1);
    assert!(list.check_box(&PeriodicBox::new(2.0, 10.0), 0.5).is_err());
    assert!(list.check_box(&PeriodicBox::new(10.0, 2.0), 0.5).is_err());
    assert!(list.check_box(&PeriodicBox::new(2.3, 2.3), 0.5).is_ok());
    assert!(list.check_box(&PeriodicBox::with_periodicity(2.0, 10.0, false, true), 0.5).is_ok());
    assert!(list.check_box(&PeriodicBox::with_periodicity(2.0, 10.0, true, false), 0.5).is_err());
    assert!(list.check_box(&PeriodicBox::with_periodicity(0.8, 1.5, false, false), 0.5).is_ok());
}

/// A key-value map of numbers and booleans that serde can deserialize a struct from, standing
/// in for a JSON object (`{"lx": 10.0, "ly": 4.0}`) without a format crate.
#[derive(Clone, Copy)]
enum Value {
    Number(f64),
    Flag(bool),
}

impl<'de> serde::Deserializer<'de> for Value {
    type Error = ValueError;
    fn deserialize_any<V: serde::de::Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        match self {
            Value::Number(x) => visitor.visit_f64(x),
            Value::Flag(b) => visitor.visit_bool(b),
        }
    }
    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

impl<'de> serde::de::IntoDeserializer<'de, ValueError> for Value {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

fn from_map(entries: &[(&'static str, Value)]) -> Result<PeriodicBox, ValueError> {
    PeriodicBox::deserialize(MapDeserializer::<_, ValueError>::new(entries.iter().copied()))
}

#[test]
fn old_serialized_form_is_a_periodic_box() {
    let old = from_map(&[("lx", Value::Number(10.0)), ("ly", Value::Number(4.0))]).unwrap();
    assert!(old.periodic_x() && old.periodic_y());
    assert_eq!((old.lx, old.ly), (10.0, 4.0));
    assert_eq!(old, PeriodicBox::new(10.0, 4.0));
    // It separates as a periodic box: 9.8 → 0.2 is +0.4 through the boundary.
    let d = old.separation(&Vec3::new(9.8, 1.0, 0.0), &Vec3::new(0.2, 1.0, 0.0));
    assert!((d.x - 0.4).abs() < 1e-12);
    let walled = from_map(&[
        ("lx", Value::Number(10.0)),
        ("ly", Value::Number(4.0)),
        ("periodic_x", Value::Flag(false)),
        ("periodic_y", Value::Flag(true)),
    ])
    .unwrap();
    assert_eq!(walled, PeriodicBox::with_periodicity(10.0, 4.0, false, true));
    let d = walled.separation(&Vec3::new(9.8, 1.0, 0.0), &Vec3::new(0.2, 1.0, 0.0));
    assert!((d.x + 9.6).abs() < 1e-12);
    let only_y =
        from_map(&[("lx", Value::Number(3.0)), ("ly", Value::Number(4.0)), ("periodic_y", Value::Flag(false))]);
    assert_eq!(only_y.unwrap(), PeriodicBox::with_periodicity(3.0, 4.0, true, false));
    assert!(from_map(&[("lx", Value::Number(3.0))]).is_err(), "ly is required");
}

/// One coordinate along a side of length `l`: uniform inside, near or on either end, or (on a
/// walled axis only, `outside`) a little outside, as a particle may stray between the
/// caller's checks.
fn coordinate(l: f64, outside: bool) -> impl Strategy<Value = f64> {
    let stray = if outside { 1 } else { 0 };
    prop_oneof![
        6 => (0.0..1.0f64).prop_map(move |u| u * l),
        2 => 0.0..0.05f64,
        2 => (0.0..0.05f64).prop_map(move |u| l - u),
        1 => Just(0.0),
        1 => Just(l * (1.0 - f64::EPSILON)),
        stray => (0.0..0.6f64).prop_map(|u| -u),
        stray => (0.0..0.6f64).prop_map(move |u| l + u),
    ]
}

/// A box with the given periodicity (sides from below the cutoff to many cutoffs, a periodic
/// side always above twice the largest cutoff, 2 · (2 · 0.6 + 0.4) = 3.2), a skin, and particles with ids in an order
/// other than memory order.
fn configuration(periodic_x: bool, periodic_y: bool) -> impl Strategy<Value = (PeriodicBox, f64, Vec<Particle>)> {
    let side = |periodic: bool| if periodic { 3.3f64..12.0 } else { 0.6f64..12.0 };
    (side(periodic_x), side(periodic_y), 0.01f64..0.4).prop_flat_map(move |(lx, ly, skin)| {
        let particle = (
            coordinate(lx, !periodic_x),
            coordinate(ly, !periodic_y),
            prop_oneof![8 => 0.0f64..4.0, 1 => 500.0f64..501.0],
            0.2f64..0.6,
        );
        (prop::collection::vec(particle, 2..120), 0u64..1000).prop_map(move |(raw, offset)| {
            let n = raw.len() as u64;
            // Ids `offset + 3·((k·p) mod n)` with a prime p > n: distinct, and not in memory
            // order.
            let particles = raw
                .into_iter()
                .enumerate()
                .map(|(k, (x, y, z, r))| sphere(offset + 3 * ((k as u64 * 7919) % n), x, y, z, r))
                .collect();
            (PeriodicBox::with_periodicity(lx, ly, periodic_x, periodic_y), skin, particles)
        })
    })
}

/// Builds the list, checks it against both oracles, then moves every particle by
/// `displacements` (wrapping along the periodic axes), rebuilds the same list and checks again.
fn check_build_move_rebuild(domain: PeriodicBox, skin: f64, mut particles: Vec<Particle>, displacements: &[[f64; 3]]) {
    let ids: std::collections::BTreeSet<u64> = particles.iter().map(|p| p.id).collect();
    if ids.len() != particles.len() {
        return;
    }
    let mut list = NeighbourList::<()>::new(skin);
    let max_radius = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    list.check_box(&domain, max_radius).unwrap();
    for p in &mut particles {
        domain.wrap(&mut p.position);
    }
    for round in 0..2 {
        list.rebuild(&particles, &domain);
        let expected = pairs_by_images(&particles, &domain, skin);
        assert_eq!(brute_force_pairs(&particles, &domain, skin), expected, "oracle, round {round}, {domain:?}");
        assert_eq!(list_keys(&list, &particles), expected, "list, round {round}, {domain:?}");
        for (p, d) in particles.iter_mut().zip(displacements) {
            p.position += Vec3::new(d[0], d[1], d[2]);
            domain.wrap(&mut p.position);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(150))]

    #[test]
    fn walled_x_list_equals_brute_force(
        (domain, skin, particles) in configuration(false, true),
        moves in prop::collection::vec(prop::array::uniform3(-0.7f64..0.7), 120),
    ) {
        check_build_move_rebuild(domain, skin, particles, &moves);
    }

    #[test]
    fn walled_y_list_equals_brute_force(
        (domain, skin, particles) in configuration(true, false),
        moves in prop::collection::vec(prop::array::uniform3(-0.7f64..0.7), 120),
    ) {
        check_build_move_rebuild(domain, skin, particles, &moves);
    }

    #[test]
    fn walled_both_list_equals_brute_force(
        (domain, skin, particles) in configuration(false, false),
        moves in prop::collection::vec(prop::array::uniform3(-0.7f64..0.7), 120),
    ) {
        check_build_move_rebuild(domain, skin, particles, &moves);
    }

    /// The periodic box as a control: the same checks pass, the oracle trying all images.
    #[test]
    fn periodic_list_equals_brute_force(
        (domain, skin, particles) in configuration(true, true),
        moves in prop::collection::vec(prop::array::uniform3(-0.7f64..0.7), 120),
    ) {
        check_build_move_rebuild(domain, skin, particles, &moves);
    }
}

/// A dense walled-both bed with particles far outside the box on every side: no panic, and the
/// list is still exact (the strays are counted in the end columns).
#[test]
fn strays_outside_a_walled_box_are_safe() {
    let domain = PeriodicBox::with_periodicity(8.0, 5.0, false, false);
    let mut rng = Rng::seed_from(7);
    let mut particles: Vec<Particle> = (0..300)
        .map(|k| sphere(k, 8.0 * rng.uniform(), 5.0 * rng.uniform(), 2.0 * rng.uniform(), 0.3 + 0.2 * rng.uniform()))
        .collect();
    for (k, (x, y)) in
        [(-3.0, 2.0), (11.0, 2.0), (4.0, -2.5), (4.0, 9.0), (-1e9, 1e9), (f64::MAX, -f64::MAX), (-0.1, -0.1)]
            .into_iter()
            .enumerate()
    {
        particles.push(sphere(1000 + k as u64, x, y, 1.0, 0.5));
        particles.push(sphere(2000 + k as u64, x + 0.3, y, 1.2, 0.5));
    }
    let mut list = NeighbourList::<()>::new(0.2);
    list.rebuild(&particles, &domain);
    let expected = pairs_by_images(&particles, &domain, 0.2);
    assert!(expected.contains(&(1000, 2000)) && expected.contains(&(1006, 2006)));
    assert_eq!(list_keys(&list, &particles), expected);
    let order = list.spatial_order(&particles, &domain).to_vec();
    let mut sorted = order.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..particles.len() as u32).collect::<Vec<_>>());
}
