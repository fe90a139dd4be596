// The panorama behind each eye's view, drawn as Bevy's skybox is: a full-screen triangle on
// the far plane (reverse-Z depth 0), after the opaque pass, where no geometry is.
//
// The colour of a pixel is the panorama's colour in the direction of that pixel's ray from
// the eye: the panorama is at infinity, exact and seam-free, and each eye of a stereo rig gets
// its own correct direction (and its own image: the camera's `EyeView`). Directions follow
// the core's one convention (`lightfield::panorama`, Bevy axes, -z forward, +x right, +y up):
//   lon = atan2(x, -z) (0 ahead, positive right), lat = atan2(y, |xz|),
//   u = (lon - lon_min) / (lon_max - lon_min), v = (lat_max - lat) / (lat_max - lat_min).
// The direction is first turned into the image's own frame (`rotation`: identity for a
// light-field panorama, the target camera's rotation for a synthesized view).
// Pinhole images (planar light fields) map by their intrinsics instead:
//   u = (cx + fx x / -z) / W, v = (cy - fy y / -z) / H.

#import bevy_render::view::View

struct PanoramaParams {
    // 0: equirectangular, 1: pinhole.
    kind: u32,
    // 1: the texture holds sRGB-encoded values (8-bit captures) to be decoded to linear.
    decode_srgb: u32,
    // 1: a full 360-degree panorama (wrap horizontally).
    wraps: u32,
    // Longitude range (radians) [min, max], latitude range [min, max].
    lon_range: vec2<f32>,
    lat_range: vec2<f32>,
    // Pinhole focal lengths and principal point in pixels, image size in pixels.
    focal: vec2<f32>,
    principal: vec2<f32>,
    size: vec2<f32>,
    // Colour outside the image.
    outside: vec4<f32>,
    // The image's frame in the world: a unit quaternion (x, y, z, w), camera to world.
    rotation: vec4<f32>,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> params: PanoramaParams;
@group(0) @binding(2) var panorama: texture_2d<f32>;
@group(0) @binding(3) var panorama_sampler: sampler;

const PI: f32 = 3.14159265358979;

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let low = c / 12.92;
    let high = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(high, low, c <= vec3<f32>(0.04045));
}

// Normalised image coordinates of a direction; negative when outside the image.
fn direction_to_uv(d: vec3<f32>) -> vec2<f32> {
    if params.kind == 0u {
        var lon = atan2(d.x, -d.z);
        let lat = atan2(d.y, length(d.xz));
        let span = params.lon_range.y - params.lon_range.x;
        if params.wraps == 1u {
            lon = params.lon_range.x + (lon - params.lon_range.x) - 2.0 * PI * floor((lon - params.lon_range.x) / (2.0 * PI));
        } else {
            // The longitude nearest the range's centre.
            let centre = params.lon_range.x + span * 0.5;
            let rel = lon - centre;
            lon = centre + rel - 2.0 * PI * floor((rel + PI) / (2.0 * PI));
        }
        let u = (lon - params.lon_range.x) / span;
        let v = (params.lat_range.y - lat) / (params.lat_range.y - params.lat_range.x);
        return vec2<f32>(u, v);
    }
    if d.z >= 0.0 {
        return vec2<f32>(-1.0);
    }
    let p = vec2<f32>(params.principal.x + params.focal.x * d.x / -d.z, params.principal.y - params.focal.y * d.y / -d.z);
    return p / params.size;
}

// A world direction in the image's frame: the inverse (conjugate) rotation.
fn to_image_frame(d: vec3<f32>) -> vec3<f32> {
    let q = -params.rotation.xyz;
    let t = 2.0 * cross(q, d);
    return d + params.rotation.w * t + cross(q, t);
}

// The world direction of the ray through a fragment (framebuffer coordinates), from the
// view's own projection: a point on the near plane in view space, turned to the world.
fn ray_direction(position: vec2<f32>) -> vec3<f32> {
    let uv = (position - view.viewport.xy) / view.viewport.zw;
    let on_near = view.view_from_clip * vec4<f32>(uv * vec2<f32>(2.0, -2.0) + vec2<f32>(-1.0, 1.0), 1.0, 1.0);
    let d = (view.world_from_view * vec4<f32>(on_near.xyz / on_near.w, 0.0)).xyz;
    return normalize(d);
}

// A triangle that covers the screen, on the far plane:
//  clip (-1, -1), (3, -1), (-1, 3).
@vertex
fn vertex(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let xy = vec2<f32>(f32(index & 1u), f32((index >> 1u) & 1u)) * 4.0 - vec2<f32>(1.0);
    return vec4<f32>(xy, 0.0, 1.0);
}

@fragment
fn fragment(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let dir = to_image_frame(ray_direction(position.xy));
    let uv = direction_to_uv(dir);
    let inside_u = params.wraps == 1u || (uv.x >= 0.0 && uv.x <= 1.0);
    if !inside_u || uv.y < 0.0 || uv.y > 1.0 {
        return params.outside;
    }
    // Level 0 explicitly: derivatives jump at the seam, and the panorama has no mips.
    let c = textureSampleLevel(panorama, panorama_sampler, uv, 0.0).rgb;
    if params.decode_srgb == 1u {
        return vec4<f32>(srgb_to_linear(c), 1.0);
    }
    return vec4<f32>(c, 1.0);
}
