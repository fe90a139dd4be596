//! The light-field player: the refocused panorama on a sphere around the viewer.
//!
//! [`PlayerPlugin`] spawns an inverted sphere whose [`PanoramaMaterial`] maps each fragment's
//! direction from the eye to image coordinates with the core's one convention
//! ([`lightfield::panorama`]; `panorama.wgsl`), showing the image in [`DisplayedPanorama`]
//! (a refocused light-field panorama from the refocus plugin, a synthesized 3DoF+ view from the
//! view-synthesis plugin) through its [`PanoramaMapping`], or on request its depth preview. The panorama is at infinity, like a skybox: every eye of a stereo rig gets the
//! exact colour of its own direction, with no seam.
//!
//! On the desktop a [`PlayerCamera`] is driven by mouse-look (drag with the right mouse button,
//! or the arrow keys; the wheel zooms), so that the free pointer can be the gaze; `W A S D`
//! move the head forward, left, back and right and `R F` up and down (3DoF+ scenes; a
//! light-field panorama is at infinity and does not change). With the
//! `xr` feature the same scene runs in an OpenXR headset (the `xr` module).
//!
//! `PanelPlugin` (feature `panel`, on by default) adds the egui control panel: cache size N,
//! tolerance eps, mode, focus control, gaze source, hit rate, refocus and frame times, the
//! focal depth, a depth-map toggle and a plot of recent refocus times. Without the feature the
//! player needs neither egui nor the refocus plugin.

// One FFI call (an OpenXR system property the openxr crate does not wrap) is the only unsafe
// code, allowed where it is, in `xr`.
#![deny(unsafe_code)]

#[cfg(feature = "panel")]
mod panel;
#[cfg(feature = "xr")]
pub mod xr;

#[cfg(feature = "panel")]
pub use panel::{PanelPlugin, PanelState};

use bevy::asset::embedded_asset;
use bevy::camera::Exposure;
use bevy::camera::visibility::NoFrustumCulling;
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::mesh::MeshVertexBufferLayoutRef;
use bevy::pbr::{Material, MaterialPipeline, MaterialPipelineKey, MaterialPlugin};
use bevy::prelude::*;
use bevy::render::render_resource::{
    AsBindGroup, RenderPipelineDescriptor, ShaderType, SpecializedMeshPipelineError,
};
use bevy::shader::ShaderRef;
use lfvr_assets::{DisplayedPanorama, PanoramaMapping};
use lfvr_gaze::GazeHead;
use lightfield::panorama::Display;

/// Radius in metres of the panorama sphere's mesh. Any size shows the same: the shader uses
/// directions only and draws the sphere around the viewer at infinity, behind the app's own
/// geometry at any distance, as Bevy's skybox is drawn.
pub const SPHERE_RADIUS: f32 = 50.0;

/// The reverse-Z depth of the right eye's sphere (see [`PlayerSettings::right_eye_layer`]):
/// just in front of the panorama at infinity (0), so the right eye sees its own image; the
/// app's geometry nearer than 100 km (with Bevy's default 0.1 m near plane) stays in front.
pub const RIGHT_EYE_DEPTH: f32 = 1e-6;

/// Shows the active panorama on a sphere and drives the desktop camera.
///
/// The viewer's head is the one [`GazeHead`] entity. After `Startup` (in `PostStartup`, so
/// the app's own `Startup` systems have run), when the app has spawned none: an app's one
/// 3D camera becomes the head, else the plugin spawns its mouse-look [`PlayerCamera`]. An
/// app that wants the mouse-look on its own camera adds [`PlayerCamera`] to it (which brings
/// [`GazeHead`]).
#[derive(Default)]
pub struct PlayerPlugin {
    /// Never spawn the desktop camera, even when the app has no camera (an XR rig or the app
    /// brings its own [`GazeHead`] later).
    pub no_camera: bool,
}

