//! `twin render SCENARIO --out DIR`: PNG frames and an animated GIF of a run, rendered
//! headless with wgpu (a GPU, or Mesa's lavapipe / llvmpipe on the CPU).

use super::CliError;
use crate::error::InputError;
use crate::record::Discard;
use crate::run::{execute, prepare};
use crate::viz::render::{
    CameraMode, Renderer, camera_for, frames, parse_size, write_gif, write_png,
};
use anyhow::Context;
use clap::{Args, ValueEnum};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Camera on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum CameraArg {
    /// Follow the ball.
    Follow,
    /// One fixed view of the whole path.
    Fixed,
}

/// Arguments of `twin render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output folder for frame_NNNN.png and run.gif.
    #[arg(long, default_value = "out/render")]
    pub out: PathBuf,
    /// Frames per second of simulated time.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Camera.
    #[arg(long, value_enum, default_value = "follow")]
    pub camera: CameraArg,
    /// Override scenario values, as in `twin run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Skip the GIF (frames only; for benchmarks).
    #[arg(long)]
    pub no_gif: bool,
}

/// Runs `twin render`.
pub fn run_render(a: &RenderArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let (w, h) = parse_size(&a.size)?;
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 1000.0) {
        return Err(InputError::field(
            Path::new("<command line>"),
            "--fps",
            format!("{} is out of range", a.fps),
            "use 1 to 1000",
        )
        .into());
    }
    let mut set = a.set.clone();
    set.push("outputs.record_every=1".into());
    let prep = prepare(&a.scenario, &set)?;
    let outcome = execute(&a.scenario, &prep, false, &mut Discard)?;
    let path: Vec<[f64; 3]> = outcome
        .trace
        .records
        .iter()
        .map(|r| r.state.position_m)
        .collect();
    let extent = path
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(2.0, f64::max)
        + 2.0;
    let renderer = Renderer::new(
        w,
        h,
        &prep.terrain,
        prep.robot.shell.radius_m,
        prep.robot.pendulum.length_m,
        extent.min(50.0),
    )?;
    let mode = match a.camera {
        CameraArg::Follow => CameraMode::Follow,
        CameraArg::Fixed => CameraMode::Fixed,
    };
    let frames = frames(&outcome.trace, a.fps);
    let t0 = Instant::now();
    let mut images = Vec::with_capacity(frames.len());
    for f in &frames {
        let ground = f.position_m[2] - prep.robot.shell.radius_m;
        images.push(renderer.render(&camera_for(mode, f.position_m, &path), f, ground)?);
    }
    let render_secs = t0.elapsed().as_secs_f64();
    for (k, img) in images.iter().enumerate() {
        write_png(&a.out.join(format!("frame_{k:04}.png")), w, h, img)?;
    }
    if !a.no_gif {
        write_gif(&a.out.join("run.gif"), w, h, &images, a.fps)?;
    }
    writeln!(
        out,
        "rendered {} frames at {w}x{h} in {render_secs:.2} s ({:.1} frames/s) on {}; wrote {}",
        frames.len(),
        frames.len() as f64 / render_secs.max(1e-9),
        renderer.adapter,
        a.out.display()
    )
    .context("writing output")?;
    Ok(())
}
