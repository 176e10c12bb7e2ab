//! Heap allocations per step in the steady state (issue 24's item 2), counted by a counting
//! global allocator (`stats_alloc`) in a binary of its own, since the tests run in parallel
//! in one binary. A benchmark run by hand: `cargo run --release -p sphere-twin-tests --bin
//! alloc-count`. Prints, per case, the allocations and bytes per step over 2000 steps after
//! 2000 steps of warm-up (0 is the aim).
//!
//! With `--check` (part of `bash .ci/run`) it also fails, exit 1, when a case allocates more
//! than its bound: nothing at all on flat ground and in the loop's parts, and at most
//! [`HEIGHTFIELD_MAX_PER_STEP`] on the heightfield (a contact that appears there gets a new
//! manifold and its point list; measured 0.03 a step).

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;
use std::path::Path;
use twin::Plant;
use twin::plant::rapier::{RapierInit, RapierPlant};
use twin::robot::RobotParams;
use twin::run::session::{Drive, Session};
use twin::terrain::{RoughSpec, Surface, Terrain, generate_rough};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

const WARM: usize = 2000;
const COUNT: usize = 2000;
/// The bound on the heightfield's allocations per step for `--check`.
const HEIGHTFIELD_MAX_PER_STEP: f64 = 0.05;

/// The cases measured so far that allocate more than their bound: (name, allocations per
/// step, bound).
#[derive(Default)]
struct Over(Vec<(String, f64, f64)>);

/// Prints the allocations and bytes per step of `step` in the steady state, and notes the
/// case in `over` when it allocates more than `bound` a step.
fn per_step(over: &mut Over, name: &str, bound: f64, mut step: impl FnMut(usize) -> u64) {
    let mut last = 0;
    for k in 0..WARM {
        last = step(k);
    }
    // Steps across a possible reversal of the gearbox's Coulomb friction copy the Rapier
    // world once or twice (`RapierPlant::placed_reversals`): counted apart, the bound is on
    // the rest.
    let (mut plain, mut plain_bytes, mut placed, mut placed_allocations) = (0, 0, 0, 0);
    for k in WARM..WARM + COUNT {
        let region = Region::new(GLOBAL);
        let now = step(k);
        let c = region.change();
        if now > std::mem::replace(&mut last, now) {
            placed += 1;
            placed_allocations += c.allocations;
        } else {
            plain += c.allocations;
            plain_bytes += c.bytes_allocated;
        }
    }
    let plain_steps = (COUNT - placed).max(1) as f64;
    let allocations = plain as f64 / plain_steps;
    let placed_text = if placed > 0 {
        format!(
            "{placed} ({:.0} allocations each)",
            placed_allocations as f64 / placed as f64
        )
    } else {
        "0".to_string()
    };
    println!(
        "| {name} | {allocations:.2} | {:.0} | {placed_text} |",
        plain_bytes as f64 / plain_steps
    );
    if allocations > bound {
        over.0.push((name.to_string(), allocations, bound));
    }
}

fn bare(plant: &mut RapierPlant, k: usize) -> u64 {
    let t = k as f64 * 1e-3;
    plant.apply(ctrl::MotorTorques {
        pitch_nm: 0.2 * (std::f64::consts::TAU * 0.5 * t).sin(),
        roll_nm: 0.0,
    });
    plant.step(1e-3).expect("step");
    plant.placed_reversals()
}