impl Plugin for PlayerPlugin {
    fn build(&self, app: &mut App) {
        embedded_asset!(app, "panorama.wgsl");
        app.add_plugins(MaterialPlugin::<PanoramaMaterial>::default())
            .init_resource::<PlayerSettings>()
            .register_type::<PlayerSettings>()
            .register_type::<PlayerCamera>()
            .register_type::<PanoramaSphere>()
            .register_type::<RightEyeSphere>()
            .add_systems(
                Update,
                (
                    mouse_look.in_set(PlayerSystems::Input),
                    (spawn_sphere, warn_when_nothing_is_shown).in_set(PlayerSystems::Display),
                ),
            )
            // After every producer has written the displayed panorama this frame.
            .add_systems(PostUpdate, update_sphere.in_set(PlayerSystems::Display));
        if !self.no_camera {
            app.add_systems(PostStartup, spawn_camera.in_set(PlayerSystems::Head));
        }
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "PlayerPlugin (lfvr_player)",
            &[(
                "LightFieldAssetPlugin (lfvr_assets)",
                app.is_plugin_added::<lfvr_assets::LightFieldAssetPlugin>(),
            )],
        );
    }
}

/// The player's systems.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub enum PlayerSystems {
    /// `PostStartup`: the app's camera becomes the viewer's head, or the player spawns its
    /// own ([`PlayerPlugin`]). A system that places the head at start runs after it.
    Head,
    /// `Update`: mouse-look and the `W A S D R F` head movement of the [`PlayerCamera`].
    Input,
    /// `Update` and `PostUpdate`: the sphere spawned and pointed at [`DisplayedPanorama`].
    Display,
}

/// Player settings.
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct PlayerSettings {
    /// Show the depth map instead of the refocused panorama.
    pub show_depth: bool,
    /// Draw a ring where the gaze is (useful with fixed, traced or tracker gaze).
    pub show_gaze: bool,
    /// Mouse-look sensitivity in degrees per pixel of drag.
    pub look_deg_per_px: f32,
    /// Arrow-key turn rate in degrees per second.
    pub keys_deg_per_s: f32,
    /// Head translation speed of the `W A S D R F` keys in metres per second (0: fixed head).
    pub move_m_per_s: f32,
    /// The render layer of the right eye's sphere (default [`RIGHT_EYE_LAYER`], 7; read when
    /// the spheres are spawned): only a camera that renders it (the headset's right eye) sees
    /// the right eye's image. Choose a layer the app does not use.
    pub right_eye_layer: usize,
}

impl Default for PlayerSettings {
    fn default() -> Self {
        Self {
            show_depth: false,
            show_gaze: true,
            look_deg_per_px: 0.15,
            keys_deg_per_s: 60.0,
            move_m_per_s: 0.2,
            right_eye_layer: RIGHT_EYE_LAYER,
        }
    }
}

/// The desktop camera's orientation, in the suite's one pose convention
/// ([`lightfield::pose::Pose`], MPEG's angles): yaw positive to the left, pitch positive down.
/// The mouse and the arrow keys turn it, `W A S D R F` move it. It makes its entity the
/// viewer's head ([`GazeHead`]).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Component, Clone, Debug, Default, PartialEq)]
#[require(GazeHead)]
pub struct PlayerCamera {
    /// Yaw in degrees, positive to the left (MPEG).
    pub yaw_deg: f32,
    /// Pitch in degrees, positive down (MPEG; clamped to +-89).
    pub pitch_deg: f32,
}

impl PlayerCamera {
    /// The pose of this orientation at the origin.
    pub fn pose(&self) -> lightfield::pose::Pose {
        lightfield::pose::Pose::new(
            bevy::math::DVec3::ZERO,
            [self.yaw_deg as f64, self.pitch_deg as f64, 0.0],
        )
    }

    /// The Bevy rotation of this orientation ([`lightfield::pose::Pose::to_bevy`]).
    pub fn rotation(&self) -> Quat {
        self.pose().head_rotation().as_quat()
    }
}

/// The components of a camera that shows the panorama's stored colours unchanged: no
/// tonemapping, dithering or exposure change (pixel-exact screenshots and tests).
pub fn exact_camera() -> impl Bundle {
    (
        Camera3d::default(),
        Tonemapping::None,
        DebandDither::Disabled,
        Msaa::Off,
        Exposure::default(),
    )
}

