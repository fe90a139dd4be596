//! Where the viewer looks: gaze sources and the mapping of gaze to panorama pixels.
//!
//! [`GazePlugin`] keeps one [`Gaze`] resource up to date every frame. A source writes the gaze
//! direction in **head space** (Bevy's axes: the head looks along `-z`, `+y` up) in
//! [`GazeSystems::Sample`]; [`GazeSystems::Map`] then turns it into a world direction with the
//! head's orientation (the [`GazeHead`] entity, usually the camera) and into continuous pixel
//! coordinates on the [`ActivePanorama`] through the one display mapping
//! ([`lightfield::panorama::Display`], the core's [`lightfield::panorama`] convention, thesis
//! Eq. 3.1-3.3); without a light field, on the image on display ([`DisplayedPanorama`], a
//! synthesized 3DoF+ view), so fixed and traced gaze work in a 3DoF+ scene too.
//!
//! Sources ([`GazeSource`]):
//! - [`GazeSource::Mouse`]: the pointer in the primary window, through the head camera;
//! - [`GazeSource::Fixed`]: a fixed point in normalised panorama coordinates (scripted runs);
//! - [`GazeSource::Trace`]: a recorded trace ([`GazeTrace`], CSV) replayed one row per frame;
//! - [`GazeSource::Head`]: the head's forward direction, the centre of the view (headsets
//!   without eye tracking);
//! - [`GazeSource::OpenXr`]: OpenXR eye gaze (`lfvr_player`'s XR plugin), and
//!   [`GazeSource::Hid`]: a HID eye tracker (feature `hid`);
//! - [`GazeSource::External`]: written by another plugin of the application.
//!
//! Exactly one source writes the gaze: each writes only while [`GazeSettings::source`] selects
//! it. A device plugin that finds its device asks for its source with [`prefer_source`], which
//! takes effect at start-up whatever the order the plugins were added in.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_gaze::{Gaze, GazePlugin, GazeSource};
//!
//! fn log_gaze(gaze: Res<Gaze>) {
//!     if let Some(p) = gaze.pixel {
//!         info!("looking at panorama pixel {p}");
//!     }
//! }
//! App::new()
//!     .add_plugins((DefaultPlugins, lfvr_assets::LightFieldAssetPlugin))
//!     .add_plugins(GazePlugin { source: GazeSource::Mouse })
//!     .add_systems(Update, log_gaze.after(lfvr_gaze::GazeSystems::Map))
//!     .run();
//! ```

#![forbid(unsafe_code)]

/// The Bevy-free HID eye-tracker parser (the `lfvr_hid` crate).
pub use lfvr_hid as hid;
#[cfg(feature = "hid")]
mod hid_device;
mod trace;

#[cfg(feature = "hid")]
pub use hid_device::{HidGazePlugin, HidGazeSettings};
pub use trace::{GazeTrace, GazeTraceError, TraceSample};

use bevy::math::DVec2;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use lfvr_assets::{ActivePanorama, DisplayedPanorama, LightFieldPanorama, PanoramaMapping};
use std::time::Duration;

/// Samples the configured gaze source and maps the gaze onto the active panorama.
#[derive(Default)]
pub struct GazePlugin {
    /// The source used at start-up, unless the app inserted its own [`GazeSettings`] before
    /// adding the plugin (change it later through [`GazeSettings`]).
    pub source: GazeSource,
}

impl Plugin for GazePlugin {
    fn build(&self, app: &mut App) {
        // Settings the app inserted before adding the plugin are the app's: keep them.
        if !app.world().contains_resource::<GazeSettings>() {
            app.insert_resource(GazeSettings {
                source: self.source.clone(),
            });
        }
        app.init_resource::<Gaze>()
            .register_type::<GazeSettings>()
            .register_type::<Gaze>()
            .register_type::<GazeHead>()
            .configure_sets(
                Update,
                (GazeSystems::Sample, GazeSystems::Map, GazeSystems::Scene).chain(),
            )
            .add_systems(
                Update,
                (
                    (sample_mouse, sample_fixed, sample_trace, sample_head)
                        .in_set(GazeSystems::Sample),
                    map_gaze.in_set(GazeSystems::Map),
                ),
            );
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "GazePlugin (lfvr_gaze)",
            &[(
                "LightFieldAssetPlugin (lfvr_assets)",
                app.is_plugin_added::<lfvr_assets::LightFieldAssetPlugin>(),
            )],
        );
    }
}

