//! The terrain on the GPU: the heightfield's mesh cut into chunks with levels of detail,
//! culled to the view and drawn nearest first.

use super::*;

/// The terrain, its triangles grouped by square chunks of the ground, so that the chunks
/// outside the view are not drawn (a software rasterizer pays for every triangle it is
/// given, seen or not: the 128x128 bundled field is 32 000 of them).
pub(super) struct GpuTerrain {
    pub(super) mesh: GpuMesh,
    pub(super) chunks: Vec<TerrainChunk>,
    /// The grid spacing, m, where the chunks have coarser levels.
    pub(super) cell_m: Option<f64>,
}

/// Runs of the terrain's index buffer, one per level of detail (every grid node, every
/// second, every fourth; the same run three times where the mesh is no grid), and the box
/// around their triangles, m.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TerrainChunk {
    pub(super) lods: [std::ops::Range<u32>; 3],
    pub(super) lo: [f32; 3],
    pub(super) hi: [f32; 3],
}

/// A heightfield's grid spacing, m, when its mesh is the row-major grid of its nodes.
pub(super) fn grid_cell_m(t: &Terrain) -> Option<f64> {
    match t {
        Terrain::Heightfield(g, _) => {
            Some((g.size_x_m / (g.cols - 1) as f64).max(g.size_y_m / (g.rows - 1) as f64))
        }
        Terrain::Flat(_) => None,
    }
}

/// The chunks of a `rows` x `cols` row-major grid mesh, with coarser levels drawn through
/// every second and every fourth node. Where neighbours differ in level, the finer one's
/// extra edge nodes leave slits; every level hangs a skirt (a vertical strip down to below
/// the lowest ground, from copies of its edge nodes appended to `m`) that fills them.
pub(super) fn grid_chunks(
    m: &mut Mesh,
    rows: usize,
    cols: usize,
    per_side: usize,
) -> (Vec<u32>, Vec<TerrainChunk>) {
    let (lo, hi) = bounds(m.positions.iter().copied());
    let skirt_depth_m = (hi[2] - lo[2]) + 0.01;
    let mut skirt_of: Vec<Option<u32>> = vec![None; rows * cols];
    let mut skirt = |m: &mut Mesh, node: u32| -> u32 {
        *skirt_of[node as usize].get_or_insert_with(|| {
            let i = node as usize;
            let mut p = m.positions[i];
            p[2] -= skirt_depth_m;
            let (n, c) = (m.normals[i], m.colors[i]);
            m.positions.push(p);
            m.normals.push(n);
            m.colors.push(c);
            (m.positions.len() - 1) as u32
        })
    };
    let nodes = |from: usize, to: usize, stride: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (from..to).step_by(stride).collect();
        v.push(to);
        v
    };
    let span = |n: usize, k: usize| (k * (n - 1) / per_side, (k + 1) * (n - 1) / per_side);
    let at = |r: usize, c: usize| (r * cols + c) as u32;
    let mut indices = Vec::new();
    let mut chunks = Vec::new();
    for kr in 0..per_side {
        for kc in 0..per_side {
            let ((r0, r1), (c0, c1)) = (span(rows, kr), span(cols, kc));
            if r1 <= r0 || c1 <= c0 {
                continue;
            }
            let mut lods: [std::ops::Range<u32>; 3] = [0..0, 0..0, 0..0];
            for (level, stride) in [1usize, 2, 4].into_iter().enumerate() {
                let start = indices.len() as u32;
                let (rs, cs) = (nodes(r0, r1, stride), nodes(c0, c1, stride));
                for w in rs.windows(2) {
                    for v in cs.windows(2) {
                        let (a, b, c, d) = (
                            at(w[0], v[0]),
                            at(w[0], v[1]),
                            at(w[1], v[1]),
                            at(w[1], v[0]),
                        );
                        indices.extend_from_slice(&[a, b, c, a, c, d]);
                    }
                }
                let edges: [Vec<u32>; 4] = [
                    cs.iter().map(|&c| at(r0, c)).collect(),
                    cs.iter().map(|&c| at(r1, c)).collect(),
                    rs.iter().map(|&r| at(r, c0)).collect(),
                    rs.iter().map(|&r| at(r, c1)).collect(),
                ];
                for edge in &edges {
                    for w in edge.windows(2) {
                        let (a, b) = (w[0], w[1]);
                        let (a_low, b_low) = (skirt(m, a), skirt(m, b));
                        indices.extend_from_slice(&[a, b, b_low, a, b_low, a_low]);
                    }
                }
                lods[level] = start..indices.len() as u32;
            }
            let positions = &m.positions;
            let (lo, hi) =
                bounds((r0..=r1).flat_map(|r| (c0..=c1).map(move |c| positions[r * cols + c])));
            chunks.push(TerrainChunk { lods, lo, hi });
        }
    }
    (indices, chunks)
}

