// RVS-style view synthesis on the GPU: the render-world half of `lfvr_synth` (`gpu.rs`), held
// to the core's `lightfield::synth` by a GPU test.
//
// 1. `warp_points`, then `vs_warp` / `fs_warp`, once per selected view: each pixel centre is
//    unprojected with the view's camera and its depth map and projected with the target's, in
//    the core's MPEG conventions (`Camera::unproject`, `Camera::project`), once, into a buffer;
//    the view is then a grid mesh drawn without vertex buffers, each vertex invocation
//    rebuilding its triangle (two per 2x2 quad of pixel centres; a 360-degree view also joins
//    its last column to its first) from the buffer. A triangle with an
//    invalid depth, behind a perspective target, outside an equirectangular target's range,
//    seen from behind (winding flipped) or stretched past MAX_STRETCH is dropped. Its quality
//    is RVS's `clamp(10000 - 1000 L, 1, 10000)` of its longest edge L (latitude-corrected on
//    equirectangular targets) in units of the view's pixel size in the target. On a 360-degree
//    target every triangle is drawn in three instances, shifted by 0, +W and -W, so that one
//    across the seam appears on both sides (the shifted copies of the others are off screen).
//    The depth test keeps the nearest fragment of the view.
// 2. `accumulate` (`accumulate.wgsl`), once per view: adds the view's fragments to the blend with RVS's weight
//    `(q / z)^BlendingFactor` (q scaled by 1e-4).
// 3. `resolve` (`resolve.wgsl`): the weighted means (colour, depth); uncovered pixels marked.
// 4. `inpaint` (`resolve.wgsl`): an uncovered pixel takes, of the nearest covered pixels left, right, above and
//    below (within MAX_SEARCH), those within 5 % of the farthest depth, inverse-distance
//    weighted (the core's background-side fill), and writes the output texture.

struct Cam {
    // Camera-to-world rotation (OMAF axes), columns.
    rot0: vec4<f32>,
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    // World position (metres, OMAF axes).
    pos: vec4<f32>,
    // Image size W, H.
    size: vec2<f32>,
    // 0: equirectangular, 1: perspective.
    kind: u32,
    // 1: a 360-degree equirectangular image (wraps).
    full360: u32,
    // Equirectangular: MPEG Hor_range [min, max], Ver_range [min, max] in radians.
    // Perspective: focal x, y and principal point x, y in pixels.
    p: vec4<f32>,
}

struct WarpParams {
    src: Cam,
    tgt: Cam,
    // The view's layer in the texture arrays.
    layer: u32,
    // Quads per row of the view's mesh.
    quads_x: u32,
    // The view's pixel size in target pixels (the unit of the stretch).
    unit: f32,
    max_stretch: f32,
}

@group(0) @binding(0) var<uniform> warp: WarpParams;
// The view's colours (vertex stage) and depths (`warp_points`).
@group(0) @binding(1) var colors: texture_2d_array<f32>;
@group(0) @binding(2) var depths: texture_2d_array<f32>;
// Each view pixel warped once into the target: (x, y, depth, valid > 0); written by
// `warp_points`, read by `vs_warp` (the same buffer, bound twice).
@group(0) @binding(3) var<storage, read_write> points_out: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> points: array<vec4<f32>>;

const PI: f32 = 3.14159265358979;
const ERP_MARGIN_PX: f32 = 4.0;

fn rotate(c: Cam, v: vec3<f32>) -> vec3<f32> {
    return c.rot0.xyz * v.x + c.rot1.xyz * v.y + c.rot2.xyz * v.z;
}

fn rotate_back(c: Cam, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(c.rot0.xyz, v), dot(c.rot1.xyz, v), dot(c.rot2.xyz, v));
}