fn main() {
    let check = match std::env::args().nth(1).as_deref() {
        None => false,
        Some("--check") => true,
        Some(other) => {
            eprintln!("alloc-count: unknown argument '{other}' (the only one is --check)");
            std::process::exit(2);
        }
    };
    let mut over = Over::default();
    let p = RobotParams::xk1();
    let flat = Terrain::Flat(Surface::default());
    let field = Terrain::Heightfield(
        generate_rough(&RoughSpec {
            rms_m: 0.008,
            correlation_m: 0.25,
            size_m: 10.0,
            cells: 128,
            seed: 2,
        }),
        Surface::default(),
    );
    let init = RapierInit {
        position_xy_m: [-3.0, 0.0],
        ..Default::default()
    };
    println!(
        "| per step, steady state | allocations | bytes | steps across a Coulomb reversal |\n\
         |---|---|---|---|"
    );
    for (name, terrain, bound) in [
        ("flat", &flat, 0.0),
        (
            "128x128 heightfield, 10 m",
            &field,
            HEIGHTFIELD_MAX_PER_STEP,
        ),
    ] {
        let mut plant = RapierPlant::new(&p, terrain, init, 1e-3);
        per_step(
            &mut over,
            &format!("Rapier {name}: apply + step"),
            bound,
            |k| bare(&mut plant, k),
        );
        let mut plant = RapierPlant::new(&p, terrain, init, 1e-3);
        per_step(
            &mut over,
            &format!("Rapier {name}: apply + step + true_state"),
            bound,
            |k| {
                let placed = bare(&mut plant, k);
                std::hint::black_box(plant.true_state());
                placed
            },
        );
    }
    // The loop's parts, each alone, on the default scenario (MRAC on flat ground).
    let path = sphere_twin_tests::repo_path("assets/scenarios/default.toml");
    let prep = twin::run::prepare(Path::new(&path), &[]).expect("prepare");
    let mut plant = RapierPlant::new(&p, &flat, init, 1e-3);
    let state = plant.true_state();
    let mut sensors = twin::run::build::build_sensors(&prep);
    per_step(&mut over, "the sensors' measure", 0.0, |_| {
        std::hint::black_box(sensors.measure(&state));
        0
    });
    let mut controller = twin::run::build::build_controller(Path::new(&path), &prep)
        .expect("controller")
        .expect("a feedback controller");
    let m = sensors.measure(&state);
    let r = ctrl::Reference {
        shell_rate_rad_per_sec: [3.0, 0.0],
        ..Default::default()
    };
    per_step(
        &mut over,
        "the controller's update (MRAC, the idle roll axis)",
        0.0,
        |k| {
            std::hint::black_box(controller.update(k as f64 * 1e-3, 1e-3, &m, &r));
            0
        },
    );
    let mut monitor =
        twin::run::loss_of_control::Monitor::new(twin::run::build::loss_of_control_limits(&prep));
    per_step(
        &mut over,
        "Rapier flat: apply + step + the loss-of-control monitor",
        0.0,
        |k| {
            let placed = bare(&mut plant, k);
            std::hint::black_box(monitor.check(k as f64 * 1e-3, &plant.true_state()));
            placed
        },
    );
    for (scenario, what, bound) in [
        (
            "assets/scenarios/default.toml",
            "the loop, MRAC + sensors, flat",
            0.0,
        ),
        (
            "assets/scenarios/uneven_mrac.toml",
            "the loop, MRAC + sensors, uneven field",
            HEIGHTFIELD_MAX_PER_STEP,
        ),
    ] {
        let path = sphere_twin_tests::repo_path(scenario);
        let mut s = Session::new(
            Path::new(&path),
            &["duration_secs=100".into()],
            Drive::Scenario,
            Vec::new(),
            false,
        )
        .expect("session");
        per_step(
            &mut over,
            &format!("{what} (a session, nothing recorded)"),
            bound,
            |_| {
                s.step(1).expect("step");
                s.placed_reversals().unwrap_or(0)
            },
        );
    }
    if check && !over.0.is_empty() {
        for (name, allocations, bound) in &over.0 {
            eprintln!(
                "alloc-count: '{name}' allocates {allocations:.2} times a step, over its bound \
                 {bound}: find the new allocation with `valgrind --tool=dhat` (README, \
                 \"Speed against MuJoCo\")"
            );
        }
        std::process::exit(1);
    }
}