/// Gives the app a viewer's head when it has none (see [`PlayerPlugin`]).
fn spawn_camera(
    mut commands: Commands,
    heads: Query<(), With<GazeHead>>,
    cameras: Query<(Entity, Option<&Name>), With<Camera3d>>,
) {
    if !heads.is_empty() {
        return;
    }
    match cameras.iter().collect::<Vec<_>>().as_slice() {
        [] => {}
        [(camera, name)] => {
            info!(
                "player: the app's camera {} is the viewer's head (GazeHead); the player spawns no camera",
                name.map_or_else(|| format!("{camera}"), |n| format!("{n:?}"))
            );
            commands.entity(*camera).insert(GazeHead);
            return;
        }
        many => {
            warn!(
                "player: the app has {} 3D cameras and none is the viewer's head: add GazeHead \
                 (or PlayerCamera, for mouse-look) to the one the gaze and the head pose follow",
                many.len()
            );
            return;
        }
    }
    let cam = PlayerCamera::default();
    commands.spawn((
        exact_camera(),
        Projection::Perspective(PerspectiveProjection {
            fov: 75f32.to_radians(),
            far: SPHERE_RADIUS * 4.0,
            ..default()
        }),
        Transform::from_rotation(cam.rotation()),
        cam,
    ));
}

/// How long an app may run with nothing to show before the player warns, once, that nothing
/// was opened ([`PlayerPlugin`]).
pub const NOTHING_SHOWN_WARNING: std::time::Duration = std::time::Duration::from_secs(10);

/// Warns once when, [`NOTHING_SHOWN_WARNING`] after start, nothing has been opened to show:
/// neither an [`ActivePanorama`](lfvr_assets::ActivePanorama) nor an
/// [`ActiveDataset`](lfvr_assets::ActiveDataset) was inserted.
fn warn_when_nothing_is_shown(
    time: Res<Time<Real>>,
    displayed: Res<DisplayedPanorama>,
    panorama: Option<Res<lfvr_assets::ActivePanorama>>,
    dataset: Option<Res<lfvr_assets::ActiveDataset>>,
    mut warned: Local<bool>,
) {
    if *warned || time.elapsed() < NOTHING_SHOWN_WARNING || displayed.mapping.is_some() {
        return;
    }
    *warned = true;
    if panorama.is_none() && dataset.is_none() {
        warn!(
            "player: nothing to show after {} s: insert an ActivePanorama (a light field, e.g. \
             `ActivePanorama(server.load(\"my_field.lfvr\"))`) or an ActiveDataset (a multi-view \
             dataset, e.g. `ActiveDataset(server.load(\"museum/cameras.json\"))`)",
            NOTHING_SHOWN_WARNING.as_secs()
        );
    }
}

fn mouse_look(
    settings: Res<PlayerSettings>,
    time: Res<Time>,
    buttons: Res<ButtonInput<MouseButton>>,
    keys: Res<ButtonInput<KeyCode>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    mut cameras: Query<(&mut PlayerCamera, &mut Transform, &mut Projection)>,
) {
    for (mut cam, mut transform, mut projection) in &mut cameras {
        let mut d = Vec2::ZERO;
        if buttons.pressed(MouseButton::Right) {
            d += motion.delta * settings.look_deg_per_px;
        }
        let step = settings.keys_deg_per_s * time.delta_secs();
        for (key, dir) in [
            (KeyCode::ArrowLeft, Vec2::new(-1.0, 0.0)),
            (KeyCode::ArrowRight, Vec2::new(1.0, 0.0)),
            (KeyCode::ArrowUp, Vec2::new(0.0, -1.0)),
            (KeyCode::ArrowDown, Vec2::new(0.0, 1.0)),
        ] {
            if keys.pressed(key) {
                d += dir * step;
            }
        }
        if d != Vec2::ZERO {
            // Dragging or pressing right turns right (negative MPEG yaw); down looks down.
            cam.yaw_deg = (cam.yaw_deg - d.x + 180.0).rem_euclid(360.0) - 180.0;
            cam.pitch_deg = (cam.pitch_deg + d.y).clamp(-89.0, 89.0);
            transform.rotation = cam.rotation();
        }
        // Head translation: forward and right along the view's heading (level), up along +y.
        let mut m = Vec3::ZERO;
        for (key, dir) in [
            (KeyCode::KeyW, Vec3::NEG_Z),
            (KeyCode::KeyS, Vec3::Z),
            (KeyCode::KeyA, Vec3::NEG_X),
            (KeyCode::KeyD, Vec3::X),
            (KeyCode::KeyR, Vec3::Y),
            (KeyCode::KeyF, Vec3::NEG_Y),
        ] {
            if keys.pressed(key) {
                m += dir;
            }
        }
        if m != Vec3::ZERO && settings.move_m_per_s > 0.0 {
            let heading = Quat::from_rotation_y(cam.yaw_deg.to_radians());
            transform.translation +=
                heading * m.normalize() * settings.move_m_per_s * time.delta_secs();
        }
        if scroll.delta.y != 0.0
            && let Projection::Perspective(p) = projection.as_mut()
        {
            p.fov = (p.fov - scroll.delta.y * 0.05).clamp(0.2, 2.4);
        }
    }
}

