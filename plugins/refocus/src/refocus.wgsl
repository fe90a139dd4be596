// Shift-sum refocusing (Ng et al. 2005; thesis Eq. 2.4), the GPU twin of the core's
// `lightfield::refocus::refocus_reference`:
//
//   out(x, y) = 1/(U V) sum_{u,v} view_{u,v}(x + U s (u/(U-1) - 1/2), y + V s (v/(V-1) - 1/2))
//
// over the views of the synthetic aperture (all of them by default; the core's
// `refocus_reference_aperture` otherwise), with bilinear interpolation done by hand from `textureLoad` (exactly the reference's weights;
// hardware filtering rounds them to 8 bits), horizontal wrap for full panoramas and clamping
// elsewhere. Each view's shift is split into an integer and a fractional part once, so the
// pixel coordinate itself never goes through a float: the result does not lose precision far
// from the origin of a wide panorama.

struct RefocusParams {
    // View size in pixels (W, H).
    size: vec2<u32>,
    // Angular grid (U, V).
    grid: vec2<u32>,
    // Refocus slope (Eq. 2.4 units).
    slope: f32,
    // 1 when the x axis wraps (full 360-degree panorama), 0 to clamp.
    wrap_x: u32,
    // Number of valid entries of `rects`.
    rect_count: u32,
    // Synthetic aperture: only views within this many angular steps of the grid's centre
    // (Chebyshev distance) are averaged, each at its full-grid shift.
    aperture: f32,
    // Rectangles to write, (x0, y0, x1, y1) with exclusive ends; the dispatch's z picks one.
    rects: array<vec4<u32>, 4>,
}

@group(0) @binding(0) var views: texture_2d_array<f32>;
@group(0) @binding(1) var output: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(2) var<uniform> params: RefocusParams;

// Eq. 2.4's shift of view index `i` on an axis of `n` views (0 for a single view).
fn view_shift(i: u32, n: u32, slope: f32) -> f32 {
    if n < 2u {
        return 0.0;
    }
    return f32(n) * slope * (f32(i) / f32(n - 1u) - 0.5);
}

fn wrap_or_clamp(i: i32, n: i32, wrap: bool) -> i32 {
    if wrap {
        return ((i % n) + n) % n;
    }
    return clamp(i, 0, n - 1);
}

@compute @workgroup_size(8, 8, 1)
fn refocus(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.z >= params.rect_count {
        return;
    }
    let rect = params.rects[id.z];
    let x = rect.x + id.x;
    let y = rect.y + id.y;
    if x >= rect.z || y >= rect.w {
        return;
    }
    let w = i32(params.size.x);
    let h = i32(params.size.y);
    let wrap = params.wrap_x != 0u;
    var acc = vec3<f32>(0.0);
    var used = 0.0;
    let cu = (f32(params.grid.x) - 1.0) * 0.5;
    let cv = (f32(params.grid.y) - 1.0) * 0.5;
    for (var v = 0u; v < params.grid.y; v++) {
        if abs(f32(v) - cv) > params.aperture + 1e-4 {
            continue;
        }
        let sv = view_shift(v, params.grid.y, params.slope);
        let iv = floor(sv);
        let fy = sv - iv;
        let y0 = i32(y) + i32(iv);
        let ya = clamp(y0, 0, h - 1);
        let yb = clamp(y0 + 1, 0, h - 1);
        for (var u = 0u; u < params.grid.x; u++) {
            if abs(f32(u) - cu) > params.aperture + 1e-4 {
                continue;
            }
            used += 1.0;
            let su = view_shift(u, params.grid.x, params.slope);
            let iu = floor(su);
            let fx = su - iu;
            let x0 = i32(x) + i32(iu);
            let xa = wrap_or_clamp(x0, w, wrap);
            let xb = wrap_or_clamp(x0 + 1, w, wrap);
            let layer = i32(v * params.grid.x + u);
            let p00 = textureLoad(views, vec2<i32>(xa, ya), layer, 0).rgb;
            let p10 = textureLoad(views, vec2<i32>(xb, ya), layer, 0).rgb;
            let p01 = textureLoad(views, vec2<i32>(xa, yb), layer, 0).rgb;
            let p11 = textureLoad(views, vec2<i32>(xb, yb), layer, 0).rgb;
            let top = mix(p00, p10, fx);
            let bottom = mix(p01, p11, fx);
            acc += mix(top, bottom, fy);
        }
    }
    textureStore(output, vec2<i32>(i32(x), i32(y)), vec4<f32>(acc / max(used, 1.0), 1.0));
}
