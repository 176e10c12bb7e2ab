//! The scene renderer, with wgpu: headless for `twin render` (its own device, frames read
//! back as PNG frames and an animated GIF of a run), or on a device it is given (the
//! viewer's window, frames encoded into its command stream); on a real GPU or on the CPU
//! (Mesa's lavapipe through Vulkan, llvmpipe through GL).
//!
//! The scene: terrain shaded by height and light (a checker on flat ground), a blob shadow
//! under the ball for depth, the path trail, the pendulum (rod and bob) and a
//! semi-transparent patterned shell over it. The camera follows the ball or stays fixed.
//!
//! The parts: `camera` (modes and placement), `terrain` (the heightfield's mesh in chunks
//! with levels of detail, culled to the view), `gpu` (meshes on the device, the offscreen targets and their readback), `output` (PNG,
//! GIF, sizes), `shader.wgsl`.

use crate::record::Trace;
use crate::terrain::Terrain;
use crate::viz::mesh::{self, Mesh};
use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{Matrix4, Point3, UnitQuaternion, Vector3};
use wgpu::util::DeviceExt;

mod camera;
mod gpu;
mod output;
mod terrain;

pub use camera::{Camera, CameraMode, camera_for};
use gpu::*;
use output::check_size;
pub use output::{parse_size, write_gif, write_png};
use terrain::*;

/// The one shader of every mesh (WGSL).
const SHADER: &str = include_str!("shader.wgsl");

/// What one frame shows.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameState {
    /// Shell centre, m.
    pub position_m: [f64; 3],
    /// `world_from_shell` quaternion `[x, y, z, w]`.
    pub world_from_shell_xyzw: [f64; 4],
    /// `world_from_pendulum` quaternion `[x, y, z, w]`.
    pub world_from_pendulum_xyzw: [f64; 4],
    /// Path so far (the shell's centre), m.
    pub trail: Vec<[f64; 3]>,
    /// The path the run means to follow, on the ground, m (empty: none drawn).
    pub intended: Vec<[f64; 3]>,
    /// Draw the shell (tests hide it to find its pixels).
    pub show_shell: bool,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    pos: [f32; 3],
    normal: [f32; 3],
    color: [u8; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    clip_from_local: [[f32; 4]; 4],
    world_from_local: [[f32; 4]; 4],
    light: [f32; 4],
    /// x: unlit flag, w: alpha multiplier.
    tint: [f32; 4],
}

/// Uniform slots per frame (terrain, shadow, rod, bob, trail, shell).
const SLOTS: u64 = 6;
const UNIFORM_STRIDE: u64 = 256;

/// The scene renderer, shared by `twin render` (headless, its own device, frames read back)
/// and `twin view` (the window's device, frames encoded into the window's command stream).
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    targets: Targets,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    solid: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    terrain: GpuTerrain,
    shell: GpuMesh,
    bob: GpuMesh,
    rod: GpuMesh,
    shadow: GpuMesh,
    pendulum_length_m: f64,
    /// The adapter's name and backend, for reports.
    pub adapter: String,
}

const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