/// The phases of the gaze update, in `Update`.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub enum GazeSystems {
    /// Sources write [`Gaze::head_direction`] (and their metadata).
    Sample,
    /// The gaze is turned into a world direction and a panorama pixel (and
    /// [`Gaze::scene_depth_m`] cleared).
    Map,
    /// The app's systems that find where the gaze meets the app's own geometry write
    /// [`Gaze::scene_depth_m`]; the refocus runs after them.
    Scene,
}

/// Where the gaze comes from.
#[derive(Clone, Debug, Default, PartialEq, Reflect)]
#[reflect(Clone, Debug, Default, PartialEq)]
pub enum GazeSource {
    /// The mouse pointer in the primary window, through the [`GazeHead`] camera.
    #[default]
    Mouse,
    /// A fixed point in normalised panorama coordinates (`0..=1`, left to right, top to
    /// bottom) of the light field, or without one of the image on display (a synthesized 3DoF+
    /// view); the head pose does not move it.
    Fixed(Vec2),
    /// A recorded trace, one sample per frame (looping).
    Trace(GazeTrace),
    /// The head's forward direction: the centre of the view (headsets without eye tracking,
    /// and the OpenXR fallback when eye tracking is lost).
    Head,
    /// OpenXR eye gaze (`XR_EXT_eye_gaze_interaction`), written by `lfvr_player`'s XR plugin.
    OpenXr,
    /// A HID eye tracker (usage page 0x12), written by `HidGazePlugin` (feature `hid`).
    Hid,
    /// Another plugin of the application writes the head-space direction.
    External,
}

impl GazeSource {
    /// The kind of this source.
    pub fn kind(&self) -> GazeSourceKind {
        match self {
            Self::Mouse => GazeSourceKind::Mouse,
            Self::Fixed(_) => GazeSourceKind::Fixed,
            Self::Trace(_) => GazeSourceKind::Trace,
            Self::Head => GazeSourceKind::Head,
            Self::OpenXr => GazeSourceKind::OpenXr,
            Self::Hid => GazeSourceKind::Hid,
            Self::External => GazeSourceKind::External,
        }
    }
}

/// The kind of source a [`Gaze`] came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Reflect)]
#[reflect(Clone, Debug, Default, PartialEq)]
pub enum GazeSourceKind {
    /// No sample yet.
    #[default]
    None,
    /// The mouse pointer.
    Mouse,
    /// A fixed panorama point.
    Fixed,
    /// A recorded trace.
    Trace,
    /// The head's forward direction.
    Head,
    /// Another plugin (OpenXR, HID).
    External,
    /// OpenXR eye gaze (`XR_EXT_eye_gaze_interaction`).
    OpenXr,
    /// A HID eye tracker (usage page 0x12).
    Hid,
}

/// The active gaze source, changeable at run time (the control panel does).
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, PartialEq)]
pub struct GazeSettings {
    /// The source.
    pub source: GazeSource,
}

/// Selects `source` at start-up (in `PreStartup`, after every plugin is built, so the order in
/// which plugins were added does not matter). Device plugins call it once they have found
/// their device; the last call wins.
pub fn prefer_source(app: &mut App, source: GazeSource) {
    app.add_systems(PreStartup, move |settings: Option<ResMut<GazeSettings>>| {
        if let Some(mut s) = settings {
            s.source = source.clone();
        }
    });
}

/// Marks the entity whose transform is the viewer's head (the camera).
#[derive(Component, Clone, Copy, Debug, Default, Reflect)]
#[reflect(Component, Clone, Debug, Default)]
pub struct GazeHead;