/// The uniform block of `panorama.wgsl`.
#[derive(ShaderType, Clone, Copy, Debug, PartialEq)]
pub struct PanoramaParams {
    /// 0: equirectangular, 1: pinhole.
    pub kind: u32,
    /// 1: decode sRGB-encoded texture values to linear.
    pub decode_srgb: u32,
    /// 1: full 360-degree panorama.
    pub wraps: u32,
    /// The sphere's reverse-Z depth: 0 (at infinity) for the panorama, [`RIGHT_EYE_DEPTH`]
    /// for the right eye's sphere, in front of it.
    pub depth: f32,
    /// Longitude range in radians `[min, max]`.
    pub lon_range: Vec2,
    /// Latitude range in radians `[min, max]`.
    pub lat_range: Vec2,
    /// Pinhole focal lengths in pixels.
    pub focal: Vec2,
    /// Pinhole principal point in pixels.
    pub principal: Vec2,
    /// Image size in pixels.
    pub size: Vec2,
    /// Linear colour outside the image.
    pub outside: Vec4,
    /// The image's frame in the world: a unit quaternion `(x, y, z, w)`, camera to world.
    pub rotation: Vec4,
}

impl PanoramaParams {
    /// The parameters of a displayed image's mapping.
    pub fn of(mapping: &PanoramaMapping) -> Self {
        Self {
            rotation: Vec4::from(mapping.rotation.normalize()),
            ..Self::new(mapping.display, mapping.decode_srgb)
        }
    }

    /// The parameters of a display mapping.
    pub fn new(projection: Display, decode_srgb: bool) -> Self {
        let mut p = Self {
            kind: 0,
            decode_srgb: u32::from(decode_srgb),
            wraps: 0,
            depth: 0.0,
            lon_range: Vec2::ZERO,
            lat_range: Vec2::ZERO,
            focal: Vec2::ONE,
            principal: Vec2::ZERO,
            size: Vec2::ONE,
            outside: Vec4::new(0.02, 0.02, 0.025, 1.0),
            rotation: Vec4::new(0.0, 0.0, 0.0, 1.0),
        };
        match projection {
            Display::Equirect(e) => {
                p.wraps = u32::from(e.wraps());
                p.lon_range = Vec2::new(
                    e.hor_range_deg[0].to_radians() as f32,
                    e.hor_range_deg[1].to_radians() as f32,
                );
                p.lat_range = Vec2::new(
                    e.ver_range_deg[0].to_radians() as f32,
                    e.ver_range_deg[1].to_radians() as f32,
                );
                p.size = Vec2::new(e.width as f32, e.height as f32);
            }
            Display::Pinhole {
                focal_px,
                principal_px,
                size,
            } => {
                p.kind = 1;
                p.focal = Vec2::new(focal_px[0] as f32, focal_px[1] as f32);
                p.principal = Vec2::new(principal_px[0] as f32, principal_px[1] as f32);
                p.size = Vec2::new(size[0] as f32, size[1] as f32);
            }
        }
        p
    }
}

/// The sphere's material: a panorama texture and its display mapping.
#[derive(Asset, TypePath, AsBindGroup, Clone, Debug)]
pub struct PanoramaMaterial {
    /// The mapping.
    #[uniform(0)]
    pub params: PanoramaParams,
    /// The texture shown (a refocused panorama or the depth preview).
    #[texture(1)]
    #[sampler(2)]
    pub image: Handle<Image>,
}