impl Renderer {
    /// Creates a renderer of `width` x `height` for a robot of shell radius `radius_m` on
    /// `terrain`, on its own device from any adapter wgpu finds through Vulkan or GL (CPU
    /// ones included).
    pub fn new(
        width: u32,
        height: u32,
        terrain: &Terrain,
        radius_m: f64,
        pendulum_length_m: f64,
        terrain_half_extent_m: f64,
    ) -> Result<Self> {
        check_size(width, height)?;
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions { power_preference: wgpu::PowerPreference::HighPerformance, force_fallback_adapter: false, compatible_surface: None, ..Default::default() }))
            .map_err(|e| anyhow!("no GPU or software adapter found through Vulkan or GL ({e}); install Mesa: apt-get install -y mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri"))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("sphere-twin"),
            required_limits:
                wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .context("creating the wgpu device")?;
        Self::on_device(
            device,
            queue,
            adapter_summary(&info),
            [width, height],
            terrain,
            radius_m,
            pendulum_length_m,
            terrain_half_extent_m,
        )
    }

    /// Creates a renderer on a device somebody else owns (the viewer's window), drawing
    /// into its own targets of `size` px.
    #[allow(clippy::too_many_arguments)]
    pub fn on_device(
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter: String,
        size: [u32; 2],
        terrain: &Terrain,
        radius_m: f64,
        pendulum_length_m: f64,
        terrain_half_extent_m: f64,
    ) -> Result<Self> {
        let targets = Targets::new(&device, size[0], size[1])?;
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniforms"),
            size: UNIFORM_STRIDE * SLOTS,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<Uniforms>() as u64),
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &uniforms,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<Uniforms>() as u64),
                }),
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4];
        // Opaque meshes are drawn without blending (no read of the target per fragment).
        let make = |topology: wgpu::PrimitiveTopology, depth_write: bool, blend: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: None,
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attrs,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: wgpu::TextureFormat::Depth32Float,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: FORMAT,
                        blend: blend.then_some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let solid = make(wgpu::PrimitiveTopology::TriangleList, true, false);
        let translucent = make(wgpu::PrimitiveTopology::TriangleList, false, true);
        let lines = make(wgpu::PrimitiveTopology::LineStrip, true, false);
        let rod = mesh::cuboid([0.004, 0.004, 0.5 * pendulum_length_m], [90, 90, 90, 255]);
        Ok(Self {
            terrain: upload_terrain(&device, terrain, terrain_half_extent_m),
            shell: upload(&device, &mesh::shell(radius_m, 115)),
            bob: upload(
                &device,
                &mesh::cuboid([0.03, 0.06, 0.02], [250, 180, 40, 255]),
            ),
            rod: upload(&device, &rod),
            shadow: upload(&device, &disc(radius_m * 1.1, [10, 10, 10, 150])),
            pendulum_length_m,
            device,
            queue,
            targets,
            uniforms,
            bind_group,
            solid,
            translucent,
            lines,
            adapter,
        })
    }

    /// Image width, px.
    pub fn width(&self) -> u32 {
        self.targets.width
    }

    /// Image height, px.
    pub fn height(&self) -> u32 {
        self.targets.height
    }

    /// Resizes the targets (a no-op at the same size).
    pub fn resize(&mut self, width: u32, height: u32) -> Result<()> {
        if [width, height] != [self.targets.width, self.targets.height] {
            self.targets = Targets::new(&self.device, width, height)?;
        }
        Ok(())
    }

    /// Replaces the terrain's mesh.
    pub fn set_terrain(&mut self, terrain: &Terrain, terrain_half_extent_m: f64) {
        self.terrain = upload_terrain(&self.device, terrain, terrain_half_extent_m);
    }

    /// The colour target (sRGB RGBA8) the last encoded frame is drawn into.
    pub fn color_view(&self) -> &wgpu::TextureView {
        &self.targets.color_view
    }

    /// Renders one frame and returns it as tightly packed sRGB RGBA8, row 0 at the top.
    pub fn render(&self, camera: &Camera, f: &FrameState, ground_z_m: f64) -> Result<Vec<u8>> {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        self.encode(&mut enc, camera, f, ground_z_m);
        let t = &self.targets;
        let readback = t.readback(&self.device);
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &t.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(t.padded_row),
                    rows_per_image: Some(t.height),
                },
            },
            wgpu::Extent3d {
                width: t.width,
                height: t.height,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let slice = readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| anyhow!("waiting for the GPU: {e}"))?;
        rx.recv()
            .context("readback channel")?
            .map_err(|e| anyhow!("mapping the readback buffer: {e}"))?;
        let mut out = Vec::with_capacity((t.width * t.height * 4) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| anyhow!("reading the readback buffer: {e}"))?;
            for row in 0..t.height as usize {
                let start = row * t.padded_row as usize;
                out.extend_from_slice(&data[start..start + t.width as usize * 4]);
            }
        }
        readback.unmap();
        Ok(out)
    }

    /// Encodes one frame into `enc`, drawing into [`Self::color_view`] (the uniforms go
    /// through the queue, so they land before `enc` is submitted).
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        camera: &Camera,
        f: &FrameState,
        ground_z_m: f64,
    ) {
        let t = &self.targets;
        let clip_from_world = camera.clip_from_world(f64::from(t.width) / f64::from(t.height));
        let light = [0.4f32, -0.3, 0.85, 0.0];
        let shell_pose = pose(f.position_m, f.world_from_shell_xyzw);
        let pend_pose = pose(f.position_m, f.world_from_pendulum_xyzw);
        let l = self.pendulum_length_m;
        let locals = [
            (Matrix4::identity(), false, 1.0),
            (
                Matrix4::new_translation(&Vector3::new(
                    f.position_m[0],
                    f.position_m[1],
                    ground_z_m + 0.002,
                )),
                true,
                1.0,
            ),
            (
                pend_pose * Matrix4::new_translation(&Vector3::new(0.0, 0.0, -0.5 * l)),
                false,
                1.0,
            ),
            (
                pend_pose * Matrix4::new_translation(&Vector3::new(0.0, 0.0, -l)),
                false,
                1.0,
            ),
            (
                Matrix4::new_translation(&Vector3::new(0.0, 0.0, 0.003)),
                true,
                1.0,
            ),
            (shell_pose, false, 1.0),
        ];
        let mut bytes = vec![0u8; (UNIFORM_STRIDE * SLOTS) as usize];
        for (k, (m, unlit, alpha)) in locals.iter().enumerate() {
            let u = Uniforms {
                clip_from_local: mat(&(clip_from_world * m)),
                world_from_local: mat(m),
                light,
                tint: [if *unlit { 1.0 } else { 0.0 }, 0.0, 0.0, *alpha as f32],
            };
            let off = k * UNIFORM_STRIDE as usize;
            bytes[off..off + std::mem::size_of::<Uniforms>()]
                .copy_from_slice(bytemuck::bytes_of(&u));
        }
        self.queue.write_buffer(&self.uniforms, 0, &bytes);
        let trail: Vec<Vertex> = f
            .trail
            .iter()
            .map(|p| Vertex {
                pos: [p[0] as f32, p[1] as f32, (p[2] - 0.14) as f32],
                normal: [0.0, 0.0, 1.0],
                color: [30, 90, 220, 255],
            })
            .collect();
        let trail_buf = (trail.len() >= 2).then(|| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: None,
                    contents: bytemuck::cast_slice(&trail),
                    usage: wgpu::BufferUsages::VERTEX,
                })
        });
        // The intended path in orange, at the ground.
        let intended: Vec<Vertex> = f
            .intended
            .iter()
            .map(|p| Vertex {
                pos: [p[0] as f32, p[1] as f32, p[2] as f32],
                normal: [0.0, 0.0, 1.0],
                color: [235, 140, 20, 255],
            })
            .collect();
        let intended_buf = (intended.len() >= 2).then(|| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: None,
                    contents: bytemuck::cast_slice(&intended),
                    usage: wgpu::BufferUsages::VERTEX,
                })
        });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &t.color_view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.55,
                            g: 0.7,
                            b: 0.9,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let draw = |pass: &mut wgpu::RenderPass<'_>, slot: u64, m: &GpuMesh| {
                pass.set_bind_group(0, &self.bind_group, &[(slot * UNIFORM_STRIDE) as u32]);
                pass.set_vertex_buffer(0, m.vertices.slice(..));
                pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..m.count, 0, 0..1);
            };
            pass.set_pipeline(&self.solid);
            // The terrain: the chunks in view, consecutive ones in one draw.
            pass.set_bind_group(0, &self.bind_group, &[0]);
            pass.set_vertex_buffer(0, self.terrain.mesh.vertices.slice(..));
            pass.set_index_buffer(
                self.terrain.mesh.indices.slice(..),
                wgpu::IndexFormat::Uint32,
            );
            // Pixels per metre at unit distance, for the levels of detail.
            let px_per_m_at_1m = f64::from(t.height) / (2.0 * (0.5 * camera.fov_y_rad).tan());
            // Nearest first, so that the depth test rejects what nearer ground hides
            // before it is shaded.
            let mut visible: Vec<(f64, std::ops::Range<u32>)> = Vec::new();
            for c in &self.terrain.chunks {
                if outside_view(&clip_from_world, c.lo, c.hi) {
                    continue;
                }
                let d = box_distance_m(camera.eye, c.lo, c.hi).max(1e-3);
                let level = self.terrain.cell_m.map_or(0, |cell_m| {
                    let cell_px = cell_m * px_per_m_at_1m / d;
                    // The finest level whose cells are at least the minimum on screen.
                    if cell_px >= TERRAIN_LOD_MIN_CELL_PX {
                        0
                    } else if 2.0 * cell_px >= TERRAIN_LOD_MIN_CELL_PX {
                        1
                    } else {
                        2
                    }
                });
                visible.push((d, c.lods[level].clone()));
            }
            visible.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, run) in visible {
                pass.draw_indexed(run, 0, 0..1);
            }
            draw(&mut pass, 2, &self.rod);
            draw(&mut pass, 3, &self.bob);
            if let Some(buf) = &trail_buf {
                pass.set_pipeline(&self.lines);
                pass.set_bind_group(0, &self.bind_group, &[(4 * UNIFORM_STRIDE) as u32]);
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..trail.len() as u32, 0..1);
            }
            if let Some(buf) = &intended_buf {
                pass.set_pipeline(&self.lines);
                pass.set_bind_group(0, &self.bind_group, &[(4 * UNIFORM_STRIDE) as u32]);
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..intended.len() as u32, 0..1);
            }
            pass.set_pipeline(&self.translucent);
            draw(&mut pass, 1, &self.shadow);
            if f.show_shell {
                draw(&mut pass, 5, &self.shell);
            }
        }
    }
}

/// An adapter's name, backend and kind, for reports.
pub fn adapter_summary(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// The frames of a trace at `fps`: the record nearest each frame time.
pub fn frames(trace: &Trace, fps: f64) -> Vec<FrameState> {
    let Some(last) = trace.records.last() else {
        return Vec::new();
    };
    let n = (last.state.t_secs * fps).floor() as usize + 1;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let t = k as f64 / fps;
        while j + 1 < trace.records.len() && trace.records[j + 1].state.t_secs <= t + 1e-9 {
            j += 1;
        }
        let s = &trace.records[j].state;
        out.push(FrameState {
            position_m: s.position_m,
            world_from_shell_xyzw: s.world_from_shell_xyzw,
            world_from_pendulum_xyzw: s.world_from_pendulum_xyzw,
            trail: trace.records[..=j]
                .iter()
                .step_by(5)
                .map(|r| r.state.position_m)
                .collect(),
            intended: Vec::new(),
            show_shell: true,
        });
    }
    out
}