/// On-screen size of the terrain's cells below which a chunk is drawn through every second
/// (then every fourth) node, px. Where the grid's cells are that small, the bumps the
/// coarser level smooths over are about a pixel high or less.
pub(super) const TERRAIN_LOD_MIN_CELL_PX: f64 = 12.0;

/// Chunks per side of the terrain's grid of chunks.
pub(super) const TERRAIN_CHUNKS_PER_SIDE: usize = 8;

/// `m`'s triangles reordered by the chunk (of a `per_side` x `per_side` grid over the
/// mesh's extent) their centroid falls in: the index list and each chunk's run and box.
pub(super) fn chunked(m: &Mesh, per_side: usize) -> (Vec<u32>, Vec<TerrainChunk>) {
    let (lo, hi) = bounds(m.positions.iter().copied());
    let cell = |v: f32, k: usize| -> usize {
        let span = (hi[k] - lo[k]).max(f32::MIN_POSITIVE);
        (((v - lo[k]) / span * per_side as f32) as usize).min(per_side - 1)
    };
    let mut by_chunk: Vec<Vec<[u32; 3]>> = vec![Vec::new(); per_side * per_side];
    for t in &m.triangles {
        let c = |k: usize| t.iter().map(|&i| m.positions[i as usize][k]).sum::<f32>() / 3.0;
        by_chunk[cell(c(1), 1) * per_side + cell(c(0), 0)].push(*t);
    }
    let mut indices = Vec::with_capacity(3 * m.triangles.len());
    let mut chunks = Vec::new();
    for tris in by_chunk.iter().filter(|t| !t.is_empty()) {
        let start = indices.len() as u32;
        indices.extend(tris.iter().flatten());
        let (lo, hi) = bounds(tris.iter().flatten().map(|&i| m.positions[i as usize]));
        let run = start..indices.len() as u32;
        chunks.push(TerrainChunk {
            lods: [run.clone(), run.clone(), run],
            lo,
            hi,
        });
    }
    (indices, chunks)
}

/// Whether the box `lo..hi` lies wholly outside one plane of the view volume of
/// `clip_from_world` (wgpu's clip space: `-w <= x, y <= w`, `0 <= z <= w`).
pub(super) fn outside_view(clip_from_world: &Matrix4<f64>, lo: [f32; 3], hi: [f32; 3]) -> bool {
    let corners: Vec<nalgebra::Vector4<f64>> = (0..8)
        .map(|k| {
            let pick =
                |bit: usize, axis: usize| f64::from(if k & bit == 0 { lo[axis] } else { hi[axis] });
            clip_from_world * nalgebra::Vector4::new(pick(1, 0), pick(2, 1), pick(4, 2), 1.0)
        })
        .collect();
    let all = |f: &dyn Fn(&nalgebra::Vector4<f64>) -> bool| corners.iter().all(f);
    all(&|c| c.x > c.w)
        || all(&|c| c.x < -c.w)
        || all(&|c| c.y > c.w)
        || all(&|c| c.y < -c.w)
        || all(&|c| c.z < 0.0)
        || all(&|c| c.z > c.w)
}

/// Distance from `p` to the box `lo..hi`, m (0 inside).
pub(super) fn box_distance_m(p: [f64; 3], lo: [f32; 3], hi: [f32; 3]) -> f64 {
    (0..3)
        .map(|k| {
            let d = (f64::from(lo[k]) - p[k])
                .max(p[k] - f64::from(hi[k]))
                .max(0.0);
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

pub(super) fn upload_terrain(device: &wgpu::Device, t: &Terrain, half_extent_m: f64) -> GpuTerrain {
    let mut m = mesh::terrain(t, half_extent_m);
    let (indices, chunks) = match t {
        Terrain::Heightfield(g, _) => grid_chunks(&mut m, g.rows, g.cols, TERRAIN_CHUNKS_PER_SIDE),
        Terrain::Flat(_) => chunked(&m, TERRAIN_CHUNKS_PER_SIDE),
    };
    let mut mesh = upload(device, &m);
    mesh.indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("terrain indices"),
        contents: bytemuck::cast_slice(&indices),
        usage: wgpu::BufferUsages::INDEX,
    });
    GpuTerrain {
        mesh,
        chunks,
        cell_m: grid_cell_m(t),
    }
}

/// The smallest box around `points`, `(lo, hi)`.
pub(super) fn bounds(points: impl IntoIterator<Item = [f32; 3]>) -> ([f32; 3], [f32; 3]) {
    points.into_iter().fold(
        ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
        |(mut lo, mut hi), p| {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
            (lo, hi)
        },
    )
}