// The camera-space ray through pixel coordinates `px` (`Camera::ray`).
fn ray(c: Cam, px: vec2<f32>) -> vec3<f32> {
    if c.kind == 0u {
        let phi = c.p.y - px.x / c.size.x * (c.p.y - c.p.x);
        let theta = c.p.w - px.y / c.size.y * (c.p.w - c.p.z);
        return vec3<f32>(cos(theta) * cos(phi), cos(theta) * sin(phi), sin(theta));
    }
    return vec3<f32>(1.0, -(px.x - c.p.z) / c.p.x, -(px.y - c.p.w) / c.p.y);
}

// Pixel coordinates and depth of a camera-space point (`Camera::project`); w < 0: not seen.
fn project(c: Cam, q: vec3<f32>) -> vec4<f32> {
    if c.kind == 0u {
        let r = length(q);
        if r <= 0.0 {
            return vec4<f32>(0.0, 0.0, 0.0, -1.0);
        }
        var phi = atan2(q.y, q.x);
        let theta = asin(clamp(q.z / r, -1.0, 1.0));
        let span = c.p.y - c.p.x;
        // The longitude nearest the range's centre.
        let centre = 0.5 * (c.p.x + c.p.y);
        phi = centre + (phi - centre) - 2.0 * PI * floor((phi - centre + PI) / (2.0 * PI));
        var u = (c.p.y - phi) / span * c.size.x;
        let v = (c.p.w - theta) / (c.p.w - c.p.z) * c.size.y;
        if c.full360 == 1u {
            u = u - c.size.x * floor(u / c.size.x);
        } else if u < -ERP_MARGIN_PX || u > c.size.x + ERP_MARGIN_PX {
            return vec4<f32>(u, v, r, -1.0);
        }
        return vec4<f32>(u, v, r, 1.0);
    }
    if q.x <= 0.0 {
        return vec4<f32>(0.0, 0.0, 0.0, -1.0);
    }
    return vec4<f32>(-c.p.x * q.y / q.x + c.p.z, -c.p.y * q.z / q.x + c.p.w, q.x, 1.0);
}

struct Corner {
    // Target pixel (x, y), depth, and validity (w > 0).
    t: vec4<f32>,
    color: vec3<f32>,
}

// A view pixel's point in the target: pixel (x, y), depth, and w > 0 where it is seen.
fn warp_point(x: u32, y: u32) -> vec4<f32> {
    let d = textureLoad(depths, vec2<u32>(x, y), warp.layer, 0).r;
    // NaN, infinite or non-positive depths are no geometry.
    if !(d > 0.0 && d < 1.0e30) {
        return vec4<f32>(0.0, 0.0, 0.0, -1.0);
    }
    let px = vec2<f32>(f32(x) + 0.5, f32(y) + 0.5);
    let p_cam = ray(warp.src, px) * d;
    let p_world = rotate(warp.src, p_cam) + warp.src.pos.xyz;
    let q = rotate_back(warp.tgt, p_world - warp.tgt.pos.xyz);
    return project(warp.tgt, q);
}

// Step 1a: every view pixel warped once (a 360-degree view's seam column is its first).
@compute @workgroup_size(8, 8, 1)
fn warp_points(@builtin(global_invocation_id) id: vec3<u32>) {
    let w = u32(warp.src.size.x);
    let h = u32(warp.src.size.y);
    if id.x >= w || id.y >= h {
        return;
    }
    points_out[id.y * w + id.x] = warp_point(id.x, id.y);
}

fn warp_corner(x: u32, y: u32) -> Corner {
    let w = u32(warp.src.size.x);
    let xx = x % w;
    var out: Corner;
    out.t = points[y * w + xx];
    out.color = textureLoad(colors, vec2<u32>(xx, y), warp.layer, 0).rgb;
    return out;
}

