//! An all-zero heightfield gives the flat-ground trajectory to 2e-14 m over 3 s (measured 1.1e-14 m
//! since round 26's moved first moments, 6.6e-15 m before).

use super::{flat, rapier};
use ctrl::MotorTorques;
use sphere_twin_tests::repo_path;
use twin::plant::Plant;
use twin::terrain::{Surface, Terrain};

#[test]
fn zero_heightfield_equals_flat_ground() {
    let terrain =
        Terrain::load(&repo_path("terrains/flat.toml")).expect("bundled flat heightfield");
    let Terrain::Heightfield(grid, _) = &terrain else {
        panic!("flat.toml is a heightfield")
    };
    assert!(grid.heights_m.iter().all(|h| *h == 0.0), "all-zero heights");
    let hf = Terrain::Heightfield(
        grid.clone(),
        Surface {
            friction: 1.0,
            rolling_resistance: 0.0,
        },
    );
    let (mut a, mut b) = (rapier(&flat(), 0.0, 1e-3), rapier(&hf, 0.0, 1e-3));
    let mut worst: f64 = 0.0;
    for i in 0..3000 {
        let u = MotorTorques {
            pitch_nm: if i < 1500 { 0.1 } else { -0.05 },
            roll_nm: 0.03,
        };
        a.apply(u);
        b.apply(u);
        a.step(1e-3).expect("finite");
        b.step(1e-3).expect("finite");
        let (pa, pb) = (a.true_state().position_m, b.true_state().position_m);
        worst = worst.max((0..3).map(|k| (pa[k] - pb[k]).abs()).fold(0.0, f64::max));
    }
    // Measured 1.1e-14 m: a few ulps of the positions (about 50 ulps of 1 m).
    assert!(worst < 2e-14, "heightfield vs flat: {worst:e} m");
}
