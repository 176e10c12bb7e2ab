//! Triangle meshes shared by the Rerun sink and the renderer: the patterned shell, the
//! pendulum bob, the terrain coloured by height.

use crate::terrain::Terrain;

/// An indexed triangle mesh with per-vertex normals and colours.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Vertex positions, m.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Vertex colours, sRGB + alpha.
    pub colors: Vec<[u8; 4]>,
    /// Triangles (counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
}

/// The shell: a UV sphere of `radius_m` painted like a beach ball (eight coloured gores plus
/// a dark equator band) so that rolling is visible.
pub fn shell(radius_m: f64, alpha: u8) -> Mesh {
    let (n_lat, n_lon) = (24usize, 48usize);
    let palette = [
        [230, 57, 70],
        [245, 245, 245],
        [29, 53, 87],
        [245, 245, 245],
    ];
    let mut m = Mesh::default();
    for i in 0..=n_lat {
        let theta = std::f64::consts::PI * i as f64 / n_lat as f64;
        for j in 0..=n_lon {
            let phi = std::f64::consts::TAU * j as f64 / n_lon as f64;
            // Poles along the shell's y axis (the axle), so the gores turn as it rolls.
            let n = [
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ];
            m.positions.push([
                (radius_m * n[0]) as f32,
                (radius_m * n[1]) as f32,
                (radius_m * n[2]) as f32,
            ]);
            m.normals.push([n[0] as f32, n[1] as f32, n[2] as f32]);
            let gore = (j * 8 / n_lon) % 4;
            let band = (i as i64 - n_lat as i64 / 2).abs() <= 1;
            let c = if band { [40, 40, 40] } else { palette[gore] };
            m.colors.push([c[0], c[1], c[2], alpha]);
        }
    }
    let row = (n_lon + 1) as u32;
    for i in 0..n_lat as u32 {
        for j in 0..n_lon as u32 {
            let (a, b) = (i * row + j, (i + 1) * row + j);
            m.triangles.push([a, a + 1, b]);
            m.triangles.push([a + 1, b + 1, b]);
        }
    }
    m
}

/// A box centred on the origin with half extents `h` (m) and one colour.
pub fn cuboid(h: [f64; 3], color: [u8; 4]) -> Mesh {
    let mut m = Mesh::default();
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    for (n, u, v) in faces {
        let base = m.positions.len() as u32;
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p: Vec<f64> = (0..3)
                .map(|k| (n[k] + su * u[k] + sv * v[k]) * h[k])
                .collect();
            m.positions.push([p[0] as f32, p[1] as f32, p[2] as f32]);
            m.normals.push([n[0] as f32, n[1] as f32, n[2] as f32]);
            m.colors.push(color);
        }
        m.triangles.push([base, base + 1, base + 2]);
        m.triangles.push([base, base + 2, base + 3]);
    }
    m
}

/// Colour of a height `t` in [0, 1]: dark green through sand to white.
pub fn height_color(t: f64) -> [u8; 4] {
    let stops = [
        (0.0, [46.0, 92.0, 60.0]),
        (0.5, [168.0, 150.0, 104.0]),
        (1.0, [235.0, 230.0, 220.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let (i, f) = if t < 0.5 {
        (0, t / 0.5)
    } else {
        (1, (t - 0.5) / 0.5)
    };
    let (a, b) = (stops[i].1, stops[i + 1].1);
    [
        (a[0] + f * (b[0] - a[0])) as u8,
        (a[1] + f * (b[1] - a[1])) as u8,
        (a[2] + f * (b[2] - a[2])) as u8,
        255,
    ]
}

/// The terrain as a mesh coloured by height (flat ground: a `half_extent_m` square with a
/// 1 m checker so motion reads against it).
pub fn terrain(t: &Terrain, half_extent_m: f64) -> Mesh {
    let mut m = Mesh::default();
    match t {
        Terrain::Flat(_) => {
            let n = (2.0 * half_extent_m).ceil() as i64;
            for i in 0..n {
                for j in 0..n {
                    let (x0, y0) = (-half_extent_m + i as f64, -half_extent_m + j as f64);
                    let shade: u8 = if (i + j) % 2 == 0 { 200 } else { 170 };
                    let base = m.positions.len() as u32;
                    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                        m.positions.push([(x0 + dx) as f32, (y0 + dy) as f32, 0.0]);
                        m.normals.push([0.0, 0.0, 1.0]);
                        m.colors.push([shade, shade, shade.saturating_add(10), 255]);
                    }
                    m.triangles.push([base, base + 1, base + 2]);
                    m.triangles.push([base, base + 2, base + 3]);
                }
            }
        }
        Terrain::Heightfield(g, _) => {
            let (lo, hi) = g
                .heights_m
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(*v), h.max(*v))
                });
            let span = (hi - lo).max(1e-9);
            let dx = g.size_x_m / (g.cols - 1) as f64;
            let dy = g.size_y_m / (g.rows - 1) as f64;
            for row in 0..g.rows {
                for col in 0..g.cols {
                    let (x, y) = g.node_xy(row, col);
                    let h = g.at(row, col);
                    let hx =
                        g.at(row, (col + 1).min(g.cols - 1)) - g.at(row, col.saturating_sub(1));
                    let hy =
                        g.at((row + 1).min(g.rows - 1), col) - g.at(row.saturating_sub(1), col);
                    let n = [-hx / (2.0 * dx), -hy / (2.0 * dy), 1.0];
                    let len = (n[0] * n[0] + n[1] * n[1] + 1.0).sqrt();
                    m.positions.push([x as f32, y as f32, h as f32]);
                    m.normals
                        .push([(n[0] / len) as f32, (n[1] / len) as f32, (1.0 / len) as f32]);
                    m.colors.push(height_color((h - lo) / span));
                }
            }
            let c = g.cols as u32;
            for row in 0..(g.rows - 1) as u32 {
                for col in 0..(g.cols - 1) as u32 {
                    let a = row * c + col;
                    m.triangles.push([a, a + 1, a + c + 1]);
                    m.triangles.push([a, a + c + 1, a + c]);
                }
            }
        }
    }
    m
}
