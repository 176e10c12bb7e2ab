//! The ground of the contact twin: flat (a half-space) or a heightfield collider, and the
//! resting height of the shell on it.

use super::*;

/// Inserts the ground; returns its collider and the height of the centre of a ball of radius
/// `radius_m` set down on it at `xy` (touching, no penetration).
pub(super) fn insert_ground(
    world: &mut PhysicsWorld,
    terrain: &Terrain,
    friction: f64,
    xy: [f64; 2],
    radius_m: f64,
) -> (ColliderHandle, f64) {
    match terrain {
        Terrain::Flat(_) => {
            let ground = world.insert_body(RigidBodyBuilder::fixed());
            let c = world.colliders.insert_with_parent(
                ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(Vector::Z))
                    .friction(friction),
                ground,
                &mut world.bodies,
            );
            (c, radius_m)
        }
        Terrain::Heightfield(grid, _) => {
            let ground = world.insert_body(RigidBodyBuilder::fixed());
            let c = world.colliders.insert_with_parent(
                heightfield_collider(grid).friction(friction),
                ground,
                &mut world.bodies,
            );
            (c, resting_centre_height(world, c, grid, xy, radius_m))
        }
    }
}

/// The lowest centre height at `xy` at which a ball of radius `radius_m` touches the
/// collider `ground` without penetrating it: from above every node within `2 r`, the centre is
/// lowered by its clearance `d - r` (d its distance to the surface) until the clearance is
/// below 1e-12 m. The distance changes by at most the height change, so each step stays
/// clear of the surface, and the iteration ends at the first contact below the start.
pub(super) fn resting_centre_height(
    world: &PhysicsWorld,
    ground: ColliderHandle,
    grid: &HeightGrid,
    xy: [f64; 2],
    radius_m: f64,
) -> f64 {
    let collider = &world.colliders[ground];
    let (shape, pose) = (collider.shape(), *collider.position());
    let mut z = grid.max_height_near(xy[0], xy[1], 2.0 * radius_m) + radius_m;
    for _ in 0..500 {
        let d = shape.distance_to_point(&pose, dvec(xy[0], xy[1], z), false);
        let clearance = d - radius_m;
        if clearance.abs() < 1e-12 {
            break;
        }
        z -= clearance;
    }
    z
}

/// The heightfield as a Rapier collider in the z-up world: parry's heightfield is y-up with
/// rows along its local z, so it is rotated +90° about x (local z becomes world -y) and the
/// rows are flipped so file row 0 lies at world y = -size_y / 2.
pub fn heightfield_collider(grid: &HeightGrid) -> ColliderBuilder {
    let (rows, cols) = (grid.rows, grid.cols);
    let mut data = vec![0.0; rows * cols];
    // Column-major: data[i + j * rows] is local row i (local z), column j (x).
    for i in 0..rows {
        for j in 0..cols {
            data[i + j * rows] = grid.at(rows - 1 - i, j);
        }
    }
    let heights = Array2::new(rows, cols, data);
    let scale = dvec(grid.size_x_m, 1.0, grid.size_y_m);
    ColliderBuilder::heightfield_with_flags(heights, scale, HeightFieldFlags::FIX_INTERNAL_EDGES)
        .rotation(dvec(FRAC_PI_2, 0.0, 0.0))
}
