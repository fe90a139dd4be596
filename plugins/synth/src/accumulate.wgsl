// RVS-style view synthesis on the GPU, step 2 (see `synth.wgsl`): one view's fragments added
// to the blend with RVS's weight `(q / z)^BlendingFactor` (q scaled by 1e-4, as the core).

struct BlendParams {
    size: vec2<u32>,
    blending_factor: f32,
    full360: u32,
    // 0: none, 1: nearest, 2: background side.
    inpaint: u32,
}


@group(0) @binding(0) var<uniform> blend: BlendParams;
@group(0) @binding(1) var view_color: texture_2d<f32>;
@group(0) @binding(2) var view_depth: texture_2d<f32>;
@group(0) @binding(3) var<storage, read_write> accum: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> zaccum: array<f32>;

@compute @workgroup_size(8, 8, 1)
fn accumulate(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= blend.size.x || id.y >= blend.size.y {
        return;
    }
    let c = textureLoad(view_color, id.xy, 0);
    if c.a <= 0.0 {
        return;
    }
    let z = textureLoad(view_depth, id.xy, 0).r;
    let w = max(pow(c.a * 1.0e-4 / z, blend.blending_factor), 1.0e-37);
    let i = id.y * blend.size.x + id.x;
    accum[i] = accum[i] + vec4<f32>(c.rgb * w, w);
    zaccum[i] = zaccum[i] + z * w;
}

