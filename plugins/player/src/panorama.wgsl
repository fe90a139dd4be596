// The panorama on the inside of a sphere around the viewer.
//
// The colour of a fragment is the panorama's colour in the direction from the eye to the
// fragment: the panorama is at infinity (a skybox), exact and seam-free, and each eye of a
// stereo rig gets its own correct direction. Directions follow the core's one convention
// (`lightfield::panorama`, Bevy axes, -z forward, +x right, +y up):
//   lon = atan2(x, -z) (0 ahead, positive right), lat = atan2(y, |xz|),
//   u = (lon - lon_min) / (lon_max - lon_min), v = (lat_max - lat) / (lat_max - lat_min).
// The direction is first turned into the image's own frame (`rotation`: identity for a
// light-field panorama, the target camera's rotation for a synthesized view).
// Pinhole images (planar light fields) map by their intrinsics instead:
//   u = (cx + fx x / -z) / W, v = (cy - fy y / -z) / H.
//
// Like Bevy's skybox, the sphere is drawn at infinity: the vertex stage centres it on the
// viewer and puts it on the far plane (reverse-Z depth `depth`, 0 for the panorama), so the
// app's own geometry at any distance stays in front of it and no far plane clips it.

#import bevy_pbr::{forward_io::{Vertex, VertexOutput}, mesh_functions, mesh_view_bindings::view}

struct PanoramaParams {
    // 0: equirectangular, 1: pinhole.
    kind: u32,
    // 1: the texture holds sRGB-encoded values (8-bit captures) to be decoded to linear.
    decode_srgb: u32,
    // 1: a full 360-degree panorama (wrap horizontally).
    wraps: u32,
    // Reverse-Z depth of the sphere: 0 at infinity; the right eye's sphere slightly nearer.
    depth: f32,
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

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> params: PanoramaParams;
@group(#{MATERIAL_BIND_GROUP}) @binding(1) var panorama: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(2) var panorama_sampler: sampler;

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

@vertex
fn vertex(vertex: Vertex) -> VertexOutput {
    var out: VertexOutput;
    // The sphere's rotation and scale, but centred on the viewer wherever the mesh is.
    let world_from_local = mesh_functions::get_world_from_local(vertex.instance_index);
    let offset = (world_from_local * vec4<f32>(vertex.position, 0.0)).xyz;
    let world = view.world_position + offset;
    out.world_position = vec4<f32>(world, 1.0);
    out.world_normal = -normalize(offset);
    let clip = view.clip_from_world * out.world_position;
    out.position = vec4<f32>(clip.xy, params.depth * clip.w, clip.w);
    return out;
}

@fragment
fn fragment(in: VertexOutput) -> @location(0) vec4<f32> {
    let dir = to_image_frame(normalize(in.world_position.xyz - view.world_position));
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
