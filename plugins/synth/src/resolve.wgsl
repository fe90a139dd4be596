// RVS-style view synthesis on the GPU, steps 3 and 4 (see `synth.wgsl`): the weighted means
// (a negative depth marks a pixel no view covered), then the inpainting into the output
// texture (none, RVS's nearest, or the core's background side).

struct BlendParams {
    size: vec2<u32>,
    blending_factor: f32,
    full360: u32,
    // 0: none, 1: nearest, 2: background side.
    inpaint: u32,
}

@group(0) @binding(0) var<uniform> fin: BlendParams;
@group(0) @binding(1) var<storage, read> faccum: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> fzaccum: array<f32>;
// Colour and depth of each pixel; depth < 0: not covered.
@group(0) @binding(3) var<storage, read_write> resolved: array<vec4<f32>>;
@group(0) @binding(4) var output: texture_storage_2d<rgba8unorm, write>;

@compute @workgroup_size(8, 8, 1)
fn resolve(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= fin.size.x || id.y >= fin.size.y {
        return;
    }
    let i = id.y * fin.size.x + id.x;
    let a = faccum[i];
    if a.w > 0.0 {
        resolved[i] = vec4<f32>(a.rgb / a.w, fzaccum[i] / a.w);
    } else {
        resolved[i] = vec4<f32>(0.0, 0.0, 0.0, -1.0);
    }
}

const MAX_SEARCH: i32 = 256;

@compute @workgroup_size(8, 8, 1)
fn inpaint(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= fin.size.x || id.y >= fin.size.y {
        return;
    }
    let w = i32(fin.size.x);
    let h = i32(fin.size.y);
    let x = i32(id.x);
    let y = i32(id.y);
    let me = resolved[id.y * fin.size.x + id.x];
    if me.w >= 0.0 {
        textureStore(output, id.xy, vec4<f32>(me.rgb, 1.0));
        return;
    }
    if fin.inpaint == 0u {
        textureStore(output, id.xy, vec4<f32>(0.0, 0.0, 0.0, 1.0));
        return;
    }
    // The nearest covered pixel in each direction: (index, distance); distance 0: none.
    var cand: array<vec2<i32>, 4>;
    let dirs = array<vec2<i32>, 4>(vec2<i32>(-1, 0), vec2<i32>(1, 0), vec2<i32>(0, -1), vec2<i32>(0, 1));
    var far = -1.0;
    for (var k = 0; k < 4; k = k + 1) {
        cand[k] = vec2<i32>(0, 0);
        for (var s = 1; s <= MAX_SEARCH; s = s + 1) {
            var qx = x + dirs[k].x * s;
            let qy = y + dirs[k].y * s;
            if qy < 0 || qy >= h {
                break;
            }
            if fin.full360 == 1u {
                qx = ((qx % w) + w) % w;
            } else if qx < 0 || qx >= w {
                break;
            }
            let j = qy * w + qx;
            if resolved[j].w >= 0.0 {
                cand[k] = vec2<i32>(j, s);
                far = max(far, resolved[j].w);
                break;
            }
        }
    }
    if far < 0.0 {
        textureStore(output, id.xy, vec4<f32>(0.0, 0.0, 0.0, 1.0));
        return;
    }
    if fin.inpaint == 1u {
        // RVS's fill: the nearest covered pixel (the first of equals).
        var best = -1;
        for (var k = 0; k < 4; k = k + 1) {
            if cand[k].y > 0 && (best < 0 || cand[k].y < cand[best].y) {
                best = k;
            }
        }
        textureStore(output, id.xy, vec4<f32>(resolved[cand[best].x].rgb, 1.0));
        return;
    }
    var sum = vec3<f32>(0.0);
    var sw = 0.0;
    for (var k = 0; k < 4; k = k + 1) {
        if cand[k].y > 0 {
            let r = resolved[cand[k].x];
            if r.w >= 0.95 * far {
                let wgt = 1.0 / f32(cand[k].y);
                sum = sum + r.rgb * wgt;
                sw = sw + wgt;
            }
        }
    }
    textureStore(output, id.xy, vec4<f32>(sum / sw, 1.0));
}