/// The current gaze.
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct Gaze {
    /// Gaze direction in head space (unit; `-z` is straight ahead).
    pub head_direction: Vec3,
    /// Gaze direction in world space (unit).
    pub world_direction: Vec3,
    /// The head's orientation (head space to world) when the gaze was mapped.
    pub head_rotation: Quat,
    /// Continuous pixel coordinates (pixel centres at `+0.5`) on the active light-field
    /// panorama, or without one on the image on display (a synthesized 3DoF+ view); `None`
    /// when there is neither or the gaze misses it.
    pub pixel: Option<Vec2>,
    /// Time since start-up of the sample.
    pub timestamp: Duration,
    /// Which source produced it.
    pub source: GazeSourceKind,
    /// Confidence in `0..=1` (1 for mouse, fixed and trace; the tracker's own value otherwise;
    /// 0 when the source has no valid sample).
    pub confidence: f32,
    /// A panorama pixel that sources such as [`GazeSource::Fixed`] set directly; it wins over
    /// the direction when mapping.
    pub fixed_normalized: Option<Vec2>,
    /// The distance in metres from the head, along [`Self::world_direction`], to the app's own
    /// geometry where the gaze meets it first: the app's systems in [`GazeSystems::Scene`]
    /// write it (a ray cast against their meshes), and the gaze focus uses it instead of the
    /// panorama's depth (the app's scene is drawn in front of the panorama). `None` (each
    /// frame, until a system writes it): the gaze sees the panorama.
    pub scene_depth_m: Option<f32>,
}

impl Gaze {
    /// [`Self::scene_depth_m`] when it is a distance (finite, above 0 m), in metres.
    pub fn scene_distance_m(&self) -> Option<f64> {
        self.scene_depth_m
            .filter(|d| d.is_finite() && *d > 0.0)
            .map(f64::from)
    }
}

impl Default for Gaze {
    fn default() -> Self {
        Self {
            head_direction: Vec3::NEG_Z,
            world_direction: Vec3::NEG_Z,
            head_rotation: Quat::IDENTITY,
            pixel: None,
            timestamp: Duration::ZERO,
            source: GazeSourceKind::None,
            confidence: 0.0,
            fixed_normalized: None,
            scene_depth_m: None,
        }
    }
}

impl Gaze {
    /// The gaze pixel in normalised coordinates of a `width x height` panorama.
    pub fn normalized(&self, width: u32, height: u32) -> Option<Vec2> {
        self.pixel
            .map(|p| p / Vec2::new(width as f32, height as f32))
    }
}

fn sample_mouse(
    settings: Res<GazeSettings>,
    time: Res<Time>,
    windows: Query<&Window, With<PrimaryWindow>>,
    heads: Query<(&Camera, &GlobalTransform), With<GazeHead>>,
    mut gaze: ResMut<Gaze>,
) {
    if settings.source != GazeSource::Mouse {
        return;
    }
    let Some(cursor) = windows.iter().next().and_then(Window::cursor_position) else {
        return;
    };
    let Some((camera, head)) = heads.iter().next() else {
        return;
    };
    let Ok(ray) = camera.viewport_to_world(head, cursor) else {
        return;
    };
    let world = Vec3::from(ray.direction);
    gaze.head_direction = head.rotation().inverse() * world;
    gaze.timestamp = time.elapsed();
    gaze.source = GazeSourceKind::Mouse;
    gaze.confidence = 1.0;
    gaze.fixed_normalized = None;
}

fn sample_head(settings: Res<GazeSettings>, time: Res<Time>, mut gaze: ResMut<Gaze>) {
    if settings.source == GazeSource::Head {
        gaze.head_direction = Vec3::NEG_Z;
        gaze.fixed_normalized = None;
        gaze.timestamp = time.elapsed();
        gaze.source = GazeSourceKind::Head;
        gaze.confidence = 1.0;
    }
}

fn sample_fixed(settings: Res<GazeSettings>, time: Res<Time>, mut gaze: ResMut<Gaze>) {
    if let GazeSource::Fixed(p) = settings.source {
        gaze.fixed_normalized = Some(p);
        gaze.timestamp = time.elapsed();
        gaze.source = GazeSourceKind::Fixed;
        gaze.confidence = 1.0;
    }
}

