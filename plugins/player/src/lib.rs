//! The light-field player: the refocused panorama around the viewer.
//!
//! [`PlayerPlugin`] draws the image in [`DisplayedPanorama`] (a refocused light-field
//! panorama from the refocus plugin, a synthesized 3DoF+ view from the view-synthesis plugin)
//! in the view of every camera that is one of the viewer's eyes ([`EyeView`]), as Bevy's
//! `Skybox` is drawn: behind the app's geometry, at infinity, each pixel the panorama's colour
//! in the direction of its ray (the core's one convention, [`lightfield::panorama`];
//! `panorama.wgsl`) through the [`PanoramaMapping`], or on request its depth preview. Every
//! eye of a stereo rig gets the exact colour of its own direction, with no seam, and in stereo
//! its own eye's image ([`DisplayedPanorama::image_for`]).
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
mod view;
#[cfg(feature = "xr")]
pub mod xr;

#[cfg(feature = "panel")]
pub use panel::{PanelPlugin, PanelState};

use bevy::camera::Exposure;
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy::render::render_resource::ShaderType;
use lfvr_assets::{DisplayedPanorama, EyeView, PanoramaMapping};
use lfvr_gaze::GazeHead;
use lightfield::panorama::Display;

/// Shows the displayed panorama in the view of each eye and drives the desktop camera.
///
/// The viewer's head is the one [`GazeHead`] entity. After `Startup` (in `PostStartup`, so
/// the app's own `Startup` systems have run), when the app has spawned none: an app's one
/// 3D camera becomes the head, else the plugin spawns its mouse-look [`PlayerCamera`]. An
/// app that wants the mouse-look on its own camera adds [`PlayerCamera`] to it (which brings
/// [`GazeHead`]). A head that is a camera is an eye: it gets an [`EyeView`] (the left eye,
/// which sees the mono view) when it has none, so it shows the panorama; the headset's eye
/// cameras get theirs from the `xr` module. Any other camera shows the panorama only with an
/// [`EyeView`] of its own.
#[derive(Default)]
pub struct PlayerPlugin {
    /// Never spawn the desktop camera, even when the app has no camera (an XR rig or the app
    /// brings its own [`GazeHead`] later).
    pub no_camera: bool,
}

impl Plugin for PlayerPlugin {
    fn build(&self, app: &mut App) {
        view::build(app);
        app.init_resource::<PlayerSettings>()
            .register_type::<PlayerSettings>()
            .register_type::<PlayerCamera>()
            .add_observer(head_camera_is_an_eye)
            .add_systems(
                Update,
                (
                    mouse_look.in_set(PlayerSystems::Input),
                    (warn_when_nothing_is_shown, warn_when_no_eye_shows)
                        .in_set(PlayerSystems::Display),
                ),
            );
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
    /// `Update`: the check that something is displayed. (Each eye's view is drawn in the
    /// render world from what [`DisplayedPanorama`] holds at the end of the frame.)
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
}

impl Default for PlayerSettings {
    fn default() -> Self {
        Self {
            show_depth: false,
            show_gaze: true,
            look_deg_per_px: 0.15,
            keys_deg_per_s: 60.0,
            move_m_per_s: 0.2,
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
            ..default()
        }),
        Transform::from_rotation(cam.rotation()),
        cam,
    ));
}

