//! The exact sphere-on-heightfield contact (`twin::plant::rapier::terrain_contact`) against parry's own
//! closest-point query and against geometry with known answers:
//! - on rough ground its deepest contact is parry's `query::contact` (the global closest
//!   point), and every contact is a true closest point of its triangle, on the surface;
//! - on an all-zero field, wherever the centre is (over a vertex, an edge, a face), exactly
//!   one contact with normal +y and depth `y - r`;
//! - in a V-groove two symmetric contacts; over a ridge one, on the ridge line;
//! - the triangle ids it reports are parry's.

use rand::Rng;
use rapier3d_f64::parry::math::{Pose, Vector};
use rapier3d_f64::parry::query::{self, PointQuery, Ray, RayCast};
use rapier3d_f64::parry::shape::{Ball, HeightField, Segment, Triangle};
use rapier3d_f64::parry::utils::Array2;
use sphere_twin_tests::rng;
use twin::plant::rapier::terrain_contact::{SphereContact, sphere_heightfield_contacts};
use twin::terrain::{RoughSpec, generate_rough};

const R: f64 = 0.15;
const PREDICTION: f64 = 0.002;

/// A heightfield in parry's local frame (y up) of `n x n` nodes over `size` metres, with
/// heights `h(x, z)`.
fn field(n: usize, size: f64, h: impl Fn(f64, f64) -> f64) -> HeightField {
    let mut data = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let x = -0.5 * size + size * j as f64 / (n - 1) as f64;
            let z = -0.5 * size + size * i as f64 / (n - 1) as f64;
            data[i + j * n] = h(x, z);
        }
    }
    HeightField::new(Array2::new(n, n, data), Vector::new(size, 1.0, size))
}

fn contacts(hf: &HeightField, centre: Vector) -> Vec<SphereContact> {
    let mut out = Vec::new();
    sphere_heightfield_contacts(hf, centre, R, PREDICTION, &mut out);
    out
}

#[test]
fn deepest_contact_is_parrys_closest_point_on_rough_ground() {
    let grid = generate_rough(&RoughSpec {
        rms_m: 0.03,
        correlation_m: 0.15,
        size_m: 4.0,
        cells: 64,
        seed: 11,
    });
    let n = grid.rows;
    let hf = field(n, grid.size_x_m, |x, z| {
        let j = ((x / grid.size_x_m + 0.5) * (n - 1) as f64).round() as usize;
        let i = ((z / grid.size_y_m + 0.5) * (n - 1) as f64).round() as usize;
        grid.at(i, j)
    });
    let mut rng = rng(5);
    let (mut with_contact, mut multiple) = (0, 0);
    for _ in 0..4000 {
        let x = rng.random_range(-1.5..1.5);
        let z = rng.random_range(-1.5..1.5);
        // Lower the ball until it touches (the distance to the surface is R), then move it
        // within ±3 mm of touching.
        let mut y = 1.0;
        for _ in 0..20 {
            y += R - hf.distance_to_local_point(Vector::new(x, y, z), true);
        }
        let centre = Vector::new(x, y + rng.random_range(-0.003..0.003), z);
        let ours = contacts(&hf, centre);
        let theirs = query::contact(
            &Pose::identity(),
            &hf,
            &Pose::from_translation(centre),
            &Ball::new(R),
            PREDICTION,
        )
        .expect("parry supports heightfield-ball");
        match (ours.first(), theirs) {
            (None, None) => {}
            (Some(c), Some(t)) => {
                with_contact += 1;
                multiple += usize::from(ours.len() > 1);
                assert!(
                    (c.dist - t.dist).abs() < 1e-9,
                    "depth {} vs parry {} at {centre:?}",
                    c.dist,
                    t.dist
                );
                assert!(
                    (c.point - t.point1).length() < 1e-6,
                    "point {:?} vs parry {:?}",
                    c.point,
                    t.point1
                );
                assert!(
                    (c.normal - t.normal1).length() < 1e-6,
                    "normal at {centre:?}"
                );
            }
            (a, b) => panic!("contact disagreement at {centre:?}: ours {a:?}, parry {b:?}"),
        }
        for c in &ours {
            let tri = hf
                .triangle_at_id(c.triangle)
                .expect("a triangle id of the field");
            assert!(
                tri.distance_to_local_point(c.point, true) < 1e-12,
                "the point lies on the reported triangle"
            );
            let offset = centre - c.point;
            assert!((offset.length() - R - c.dist).abs() < 1e-12);
            assert!((offset.normalize() - c.normal).length() < 1e-9);
            assert!(
                (tri.project_local_point(centre, true).point - c.point).length() < 1e-9,
                "each contact is its triangle's closest point to the centre"
            );
            assert!(
                is_local_minimum(&hf, &tri, centre, c.point),
                "a surface point next to the contact {:?} is closer to the centre {centre:?}",
                c.point
            );
        }
        for (k, a) in ours.iter().enumerate() {
            for b in &ours[k + 1..] {
                assert!((a.point - b.point).length() > 1e-6, "no duplicate contacts");
            }
        }
    }
    assert!(with_contact > 2500, "most samples touch: {with_contact}");
    assert!(
        multiple > 0,
        "rough ground must give some multi-contact cases"
    );
}