// An edge's length in target pixels, horizontal steps times the cosine of the latitude on
// equirectangular targets (`EdgeMetric`).
fn edge(a: vec2<f32>, b: vec2<f32>) -> f32 {
    var dx = a.x - b.x;
    let dy = a.y - b.y;
    if warp.tgt.kind == 0u {
        let y = 0.5 * (a.y + b.y);
        let lat = warp.tgt.p.w - y / warp.tgt.size.y * (warp.tgt.p.w - warp.tgt.p.z);
        dx = dx * abs(cos(lat));
    }
    return sqrt(dx * dx + dy * dy);
}

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec3<f32>,
    @location(1) depth: f32,
    @location(2) @interpolate(flat) quality: f32,
}

@vertex
fn vs_warp(@builtin(vertex_index) vi: u32, @builtin(instance_index) instance: u32) -> VsOut {
    var out: VsOut;
    // Off screen: a dropped triangle's three vertices all land here and it is culled.
    out.position = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    out.color = vec3<f32>(0.0);
    out.depth = 0.0;
    out.quality = 0.0;
    let tri = vi / 3u;
    let corner = vi % 3u;
    let quad = tri / 2u;
    let qx = quad % warp.quads_x;
    let qy = quad / warp.quads_x;
    // Triangle 0: (0,0) (1,0) (0,1); triangle 1: (1,0) (1,1) (0,1).
    var o0 = vec2<u32>(0u, 0u);
    var o1 = vec2<u32>(1u, 0u);
    var o2 = vec2<u32>(0u, 1u);
    if tri % 2u == 1u {
        o0 = vec2<u32>(1u, 0u);
        o1 = vec2<u32>(1u, 1u);
        o2 = vec2<u32>(0u, 1u);
    }
    let c0 = warp_corner(qx + o0.x, qy + o0.y);
    let c1 = warp_corner(qx + o1.x, qy + o1.y);
    let c2 = warp_corner(qx + o2.x, qy + o2.y);
    if c0.t.w < 0.0 || c1.t.w < 0.0 || c2.t.w < 0.0 {
        return out;
    }
    var p0 = c0.t.xy;
    var p1 = c1.t.xy;
    var p2 = c2.t.xy;
    let tw = warp.tgt.size.x;
    if warp.tgt.full360 == 1u {
        // Unwrap around the first corner: a triangle across the seam stays whole.
        p1.x = p1.x - tw * round((p1.x - p0.x) / tw);
        p2.x = p2.x - tw * round((p2.x - p0.x) / tw);
    }
    // Seen from behind: the winding flips (y down, as the view's own triangles).
    let area2 = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
    if !(area2 > 0.0) {
        return out;
    }
    let longest = max(edge(p0, p1), max(edge(p1, p2), edge(p2, p0)));
    if longest > warp.max_stretch * warp.unit * sqrt(2.0) {
        return out;
    }
    let l = longest / warp.unit;
    let q = clamp(10000.0 - 1000.0 * l, 1.0, 10000.0);
    // The shifted copies only for a triangle across the seam (off screen otherwise).
    var shift = 0.0;
    if instance == 1u {
        if min(p0.x, min(p1.x, p2.x)) >= 0.0 {
            return out;
        }
        shift = tw;
    } else if instance == 2u {
        if max(p0.x, max(p1.x, p2.x)) <= tw {
            return out;
        }
        shift = -tw;
    }
    var p = p0;
    var c = c0;
    if corner == 1u {
        p = p1;
        c = c1;
    } else if corner == 2u {
        p = p2;
        c = c2;
    }
    let x = p.x + shift;
    out.position = vec4<f32>(
        x / tw * 2.0 - 1.0,
        1.0 - p.y / warp.tgt.size.y * 2.0,
        c.t.z / (c.t.z + 1.0),
        1.0,
    );
    out.color = c.color;
    out.depth = c.t.z;
    out.quality = q;
    return out;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) depth: f32,
}

@fragment
fn fs_warp(in: VsOut) -> FsOut {
    var out: FsOut;
    out.color = vec4<f32>(in.color, in.quality);
    out.depth = in.depth;
    return out;
}