fn sample_trace(
    settings: Res<GazeSettings>,
    time: Res<Time>,
    mut frame: Local<usize>,
    mut gaze: ResMut<Gaze>,
) {
    let GazeSource::Trace(trace) = &settings.source else {
        return;
    };
    let Some(sample) = trace.sample(*frame) else {
        return;
    };
    *frame += 1;
    match sample {
        TraceSample::Direction(d) => {
            gaze.head_direction = d.normalize_or(Vec3::NEG_Z);
            gaze.fixed_normalized = None;
        }
        TraceSample::Normalized(p) => gaze.fixed_normalized = Some(p),
    }
    gaze.timestamp = time.elapsed();
    gaze.source = GazeSourceKind::Trace;
    gaze.confidence = 1.0;
}

/// Maps the sampled gaze onto the active panorama.
fn map_gaze(
    heads: Query<&GlobalTransform, With<GazeHead>>,
    active: Option<Res<ActivePanorama>>,
    panoramas: Res<Assets<LightFieldPanorama>>,
    displayed: Option<Res<DisplayedPanorama>>,
    mut gaze: ResMut<Gaze>,
) {
    let head = heads
        .iter()
        .next()
        .map(|t| t.rotation())
        .unwrap_or(Quat::IDENTITY);
    // The light field being refocused, else what is on display (a synthesized 3DoF+ view).
    let mapping = active
        .and_then(|a| panoramas.get(&a.0))
        .map(|p| p.info.mapping())
        .or_else(|| displayed.and_then(|d| d.mapping));
    let mapped = map_to_panorama(&gaze, head, mapping.as_ref());
    gaze.head_rotation = head;
    gaze.world_direction = mapped.0;
    gaze.pixel = mapped.1;
    gaze.scene_depth_m = None;
}

/// The world direction and image pixel of a gaze for a head orientation, on an image of
/// `mapping` (a light-field panorama's, or a synthesized view's, which is turned by its
/// [`PanoramaMapping::rotation`]): the pure function of the `map_gaze` system, used by tests
/// and scripts. A fixed point ([`Gaze::fixed_normalized`]) is a point of the image; without an
/// image the gaze has a direction and no pixel.
pub fn map_to_panorama(
    gaze: &Gaze,
    head: Quat,
    mapping: Option<&PanoramaMapping>,
) -> (Vec3, Option<Vec2>) {
    let Some(mapping) = mapping else {
        return ((head * gaze.head_direction).normalize_or(Vec3::NEG_Z), None);
    };
    let (display, rotation) = (&mapping.display, mapping.rotation.as_dquat());
    if let Some(n) = gaze.fixed_normalized {
        let (w, h) = display.size();
        let p = DVec2::new(
            n.x.clamp(0.0, 1.0) as f64 * w as f64,
            n.y.clamp(0.0, 1.0) as f64 * h as f64,
        );
        let world = rotation * display.pixel_to_direction(p);
        return (world.as_vec3(), Some(p.as_vec2()));
    }
    let world = (head * gaze.head_direction).normalize_or(Vec3::NEG_Z);
    let pixel = display
        .direction_to_pixel(rotation.inverse() * world.as_dvec3())
        .map(|p| p.as_vec2());
    (world, pixel)
}

/// Commonly used types.
pub mod prelude {
    pub use crate::{Gaze, GazeHead, GazePlugin, GazeSettings, GazeSource, GazeSystems};
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::math::DVec3;
    use lfvr_assets::PanoramaInfo;
    use lightfield::{AngularGrid, Calibration, Projection};
    use std::path::PathBuf;

    fn erp(w: u32, h: u32) -> PanoramaInfo {
        PanoramaInfo {
            grid: AngularGrid::new(3, 3),
            width: w,
            height: h,
            projection: Projection::full_equirect(),
            calibration: Calibration::Uncalibrated,
            downscale: 1,
            eight_bit: true,
            source: PathBuf::new(),
            depth_source: None,
        }
    }

