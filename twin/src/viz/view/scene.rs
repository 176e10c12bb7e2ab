//! The viewer's 3D view: the shared [`Renderer`] on the window's own wgpu device, encoded
//! into egui's command stream by a paint callback and copied into egui's render pass by a
//! one-triangle blit. Nothing is read back to the CPU and nothing is uploaded per frame but
//! the uniforms; and the scene's pixels skip egui's own fragment shader, whose
//! predictable-filtering branch (integer wrap arithmetic, run for every pixel on a software
//! rasterizer that does not skip uniform branches) costs about 40 ns a pixel on llvmpipe.

use crate::viz::render::{Camera, FrameState, Renderer};
use eframe::egui;
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor};

/// The blit: the scene's colour target (sRGB, so samples are linear) stretched over the
/// callback's viewport (bilinear, for a scene rendered below the view's resolution),
/// sRGB-encoded in the shader unless the target does it.
const BLIT: &str = r#"
override SRGB_TARGET: bool = false;
@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;
struct VOut { @builtin(position) clip: vec4<f32>, @location(0) uv: vec2<f32> };
@vertex fn vs_main(@builtin(vertex_index) i: u32) -> VOut {
  let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
  var o: VOut;
  o.clip = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
  o.uv = uv;
  return o;
}
@fragment fn fs_main(i: VOut) -> @location(0) vec4<f32> {
  let c = textureSample(scene, scene_sampler, i.uv).rgb;
  if (SRGB_TARGET) {
    return vec4<f32>(c, 1.0);
  }
  let encoded = select(1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * c, c < vec3<f32>(0.0031308));
  return vec4<f32>(encoded, 1.0);
}
"#;

/// What the callback needs across frames, kept in egui-wgpu's callback resources.
pub struct SceneResources {
    /// The shared scene renderer.
    pub renderer: Renderer,
    blit: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    bind_group: wgpu::BindGroup,
    /// The last error (a resize out of range), shown in the panel.
    pub error: Option<String>,
}

impl SceneResources {
    /// The blit pipeline for egui's `target_format`, around `renderer`.
    pub fn new(
        device: &wgpu::Device,
        target_format: wgpu::TextureFormat,
        renderer: Renderer,
    ) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scene blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT.into()),
        });
        let srgb = [(
            "SRGB_TARGET",
            if target_format.is_srgb() { 1.0 } else { 0.0 },
        )];
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("scene blit"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &srgb,
                    ..Default::default()
                },
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("scene blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let bind_group = bind(device, &layout, &sampler, &renderer);
        Self {
            renderer,
            blit,
            layout,
            sampler,
            bind_group,
            error: None,
        }
    }

    fn resize(&mut self, device: &wgpu::Device, size_px: [u32; 2]) {
        if [self.renderer.width(), self.renderer.height()] == size_px {
            return;
        }
        match self.renderer.resize(size_px[0], size_px[1]) {
            Ok(()) => {
                self.bind_group = bind(device, &self.layout, &self.sampler, &self.renderer);
                self.error = None;
            }
            Err(e) => self.error = Some(format!("{e:#}")),
        }
    }
}

fn bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    sampler: &wgpu::Sampler,
    r: &Renderer,
) -> wgpu::BindGroup {
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("scene blit"),
        layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(r.color_view()),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(sampler),
            },
        ],
    })
}

/// One frame of the 3D view, at `size_px` physical pixels.
pub struct SceneCallback {
    /// The camera.
    pub camera: Camera,
    /// What the frame shows.
    pub frame: FrameState,
    /// The ground's height under the ball, m (for the shadow).
    pub ground_z_m: f64,
    /// The view's size in physical pixels.
    pub size_px: [u32; 2],
}

impl CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        _queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(r) = resources.get_mut::<SceneResources>() {
            r.resize(device, self.size_px);
            r.renderer
                .encode(encoder, &self.camera, &self.frame, self.ground_z_m);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(r) = resources.get::<SceneResources>() {
            pass.set_pipeline(&r.blit);
            pass.set_bind_group(0, &r.bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}

/// The scene's render size for `rect` (points): its physical pixels times `scale`.
pub fn render_size_px(rect: egui::Rect, pixels_per_point: f32, scale: f64) -> [u32; 2] {
    let px = |points: f32| ((f64::from(points * pixels_per_point) * scale).round() as u32).max(1);
    [px(rect.width()), px(rect.height())]
}

/// The paint callback for `rect`, the scene rendered at `size_px`.
pub fn paint_callback(
    rect: egui::Rect,
    size_px: [u32; 2],
    camera: Camera,
    frame: FrameState,
    ground_z_m: f64,
) -> egui::PaintCallback {
    egui_wgpu::Callback::new_paint_callback(
        rect,
        SceneCallback {
            camera,
            frame,
            ground_z_m,
            size_px,
        },
    )
}
