struct U { clip_from_local: mat4x4<f32>, world_from_local: mat4x4<f32>, light: vec4<f32>, tint: vec4<f32> };
@group(0) @binding(0) var<uniform> u: U;
struct VIn { @location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) color: vec4<f32> };
struct VOut { @builtin(position) clip: vec4<f32>, @location(0) n: vec3<f32>, @location(1) color: vec4<f32> };
@vertex fn vs_main(v: VIn) -> VOut {
  var o: VOut;
  o.clip = u.clip_from_local * vec4<f32>(v.pos, 1.0);
  o.n = (u.world_from_local * vec4<f32>(v.normal, 0.0)).xyz;
  // Linear colour per vertex, not per fragment: the meshes' colours are flat per face
  // or smooth across it, and a software rasterizer pays for every per-fragment pow.
  o.color = vec4<f32>(pow(v.color.rgb, vec3<f32>(2.2)), v.color.a);
  return o;
}
@fragment fn fs_main(i: VOut) -> @location(0) vec4<f32> {
  let base = i.color.rgb;
  var shade = 1.0;
  if (u.tint.x < 0.5) {
    let d = max(dot(normalize(i.n), normalize(u.light.xyz)), 0.0);
    shade = 0.3 + 0.7 * d;
  }
  return vec4<f32>(base * shade, i.color.a * u.tint.w);
}