impl Material for PanoramaMaterial {
    fn vertex_shader() -> ShaderRef {
        "embedded://lfvr_player/panorama.wgsl".into()
    }

    fn fragment_shader() -> ShaderRef {
        "embedded://lfvr_player/panorama.wgsl".into()
    }

    // The sphere is the background at infinity: it neither hides lights from the app's scene
    // nor belongs in its depth prepass.
    fn enable_prepass() -> bool {
        false
    }

    fn enable_shadows() -> bool {
        false
    }

    fn specialize(
        _pipeline: &MaterialPipeline,
        descriptor: &mut RenderPipelineDescriptor,
        _layout: &MeshVertexBufferLayoutRef,
        _key: MaterialPipelineKey<Self>,
    ) -> Result<(), SpecializedMeshPipelineError> {
        // Seen from inside: draw both faces.
        descriptor.primitive.cull_mode = None;
        Ok(())
    }
}

/// Marks the panorama sphere (one per app; it shows whatever [`DisplayedPanorama`] holds).
#[derive(Component, Clone, Debug, Default, Reflect)]
#[reflect(Component, Clone, Debug, Default)]
pub struct PanoramaSphere;

/// The default render layer of the right eye's sphere ([`PlayerSettings::right_eye_layer`]).
/// In stereo the right eye sees its own image ([`DisplayedPanorama::right_eye`]) on a second
/// sphere on that layer only, drawn in front of the first ([`RIGHT_EYE_DEPTH`]); a camera that
/// renders it (the headset's right eye, given that layer beside layer 0 by the `xr` module's
/// `XrPlayerPlugin`) sees the right eye's view, every other camera the left's. Without a
/// right-eye image that sphere shows the same as the first.
pub const RIGHT_EYE_LAYER: usize = 7;

/// Marks the right eye's sphere (see [`RIGHT_EYE_LAYER`]).
#[derive(Component, Clone, Debug, Default, Reflect)]
#[reflect(Component, Clone, Debug, Default)]
pub struct RightEyeSphere;

/// Spawns the sphere once something is to be shown.
fn spawn_sphere(
    mut commands: Commands,
    settings: Res<PlayerSettings>,
    displayed: Res<DisplayedPanorama>,
    spheres: Query<(), With<PanoramaSphere>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<PanoramaMaterial>>,
) {
    let Some(mapping) = displayed.mapping else {
        return;
    };
    if !spheres.is_empty() {
        return;
    }
    let mut material = |depth| {
        materials.add(PanoramaMaterial {
            params: PanoramaParams {
                depth,
                ..PanoramaParams::of(&mapping)
            },
            image: displayed.image.clone(),
        })
    };
    let (left, right) = (material(0.0), material(RIGHT_EYE_DEPTH));
    let mesh = meshes.add(Sphere::new(SPHERE_RADIUS).mesh().uv(96, 48));
    // The vertex stage centres the spheres on the viewer: no bounding box holds them.
    commands.spawn((
        Mesh3d(mesh.clone()),
        MeshMaterial3d(left),
        Transform::IDENTITY,
        PanoramaSphere,
        NoFrustumCulling,
    ));
    commands.spawn((
        Mesh3d(mesh),
        MeshMaterial3d(right),
        Transform::IDENTITY,
        PanoramaSphere,
        RightEyeSphere,
        NoFrustumCulling,
        bevy::camera::visibility::RenderLayers::layer(settings.right_eye_layer),
    ));
}

/// Points the sphere's material at the texture to show and its mapping.
fn update_sphere(
    settings: Res<PlayerSettings>,
    displayed: Res<DisplayedPanorama>,
    spheres: Query<(&MeshMaterial3d<PanoramaMaterial>, Has<RightEyeSphere>), With<PanoramaSphere>>,
    mut materials: ResMut<Assets<PanoramaMaterial>>,
) {
    let Some(mapping) = displayed.mapping else {
        return;
    };
    for (material, right_eye) in &spheres {
        let depth = if right_eye { RIGHT_EYE_DEPTH } else { 0.0 };
        let colour = match (&displayed.right_eye, right_eye) {
            (Some(right), true) => right.clone(),
            _ => displayed.image.clone(),
        };
        // The depth preview (the left eye's in stereo) is shown to both eyes.
        let (image, params) = match (&displayed.depth_preview, settings.show_depth) {
            // The depth preview is an sRGB texture, decoded by the sampler already.
            (Some(d), true) => (
                d.clone(),
                PanoramaParams::of(&PanoramaMapping {
                    decode_srgb: false,
                    ..mapping
                }),
            ),
            _ => (colour, PanoramaParams::of(&mapping)),
        };
        let params = PanoramaParams { depth, ..params };
        let Some(current) = materials.get(&material.0) else {
            continue;
        };
        if (current.image != image || current.params != params)
            && let Some(mut m) = materials.get_mut(&material.0)
        {
            m.image = image;
            m.params = params;
        }
    }
}