    #[test]
    fn forward_gaze_hits_the_panorama_centre_and_turns_with_the_head() {
        let info = erp(400, 200);
        let gaze = Gaze::default();
        let (world, p) = map_to_panorama(&gaze, Quat::IDENTITY, Some(&info.mapping()));
        assert!((world - Vec3::NEG_Z).length() < 1e-6);
        let p = p.unwrap();
        assert!((p - Vec2::new(200.0, 100.0)).length() < 1e-3, "{p}");
        // Head turned 90 degrees to the right: the gaze lands a quarter turn right of centre.
        let right = Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2);
        let (_, p) = map_to_panorama(&gaze, right, Some(&info.mapping()));
        assert!((p.unwrap() - Vec2::new(300.0, 100.0)).length() < 1e-3);
        // Looking up 45 degrees in head space.
        let up = Gaze {
            head_direction: Vec3::new(0.0, 1.0, -1.0).normalize(),
            ..Gaze::default()
        };
        let (_, p) = map_to_panorama(&up, Quat::IDENTITY, Some(&info.mapping()));
        assert!((p.unwrap() - Vec2::new(200.0, 50.0)).length() < 1e-3);
    }

    #[test]
    fn the_mapping_is_the_core_convention() {
        let info = erp(512, 256);
        let e = lightfield::panorama::Equirect::full(512, 256);
        for dir in [
            DVec3::new(0.3, -0.2, -0.9),
            DVec3::new(-0.7, 0.5, 0.4),
            DVec3::new(0.1, 0.95, 0.1),
        ] {
            let gaze = Gaze {
                head_direction: dir.as_vec3().normalize(),
                ..Gaze::default()
            };
            let (_, p) = map_to_panorama(&gaze, Quat::IDENTITY, Some(&info.mapping()));
            let q = e.direction_to_pixel(dir.normalize()).unwrap();
            assert!((p.unwrap().as_dvec2() - q).length() < 1e-2, "{dir}");
            // And the thesis's Eq. 3.1-3.3 in its frame gives the same pixel.
            let t = lightfield::panorama::thesis_gaze_to_pixel(
                lightfield::panorama::to_thesis_frame(dir),
                512.0,
                256.0,
            );
            assert!((t - q).length() < 1e-6 || (t.x - q.x).abs() > 511.0);
        }
    }

    #[test]
    fn fixed_points_win_and_gaze_without_panorama_has_no_pixel() {
        let info = erp(100, 50);
        let gaze = Gaze {
            fixed_normalized: Some(Vec2::new(0.25, 0.5)),
            ..Gaze::default()
        };
        let (world, p) = map_to_panorama(&gaze, Quat::from_rotation_y(1.0), Some(&info.mapping()));
        assert_eq!(p, Some(Vec2::new(25.0, 25.0)));
        // u = 0.25 is longitude -90 degrees: the viewer's left.
        assert!((world - Vec3::NEG_X).length() < 1e-6, "{world}");
        assert_eq!(map_to_panorama(&gaze, Quat::IDENTITY, None).1, None);
    }

    /// On a synthesized 3DoF+ view (a pinhole image turned with the target camera, no light
    /// field) a fixed point is a point of that image, and the head's gaze lands on its pixel
    /// through the image's rotation.
    #[test]
    fn the_gaze_maps_onto_a_rotated_synthesized_view() {
        use lightfield::panorama::Display;
        let display = Display::Pinhole {
            focal_px: [100.0, 100.0],
            principal_px: [100.0, 50.0],
            size: [200, 100],
        };
        // The view looks 30 degrees to the left.
        let turned = Quat::from_rotation_y(30f32.to_radians());
        let mapping = PanoramaMapping {
            display,
            rotation: turned,
            decode_srgb: true,
        };
        let centre = Gaze {
            fixed_normalized: Some(Vec2::new(0.5, 0.5)),
            ..Gaze::default()
        };
        let (world, p) = map_to_panorama(&centre, Quat::IDENTITY, Some(&mapping));
        assert_eq!(p, Some(Vec2::new(100.0, 50.0)));
        assert!((world - turned * Vec3::NEG_Z).length() < 1e-6, "{world}");
        // A head turned with the view sees its centre; straight ahead is 30 degrees to the
        // right of it, at 100 tan(30) pixels right of centre.
        let gaze = Gaze::default();
        let (_, p) = map_to_panorama(&gaze, turned, Some(&mapping));
        assert!(
            (p.unwrap() - Vec2::new(100.0, 50.0)).length() < 1e-3,
            "{p:?}"
        );
        let (_, p) = map_to_panorama(&gaze, Quat::IDENTITY, Some(&mapping));
        let right = 100.0 + 100.0 * 30f32.to_radians().tan();
        assert!(
            (p.unwrap() - Vec2::new(right, 50.0)).length() < 1e-3,
            "{p:?}"
        );
    }

    /// A device plugin that prefers its source gets it whether it is added before or after the
    /// gaze plugin, and only the selected source writes the gaze.
    #[test]
    fn a_preferred_source_wins_in_either_plugin_order() {
        struct Device;
        impl Plugin for Device {
            fn build(&self, app: &mut App) {
                prefer_source(app, GazeSource::Hid);
            }
        }
        for device_first in [true, false] {
            let mut app = App::new();
            app.add_plugins(MinimalPlugins);
            if device_first {
                app.add_plugins(Device);
            }
            app.add_plugins(GazePlugin {
                source: GazeSource::Fixed(Vec2::new(0.25, 0.5)),
            });
            if !device_first {
                app.add_plugins(Device);
            }
            app.init_resource::<Assets<LightFieldPanorama>>();
            app.update();
            let settings = app.world().resource::<GazeSettings>();
            assert_eq!(
                settings.source,
                GazeSource::Hid,
                "device first: {device_first}"
            );
            // The fixed source is not selected any more, so it wrote nothing.
            assert_eq!(app.world().resource::<Gaze>().fixed_normalized, None);
        }
    }

    /// In a 3DoF+ scene (no light field, a synthesized view on display) the fixed source aims
    /// the gaze at its point of the displayed image.
    #[test]
    fn a_fixed_gaze_aims_at_the_displayed_view_without_a_light_field() {
        let mut app = App::new();
        app.add_plugins(MinimalPlugins).add_plugins(GazePlugin {
            source: GazeSource::Fixed(Vec2::new(0.75, 0.5)),
        });
        app.init_resource::<Assets<LightFieldPanorama>>();
        let display =
            lightfield::panorama::Display::Equirect(lightfield::panorama::Equirect::full(400, 200));
        app.insert_resource(DisplayedPanorama {
            mapping: Some(PanoramaMapping {
                display,
                rotation: Quat::IDENTITY,
                decode_srgb: true,
            }),
            ..default()
        });
        app.update();
        let gaze = app.world().resource::<Gaze>().clone();
        // u = 0.75 is longitude +90 degrees: the viewer's right.
        assert_eq!(gaze.pixel, Some(Vec2::new(300.0, 100.0)));
        assert!((gaze.world_direction - Vec3::X).length() < 1e-6, "{gaze:?}");
    }

    /// Head gaze is the head's forward direction: its pixel is where the core's display puts
    /// the view's centre.
    #[test]
    fn head_gaze_is_the_centre_of_the_view() {
        let mut app = App::new();
        app.add_plugins(MinimalPlugins).add_plugins(GazePlugin {
            source: GazeSource::Head,
        });
        app.init_resource::<Assets<LightFieldPanorama>>();
        let head = lightfield::pose::Pose::new(DVec3::ZERO, [35.0, -20.0, 0.0]).head_rotation();
        app.world_mut().spawn((
            GazeHead,
            GlobalTransform::from(Transform::from_rotation(head.as_quat())),
        ));
        app.update();
        let gaze = app.world().resource::<Gaze>().clone();
        assert_eq!(gaze.source, GazeSourceKind::Head);
        let forward = head * DVec3::NEG_Z;
        assert!((gaze.world_direction.as_dvec3() - forward).length() < 1e-6);
        let info = erp(360, 180);
        let (_, p) = map_to_panorama(&gaze, head.as_quat(), Some(&info.mapping()));
        let want = info
            .display_projection()
            .direction_to_pixel(forward)
            .unwrap();
        assert!(
            (p.unwrap().as_dvec2() - want).length() < 1e-3,
            "{p:?} {want}"
        );
        // MPEG yaw 35 (left), pitch -20 (up): left of and above the centre.
        assert!(want.x < 180.0 && want.y < 90.0, "{want}");
    }
}
