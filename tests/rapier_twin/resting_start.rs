//! A run from rest starts at rest: the robot is set down on the uneven field touching it (no
//! drop, no penetration). Where the ground is level enough (the bundled scenarios' and
//! studies' start points among them) the centre's vertical speed stays under 1 mm/s over the
//! first 0.1 s; elsewhere the ball starts to roll down the local slope (1.7 mm/s after 0.1 s
//! on a 5 % slope is that, not a drop: a 1 cm drop hits at 440 mm/s), so at 20 random points
//! the check is that it does not fall: under 1 mm/s over the first 10 ms (a free fall
//! reaches 98 mm/s in 10 ms).

use super::frictionless_xk1;
use ctrl::MotorTorques;
use sphere_twin_tests::repo_path;
use twin::plant::Plant;
use twin::plant::rapier::{RapierInit, RapierPlant, heightfield_collider};
use twin::terrain::Terrain;

#[test]
fn resting_start_on_the_uneven_field() {
    let terrain = Terrain::load(&repo_path("terrains/uneven.toml")).expect("bundled terrain");
    let Terrain::Heightfield(grid, _) = &terrain else {
        panic!("heightfield")
    };
    let p = frictionless_xk1();
    let r = p.shell.radius_m;
    // The surface, independently of the plant: parry's distance to the same collider.
    let collider = heightfield_collider(grid).build();
    let mut g = sphere_twin_tests::rng(3);
    let random: Vec<[f64; 2]> = (0..20)
        .map(|_| {
            use rand::Rng;
            [g.random_range(-4.0..4.0), g.random_range(-4.0..4.0)]
        })
        .collect();
    let level = [
        [-3.0, 0.0],
        [-4.5, 0.0],
        [-4.0, 0.0],
        [0.0, 0.0],
        [3.5, 3.5],
    ];
    for (xy, steps, limit) in level
        .iter()
        .map(|xy| (*xy, 100, 1e-3))
        .chain(random.iter().map(|xy| (*xy, 10, 1e-3)))
    {
        let mut a = RapierPlant::new(
            &p,
            &terrain,
            RapierInit {
                position_xy_m: xy,
                pendulum_rad: [0.0, 0.0],
            },
            1e-3,
        );
        let c = a.true_state().position_m;
        let d = collider.shape().distance_to_point(
            collider.position(),
            rapier3d_f64::prelude::Vector::new(c[0], c[1], c[2]),
            false,
        );
        assert!(
            (d - r).abs() < 1e-9,
            "at {xy:?}: centre {d} m from the surface, radius {r}"
        );
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            a.apply(MotorTorques::default());
            a.step(1e-3).expect("finite");
            worst = worst.max(a.true_state().velocity_m_per_sec[2].abs());
        }
        assert!(
            worst < limit,
            "at {xy:?}: vertical speed up to {worst} m/s over {steps} ms"
        );
    }
}