/// A camera that becomes the viewer's head is an eye: it gets the left eye's [`EyeView`]
/// (which sees the mono view) unless it has one.
fn head_camera_is_an_eye(
    add: On<Add, GazeHead>,
    cameras: Query<(), (With<Camera3d>, Without<EyeView>)>,
    mut commands: Commands,
) {
    if cameras.contains(add.entity) {
        commands.entity(add.entity).insert(EyeView::default());
    }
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

/// Warns once when, [`NOTHING_SHOWN_WARNING`] after start, a panorama is displayed and no 3D
/// camera is an eye ([`EyeView`]) that would show it.
fn warn_when_no_eye_shows(
    time: Res<Time<Real>>,
    displayed: Res<DisplayedPanorama>,
    eyes: Query<(), (With<Camera3d>, With<EyeView>)>,
    cameras: Query<(), With<Camera3d>>,
    mut warned: Local<bool>,
) {
    if *warned
        || time.elapsed() < NOTHING_SHOWN_WARNING
        || displayed.mapping.is_none()
        || !eyes.is_empty()
    {
        return;
    }
    *warned = true;
    warn!(
        "player: a panorama is displayed but none of the app's {} 3D cameras is an eye: add          EyeView (lfvr_assets) to the camera that should show it, or GazeHead to the viewer's          head camera",
        cameras.iter().count()
    );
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

/// Commonly used types.
pub mod prelude {
    #[cfg(feature = "panel")]
    pub use crate::PanelPlugin;
    pub use crate::{PlayerCamera, PlayerPlugin, PlayerSettings, PlayerSystems, exact_camera};
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The panorama shader parses and validates with naga (its Bevy import is resolved by
    /// Bevy's preprocessor at run time; here it is replaced by a stand-in of the same shape).
    #[test]
    fn panorama_wgsl_validates() {
        let src = include_str!("panorama.wgsl").replace(
            "#import bevy_render::view::View",
            "struct View { viewport: vec4<f32>, view_from_clip: mat4x4<f32>, world_from_view: mat4x4<f32> }",
        );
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

    /// Each eye's camera draws its own eye's image: in stereo the right eye its own view,
    /// every other eye (the left, the desktop window's mono eye) the left or mono image; without
    /// a right-eye image both see the one image, the depth preview is shown to both eyes on
    /// request, and nothing is drawn while nothing is displayed.
    #[test]
    fn each_eye_draws_its_own_image() {
        use lfvr_assets::Eye;
        let mut images = Assets::<Image>::default();
        let (left, right, depth) = (
            images.add(Image::default()),
            images.add(Image::default()),
            images.add(Image::default()),
        );
        let display = Display::Equirect(lightfield::panorama::Equirect::full(64, 32));
        let mapping = PanoramaMapping {
            display,
            rotation: Quat::IDENTITY,
            decode_srgb: true,
        };
        let mut shown = DisplayedPanorama {
            image: left.clone(),
            mapping: None,
            depth_preview: Some(depth.clone()),
            right_eye: Some(right.clone()),
        };
        let (l, r) = (EyeView::new(Eye::Left), EyeView::new(Eye::Right));
        assert_eq!(
            view::eye_view(&shown, false, &l),
            None,
            "nothing displayed yet"
        );
        shown.mapping = Some(mapping);
        let image = |show_depth, eye| view::eye_view(&shown, show_depth, eye).unwrap().image;
        assert_eq!(image(false, &l), left.id());
        assert_eq!(image(false, &r), right.id());
        assert_eq!(image(true, &r), depth.id());
        let params = view::eye_view(&shown, true, &l).unwrap().params;
        assert_eq!(
            params.decode_srgb, 0,
            "the depth preview is decoded by its sampler"
        );
        assert_eq!(
            view::eye_view(&shown, false, &r).unwrap().params,
            PanoramaParams::of(&mapping)
        );
        shown.right_eye = None;
        let image = |eye| view::eye_view(&shown, false, eye).unwrap().image;
        assert_eq!((image(&l), image(&r)), (left.id(), left.id()));
    }

    /// A camera that becomes the head is the left eye; a head that is not a camera (an XR
    /// rig's) and a camera with its own eye keep what they have.
    #[test]
    fn the_head_camera_is_an_eye() {
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_observer(head_camera_is_an_eye);
        let camera = app.world_mut().spawn((Camera3d::default(), GazeHead)).id();
        let rig = app.world_mut().spawn((GazeHead, Transform::default())).id();
        let right = lfvr_assets::EyeView::new(lfvr_assets::Eye::Right);
        let own = app.world_mut().spawn((Camera3d::default(), right)).id();
        app.world_mut().entity_mut(own).insert(GazeHead);
        app.update();
        let world = app.world();
        assert_eq!(world.get::<EyeView>(camera), Some(&EyeView::default()));
        assert_eq!(world.get::<EyeView>(rig), None);
        assert_eq!(world.get::<EyeView>(own), Some(&right));
    }
}