/// No surface point on a small circle around `p` (found by vertical rays) is closer to
/// `centre`. The circle is 1 µm, or half the distance to the nearest edge of `tri` when `p` is
/// inside the face (the surface is that plane there).
fn is_local_minimum(hf: &HeightField, tri: &Triangle, centre: Vector, p: Vector) -> bool {
    let d = (centre - p).length();
    let to_edge = [(tri.a, tri.b), (tri.b, tri.c), (tri.c, tri.a)]
        .iter()
        .map(|(a, b)| Segment::new(*a, *b).distance_to_local_point(p, true))
        .fold(f64::MAX, f64::min);
    let radius = if to_edge > 1e-9 {
        (0.5 * to_edge).min(1e-6)
    } else {
        1e-6
    };
    (0..16).all(|k| {
        let a = k as f64 * std::f64::consts::TAU / 16.0;
        let (x, z) = (p.x + radius * a.cos(), p.z + radius * a.sin());
        let ray = Ray::new(Vector::new(x, 10.0, z), -Vector::Y);
        hf.cast_local_ray(&ray, 100.0, true)
            .is_none_or(|toi| (centre - ray.point_at(toi)).length() >= d - 1e-13)
    })
}

#[test]
fn flat_field_gives_the_half_space_contact_everywhere() {
    let hf = field(11, 2.0, |_, _| 0.0);
    // Over a vertex (cell corners are every 0.2 m), over an edge, over the diagonal, in a face.
    for (x, z) in [
        (0.0, 0.0),
        (0.2, 0.05),
        (0.1, 0.1),
        (0.13, 0.71),
        (-0.6, 0.4),
    ] {
        for y in [R - 1e-4, R, R + 1e-3] {
            let c = contacts(&hf, Vector::new(x, y, z));
            assert_eq!(c.len(), 1, "one contact at ({x}, {y}, {z}): {c:?}");
            assert!(
                (c[0].normal - Vector::Y).length() < 1e-15,
                "{:?}",
                c[0].normal
            );
            assert!((c[0].dist - (y - R)).abs() < 1e-15);
            assert!((c[0].point - Vector::new(x, 0.0, z)).length() < 1e-15);
        }
    }
    assert!(contacts(&hf, Vector::new(0.0, R + 0.01, 0.0)).is_empty());
}

#[test]
fn groove_gives_two_symmetric_contacts_and_ridge_one() {
    let slope: f64 = 0.3;
    let groove = field(41, 2.0, |x, _| slope * x.abs());
    // The ball resting in the groove touches each flank at distance R along its normal.
    let theta = slope.atan();
    let y = R / theta.cos();
    let c = contacts(&groove, Vector::new(0.0, y, 0.37));
    assert_eq!(c.len(), 2, "{c:?}");
    let sx = c[0].normal.x + c[1].normal.x;
    assert!(sx.abs() < 1e-12, "symmetric normals: {c:?}");
    for k in &c {
        assert!((k.normal.x.abs() - theta.sin()).abs() < 1e-12);
        assert!(k.dist.abs() < 1e-12, "touching: {}", k.dist);
    }
    let ridge = field(41, 2.0, |x, _| -slope * x.abs());
    let c = contacts(&ridge, Vector::new(0.0, R, 0.37));
    assert_eq!(c.len(), 1, "one contact on the ridge line: {c:?}");
    assert!(c[0].point.x.abs() < 1e-12 && c[0].normal == Vector::Y);
}