/// Commonly used types.
pub mod prelude {
    #[cfg(feature = "panel")]
    pub use crate::PanelPlugin;
    pub use crate::{
        PanoramaMaterial, PlayerCamera, PlayerPlugin, PlayerSettings, PlayerSystems, exact_camera,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sphere shader parses and validates with naga (its Bevy imports are resolved by
    /// Bevy's preprocessor at run time; here they are replaced by stand-ins of the same shape).
    #[test]
    fn panorama_wgsl_validates() {
        let src = include_str!("panorama.wgsl")
            .replace(
                "#import bevy_pbr::{forward_io::{Vertex, VertexOutput}, mesh_functions, mesh_view_bindings::view}",
                "struct Vertex { @builtin(instance_index) instance_index: u32, @location(0) position: vec3<f32> }\n\
                 struct VertexOutput { @builtin(position) position: vec4<f32>, @location(0) world_position: vec4<f32>, @location(1) world_normal: vec3<f32> }\n\
                 struct View { clip_from_world: mat4x4<f32>, world_position: vec3<f32> }\n\
                 @group(0) @binding(0) var<uniform> view: View;\n\
                 fn get_world_from_local(i: u32) -> mat4x4<f32> { return mat4x4<f32>(); }",
            )
            .replace("mesh_functions::get_world_from_local", "get_world_from_local")
            .replace("#{MATERIAL_BIND_GROUP}", "3");
        let module = naga::front::wgsl::parse_str(&src).expect("panorama.wgsl parses");
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .expect("panorama.wgsl validates");
    }

    #[test]
    fn params_follow_the_display_projection() {
        let e = lightfield::panorama::Equirect::full(512, 256);
        let p = PanoramaParams::new(Display::Equirect(e), true);
        assert_eq!((p.kind, p.wraps, p.decode_srgb), (0, 1, 1));
        assert!((p.lon_range.y - std::f32::consts::PI).abs() < 1e-6);
        let q = PanoramaParams::new(
            Display::Pinhole {
                focal_px: [100.0, 100.0],
                principal_px: [50.0, 40.0],
                size: [100, 80],
            },
            false,
        );
        assert_eq!((q.kind, q.wraps, q.decode_srgb), (1, 0, 0));
        assert_eq!(q.size, Vec2::new(100.0, 80.0));
    }

    #[test]
    fn camera_rotation_is_the_core_head_pose() {
        let cam = PlayerCamera {
            yaw_deg: 90.0,
            pitch_deg: 0.0,
        };
        // MPEG yaw 90 degrees turns left: forward (-z) turns to -x.
        let f = cam.rotation() * Vec3::NEG_Z;
        assert!((f - Vec3::NEG_X).length() < 1e-5, "{f}");
        // Pitch 30 looks down.
        let down = PlayerCamera {
            yaw_deg: 0.0,
            pitch_deg: 30.0,
        };
        let f = down.rotation() * Vec3::NEG_Z;
        assert!((f.y + 0.5).abs() < 1e-5, "{f}");
        // And the pose converts back to the same angles.
        let p =
            lightfield::pose::Pose::from_bevy(bevy::math::DVec3::ZERO, cam.rotation().as_dquat());
        assert!(
            (p.yaw_deg - 90.0).abs() < 1e-4 && p.pitch_deg.abs() < 1e-4,
            "{p:?}"
        );
    }

    /// The viewer's head: the player's own camera when the app has none, the app's camera
    /// when it has one (no second camera), and nothing when a head exists already.
    #[test]
    fn the_app_camera_is_the_head_and_the_player_spawns_one_only_without() {
        let heads = |app: &mut App| {
            let world = app.world_mut();
            let mut q = world.query_filtered::<(Entity, Has<PlayerCamera>), With<GazeHead>>();
            q.iter(world).collect::<Vec<_>>()
        };
        let cameras = |app: &mut App| {
            let world = app.world_mut();
            world
                .query_filtered::<(), With<Camera3d>>()
                .iter(world)
                .count()
        };
        let new_app = || {
            let mut app = App::new();
            app.add_plugins(MinimalPlugins)
                .add_systems(PostStartup, spawn_camera);
            app
        };
        // No camera: the player's mouse-look camera, which is the head.
        let mut app = new_app();
        app.update();
        let h = heads(&mut app);
        assert_eq!((h.len(), h[0].1, cameras(&mut app)), (1, true, 1));
        // The app's own camera: it becomes the head, and no second camera appears.
        let mut app = new_app();
        let own = app.world_mut().spawn(Camera3d::default()).id();
        app.update();
        assert_eq!(heads(&mut app), [(own, false)]);
        assert_eq!(cameras(&mut app), 1);
        // A head exists (an XR rig, an app's head entity): nothing changes.
        let mut app = new_app();
        let head = app.world_mut().spawn((GazeHead, Transform::default())).id();
        let other = app.world_mut().spawn(Camera3d::default()).id();
        app.update();
        assert_eq!(heads(&mut app), [(head, false)]);
        assert!(app.world().get::<GazeHead>(other).is_none());
        // Two cameras and no head: no guess (a warning says what to add).
        let mut app = new_app();
        app.world_mut().spawn(Camera3d::default());
        app.world_mut().spawn(Camera3d::default());
        app.update();
        assert!(heads(&mut app).is_empty());
        assert_eq!(cameras(&mut app), 2);
    }

    /// In stereo the right eye's sphere shows `right_eye` on its own layer; the first sphere,
    /// which every other camera sees, the left eye's image; without a right-eye image both show
    /// the one image.
    #[test]
    fn the_right_eye_sphere_shows_the_right_eye_image_on_its_layer() {
        use bevy::camera::visibility::RenderLayers;
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, AssetPlugin::default()))
            .init_asset::<Mesh>()
            .init_asset::<Image>()
            .init_asset::<PanoramaMaterial>()
            .init_resource::<PlayerSettings>()
            .add_systems(Update, (spawn_sphere, update_sphere).chain());
        let (left, right) = {
            let mut images = app.world_mut().resource_mut::<Assets<Image>>();
            (images.add(Image::default()), images.add(Image::default()))
        };
        let display = Display::Equirect(lightfield::panorama::Equirect::full(64, 32));
        app.insert_resource(DisplayedPanorama {
            image: left.clone(),
            mapping: Some(PanoramaMapping {
                display,
                rotation: Quat::IDENTITY,
                decode_srgb: true,
            }),
            depth_preview: None,
            right_eye: Some(right.clone()),
        });
        app.update();
        let shown = |app: &mut App| {
            let world = app.world_mut();
            let mut q = world.query::<(
                &MeshMaterial3d<PanoramaMaterial>,
                Option<&RenderLayers>,
                Has<RightEyeSphere>,
            )>();
            let spheres: Vec<_> = q
                .iter(world)
                .map(|(m, l, r)| (m.0.clone(), l.cloned(), r))
                .collect();
            let materials = world.resource::<Assets<PanoramaMaterial>>();
            spheres
                .into_iter()
                .map(|(m, l, r)| (materials.get(&m).unwrap().image.clone(), l, r))
                .collect::<Vec<_>>()
        };
        let spheres = shown(&mut app);
        assert_eq!(spheres.len(), 2);
        for (image, layers, right_eye) in spheres {
            if right_eye {
                assert_eq!(image, right);
                assert_eq!(layers, Some(RenderLayers::layer(RIGHT_EYE_LAYER)));
            } else {
                assert_eq!(image, left);
                assert_eq!(layers, None, "the left sphere is on the default layer");
            }
        }
        app.world_mut()
            .resource_mut::<DisplayedPanorama>()
            .right_eye = None;
        app.update();
        assert!(shown(&mut app).iter().all(|(image, _, _)| *image == left));
    }
}
