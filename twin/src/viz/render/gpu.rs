//! GPU resources of the renderer: meshes uploaded to the device, the offscreen colour and
//! depth targets and their readback, and the small geometry helpers.

use super::*;

pub(super) struct GpuMesh {
    pub(super) vertices: wgpu::Buffer,
    pub(super) indices: wgpu::Buffer,
    pub(super) count: u32,
}

/// The render targets at one size: colour (sRGB RGBA8), depth, and the readback buffer
/// (made on the first readback: the viewer never reads back).
pub(super) struct Targets {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) color: wgpu::Texture,
    pub(super) color_view: wgpu::TextureView,
    pub(super) depth: wgpu::TextureView,
    pub(super) readback: std::sync::OnceLock<wgpu::Buffer>,
    pub(super) padded_row: u32,
}

impl Targets {
    pub(super) fn new(device: &wgpu::Device, width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        let target = |label, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = target(
            "color",
            FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let color_view = color.create_view(&wgpu::TextureViewDescriptor::default());
        let depth = target(
            "depth",
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&wgpu::TextureViewDescriptor::default());
        let padded_row = (width * 4).div_ceil(256) * 256;
        Ok(Self {
            width,
            height,
            color,
            color_view,
            depth,
            readback: std::sync::OnceLock::new(),
            padded_row,
        })
    }

    pub(super) fn readback(&self, device: &wgpu::Device) -> &wgpu::Buffer {
        self.readback.get_or_init(|| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: u64::from(self.padded_row) * u64::from(self.height),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        })
    }
}

pub(super) fn upload(device: &wgpu::Device, m: &Mesh) -> GpuMesh {
    let verts: Vec<Vertex> = (0..m.positions.len())
        .map(|i| Vertex {
            pos: m.positions[i],
            normal: m.normals[i],
            color: m.colors[i],
        })
        .collect();
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    GpuMesh {
        vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytemuck::cast_slice(&verts),
            usage: wgpu::BufferUsages::VERTEX,
        }),
        indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytemuck::cast_slice(&idx),
            usage: wgpu::BufferUsages::INDEX,
        }),
        count: idx.len() as u32,
    }
}

pub(super) fn disc(radius: f64, color: [u8; 4]) -> Mesh {
    let mut m = Mesh::default();
    m.positions.push([0.0, 0.0, 0.0]);
    m.normals.push([0.0, 0.0, 1.0]);
    m.colors.push(color);
    let n = 40;
    for k in 0..=n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        m.positions
            .push([(radius * a.cos()) as f32, (radius * a.sin()) as f32, 0.0]);
        m.normals.push([0.0, 0.0, 1.0]);
        m.colors.push([color[0], color[1], color[2], 0]);
    }
    for k in 1..=n as u32 {
        m.triangles.push([0, k, k + 1]);
    }
    m
}

pub(super) fn mat(m: &Matrix4<f64>) -> [[f32; 4]; 4] {
    let mut out = [[0.0f32; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            out[c][r] = m[(r, c)] as f32;
        }
    }
    out
}

pub(super) fn pose(t: [f64; 3], q: [f64; 4]) -> Matrix4<f64> {
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
    Matrix4::new_translation(&Vector3::from(t)) * rot.to_homogeneous()
}
