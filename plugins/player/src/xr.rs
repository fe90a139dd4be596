//! The player in an OpenXR headset (bevy_mod_openxr), with a logged desktop fallback.
//!
//! [`xr_plugins`] swaps Bevy's renderer for bevy_mod_openxr's. Without an OpenXR runtime (no
//! loader, no runtime installed, or no headset) bevy_mod_openxr logs the error, keeps the
//! normal renderer and sets [`XrState::Unavailable`]; [`XrPlayerPlugin`] then logs the
//! fallback reason once and the desktop camera and window go on as usual. With a session, the
//! per-eye cameras get the exact-colour settings of [`crate::exact_camera`], and an [`XrHead`]
//! entity at the midpoint of the eyes, turned as they are, becomes the [`GazeHead`]: gaze
//! mapping, the refocus viewport and the 3DoF+ head pose follow the headset, and a 3DoF+ view
//! is synthesized at the centre of the head, not at one eye. Each eye samples the panorama in
//! its own direction (the sphere shader is per view); the right eye (view 1) also renders
//! [`RIGHT_EYE_LAYER`], so in stereo it sees the right eye's image
//! ([`lfvr_assets::DisplayedPanorama::right_eye`]) and the left eye the left's.
//!
//! **Gaze in a headset** ([`choose_xr_gaze`]): [`xr_plugins`] asks for
//! `XR_EXT_eye_gaze_interaction`. Runtimes offer that extension whether or not the system has
//! an eye tracker, so at session start the system property
//! `XrSystemEyeGazeInteractionPropertiesEXT::supportsEyeGazeInteraction` is read too. Only with
//! both does eye gaze drive the gaze: a pose action bound to `/user/eyes_ext/input/gaze_ext/pose`
//! (interaction profile `/interaction_profiles/ext/eye_gaze_interaction`) is located every
//! frame, and its `-z` axis, rotated into head space, becomes [`Gaze::head_direction`]
//! ([`GazeSourceKind::OpenXr`], confidence 1 while the runtime reports the rotation as tracked).
//! While tracking is lost the gaze falls back to the head's forward direction (confidence 0),
//! and says so in the log. Without eye tracking the gaze source is [`GazeSource::Head`], the
//! centre of the view, unless the app chose another source than the mouse (a fixed gaze, a HID
//! tracker): the desktop pointer means nothing in a headset.

pub mod loader;

use crate::{PlayerCamera, RIGHT_EYE_LAYER};
use bevy::app::PluginGroupBuilder;
use bevy::camera::visibility::RenderLayers;
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::prelude::*;
use bevy_mod_openxr::action_binding::{OxrSendActionBindings, OxrSuggestActionBinding};
use bevy_mod_openxr::action_set_attaching::OxrAttachActionSet;
use bevy_mod_openxr::action_set_syncing::{OxrActionSetSyncSet, OxrSyncActionSet};
use bevy_mod_openxr::exts::{OxrEnabledExtensions, OxrExtensions};
use bevy_mod_openxr::init::OxrInitPlugin;
use bevy_mod_openxr::resources::{OxrInstance, OxrSystemId};
use bevy_mod_openxr::session::OxrSession;
use bevy_mod_openxr::{add_xr_plugins, openxr_session_running};
use bevy_mod_xr::camera::XrCamera;
use bevy_mod_xr::session::{XrPreDestroySession, XrSessionCreated, XrState, session_available};
use bevy_mod_xr::spaces::XrSpaceLocationFlags;
use lfvr_gaze::{Gaze, GazeHead, GazeSettings, GazeSource, GazeSourceKind, GazeSystems};

/// The OpenXR eye-gaze interaction profile and its pose input.
pub const EYE_GAZE_PROFILE: &str = "/interaction_profiles/ext/eye_gaze_interaction";
/// The eye-gaze pose binding path.
pub const EYE_GAZE_POSE: &str = "/user/eyes_ext/input/gaze_ext/pose";

/// `plugins` (e.g. `DefaultPlugins`) with bevy_mod_openxr's session and renderer, asking the
/// runtime for `XR_EXT_eye_gaze_interaction` (enabled only if it offers it). Hand tracking is
/// not asked for: nothing in the suite uses it, and runtimes without it warned twice a session.
///
/// bevy_mod_openxr replaces Bevy's `RenderPlugin` with its own, so the renderer's
/// `synchronous_pipeline_compilation` (every pipeline compiled before the first frame, as
/// scripted `--frames` runs need) is given here again; it holds for the headset and for the
/// desktop fallback.
pub fn xr_plugins<G: PluginGroup>(
    plugins: G,
    synchronous_pipeline_compilation: bool,
) -> PluginGroupBuilder {
    let mut exts = OxrExtensions::default();
    exts.raw_mut().ext_eye_gaze_interaction = true;
    add_xr_plugins(plugins).set(OxrInitPlugin {
        exts,
        synchronous_pipeline_compilation,
        ..default()
    })
}

/// The gaze source of a headset session, and the log line that says why: eye gaze only when
/// the runtime enabled `XR_EXT_eye_gaze_interaction` (`extension`) and the system supports it
/// (`supported`: the system property, `Err` with the reason when it could not be read); else
/// head gaze. A source the app chose (anything but the mouse, the desktop default) is kept:
/// `None`.
pub fn choose_xr_gaze(
    current: &GazeSource,
    extension: bool,
    supported: Result<bool, String>,
) -> Option<(GazeSource, String)> {
    if !matches!(current, GazeSource::Mouse | GazeSource::OpenXr) {
        return None;
    }
    Some(match (extension, supported) {
        (true, Ok(true)) => (
            GazeSource::OpenXr,
            "OpenXR eye gaze drives the gaze (the system supports eye-gaze interaction)".into(),
        ),
        (false, _) => (
            GazeSource::Head,
            "the OpenXR runtime has no XR_EXT_eye_gaze_interaction: the head's forward direction is the gaze".into(),
        ),
        (true, Ok(false)) => (
            GazeSource::Head,
            "the OpenXR system has no eye tracker (supportsEyeGazeInteraction is false): the head's forward direction is the gaze".into(),
        ),
        (true, Err(e)) => (
            GazeSource::Head,
            format!("cannot read the OpenXR eye-gaze system property ({e}): the head's forward direction is the gaze"),
        ),
    })
}

/// `XrSystemEyeGazeInteractionPropertiesEXT::supportsEyeGazeInteraction` of `system` (the
/// openxr crate reads the hand-tracking property this way but not this one).
#[allow(unsafe_code)]
fn eye_gaze_supported(
    instance: &openxr::Instance,
    system: openxr::SystemId,
) -> Result<bool, String> {
    use openxr::sys;
    // SAFETY: as `openxr::Instance::supports_hand_tracking`: a `SystemProperties` whose `next`
    // chain is one `SystemEyeGazeInteractionPropertiesEXT`, both with their structure types
    // set by `out`, filled by the runtime's `xrGetSystemProperties`; read only on success.
    unsafe {
        let mut eye = sys::SystemEyeGazeInteractionPropertiesEXT::out(std::ptr::null_mut());
        // `out` sets the header only: the answer starts as "no" in case a runtime leaves it.
        std::ptr::addr_of_mut!((*eye.as_mut_ptr()).supports_eye_gaze_interaction).write(sys::FALSE);
        let mut props = sys::SystemProperties::out(eye.as_mut_ptr() as *mut _);
        let r =
            (instance.fp().get_system_properties)(instance.as_raw(), system, props.as_mut_ptr());
        if r.into_raw() < 0 {
            return Err(format!("xrGetSystemProperties: {r}"));
        }
        Ok(eye.assume_init().supports_eye_gaze_interaction.into())
    }
}

/// What the XR side of the player found.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum XrStatus {
    /// Not known yet (the first frames).
    #[default]
    Pending,
    /// No OpenXR runtime: the desktop window is used.
    DesktopFallback,
    /// An OpenXR session is available or running.
    Headset,
}

/// Hooks the player into an OpenXR session; logs the desktop fallback.
pub struct XrPlayerPlugin;

impl Plugin for XrPlayerPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<XrStatus>()
            .add_systems(PreUpdate, (report_xr_state, adopt_xr_cameras))
            .add_systems(
                PostUpdate,
                follow_eyes.after(bevy::transform::TransformSystems::Propagate),
            )
            .add_systems(Startup, create_eye_gaze_action.run_if(session_available))
            .add_systems(OxrSendActionBindings, suggest_eye_gaze_binding)
            .add_systems(XrSessionCreated, (attach_eye_gaze, spawn_eye_gaze_space))
            .add_systems(XrPreDestroySession, despawn_eye_gaze_space)
            .add_systems(
                PreUpdate,
                sync_eye_gaze
                    .before(OxrActionSetSyncSet)
                    .run_if(openxr_session_running),
            )
            .add_systems(Update, read_eye_gaze.in_set(GazeSystems::Sample));
    }
}

#[derive(Resource)]
struct EyeGazeAction {
    set: openxr::ActionSet,
    pose: openxr::Action<openxr::Posef>,
}

/// Marks the located eye-gaze space. It belongs to one session: [`despawn_eye_gaze_space`]
/// removes it before the session ends, and the next session spawns its own.
#[derive(Component)]
struct EyeGazeSpace;

/// Despawns the eye-gaze space of a session that is about to be destroyed. The OpenXR space
/// dies with its session; its entity must go too, or a re-created session (the runtime lost
/// and found the headset, the app asked to exit and start again) would leave
/// [`read_eye_gaze`] reading the stale space beside the new one.
fn despawn_eye_gaze_space(mut commands: Commands, spaces: Query<Entity, With<EyeGazeSpace>>) {
    for e in &spaces {
        debug!("removing the eye-gaze space of the ending OpenXR session");
        commands.entity(e).despawn();
    }
}

fn create_eye_gaze_action(
    mut commands: Commands,
    instance: Res<OxrInstance>,
    exts: Option<Res<OxrEnabledExtensions>>,
) {
    if !exts.is_some_and(|e| e.ext_eye_gaze_interaction) {
        info!(
            "the OpenXR runtime has no XR_EXT_eye_gaze_interaction: the gaze stays on the mouse or a HID tracker"
        );
        return;
    }
    let created = instance
        .create_action_set("lfvr_eye_gaze", "Eye gaze", 0)
        .and_then(|set| {
            let pose = set.create_action::<openxr::Posef>("eye_gaze", "Eye gaze pose", &[])?;
            Ok(EyeGazeAction { set, pose })
        });
    match created {
        Ok(action) => commands.insert_resource(action),
        Err(e) => warn!("cannot create the OpenXR eye-gaze action: {e}"),
    }
}

fn suggest_eye_gaze_binding(
    action: Option<Res<EyeGazeAction>>,
    mut bindings: MessageWriter<OxrSuggestActionBinding>,
) {
    if let Some(a) = action {
        bindings.write(OxrSuggestActionBinding {
            action: a.pose.as_raw(),
            interaction_profile: EYE_GAZE_PROFILE.into(),
            bindings: vec![EYE_GAZE_POSE.into()],
        });
    }
}

fn attach_eye_gaze(
    action: Option<Res<EyeGazeAction>>,
    mut attach: MessageWriter<OxrAttachActionSet>,
) {
    if let Some(a) = action {
        attach.write(OxrAttachActionSet(a.set.clone()));
    }
}

fn sync_eye_gaze(action: Option<Res<EyeGazeAction>>, mut sync: MessageWriter<OxrSyncActionSet>) {
    if let Some(a) = action {
        sync.write(OxrSyncActionSet(a.set.clone()));
    }
}

fn spawn_eye_gaze_space(
    mut commands: Commands,
    action: Option<Res<EyeGazeAction>>,
    session: Res<OxrSession>,
    instance: Option<Res<OxrInstance>>,
    system: Option<Res<OxrSystemId>>,
    settings: Option<ResMut<GazeSettings>>,
) {
    let supported = match (&instance, &system) {
        (Some(i), Some(s)) if action.is_some() => eye_gaze_supported(i, s.0),
        _ => Err("no OpenXR instance or system".into()),
    };
    let mut eyes = action.is_some() && supported == Ok(true);
    if eyes && let Some(a) = &action {
        match session.create_action_space(&a.pose, openxr::Path::NULL, Isometry3d::IDENTITY) {
            Ok(space) => {
                commands.spawn((space, EyeGazeSpace, Transform::default()));
            }
            Err(e) => {
                warn!("cannot create the OpenXR eye-gaze space: {e}");
                eyes = false;
            }
        }
    }
    let Some(mut s) = settings else { return };
    let supported = match (eyes, supported) {
        (true, _) => Ok(true),
        (false, Ok(true)) => Err("the eye-gaze action space could not be created".to_string()),
        (false, other) => other,
    };
    match choose_xr_gaze(&s.source, action.is_some(), supported) {
        Some((source, why)) => {
            info!("{why}");
            s.source = source;
        }
        None => info!(
            "keeping the gaze source the app chose: {:?}",
            s.source.kind()
        ),
    }
}

fn read_eye_gaze(
    mut was_tracked: Local<Option<bool>>,
    time: Res<Time>,
    settings: Option<Res<GazeSettings>>,
    spaces: Query<(&GlobalTransform, Option<&XrSpaceLocationFlags>), With<EyeGazeSpace>>,
    heads: Query<&GlobalTransform, With<GazeHead>>,
    gaze: Option<ResMut<Gaze>>,
) {
    if settings.is_none_or(|s| s.source != GazeSource::OpenXr) {
        return;
    }
    let (Some((pose, flags)), Some(mut gaze)) = (spaces.iter().next(), gaze) else {
        return;
    };
    let tracked = flags.is_none_or(|f| f.rotation_tracked);
    let head = heads
        .iter()
        .next()
        .map(|t| t.rotation())
        .unwrap_or(Quat::IDENTITY);
    if *was_tracked != Some(tracked) {
        match (*was_tracked, tracked) {
            (Some(false), true) => {
                info!("OpenXR eye tracking regained: the eyes drive the gaze again")
            }
            (_, false) => warn!(
                "OpenXR eye tracking lost: the head's forward direction is the gaze until it returns"
            ),
            _ => {}
        }
        *was_tracked = Some(tracked);
    }
    gaze.head_direction = if tracked {
        (head.inverse() * (pose.rotation() * Vec3::NEG_Z)).normalize_or(Vec3::NEG_Z)
    } else {
        Vec3::NEG_Z
    };
    gaze.fixed_normalized = None;
    gaze.timestamp = time.elapsed();
    gaze.source = if tracked {
        GazeSourceKind::OpenXr
    } else {
        GazeSourceKind::Head
    };
    gaze.confidence = if tracked { 1.0 } else { 0.0 };
}

fn report_xr_state(state: Option<Res<XrState>>, mut status: ResMut<XrStatus>) {
    if *status != XrStatus::Pending {
        return;
    }
    *status = match state.as_deref() {
        None | Some(XrState::Unavailable) => {
            warn!(
                "OpenXR is unavailable (no loader or runtime found, or no headset): \
                 falling back to the desktop window"
            );
            XrStatus::DesktopFallback
        }
        Some(_) => {
            info!("OpenXR is available: the scene goes to the headset once its session starts");
            XrStatus::Headset
        }
    };
}

/// The viewer's head in a headset, and the [`GazeHead`] there: the midpoint of the eye
/// cameras (the cyclopean eye), with their mean orientation, kept there each frame
/// after transform propagation (so it lags the eyes by as much as any `GlobalTransform` read
/// in `Update` does). One is spawned when the first eyes appear, and it outlives sessions.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct XrHead;

fn adopt_xr_cameras(
    mut commands: Commands,
    added: Query<(Entity, &XrCamera), Added<XrCamera>>,
    desktop: Query<Entity, (With<PlayerCamera>, With<GazeHead>)>,
    heads: Query<(), With<XrHead>>,
) {
    for (entity, eye) in &added {
        let mut e = commands.entity(entity);
        e.insert((Tonemapping::None, DebandDither::Disabled, Msaa::Off));
        if eye.0 == 1 {
            // The right eye also sees the right eye's sphere (a stereo view's right image).
            e.insert(RenderLayers::from_layers(&[0, RIGHT_EYE_LAYER]));
        }
    }
    if !added.is_empty() && heads.is_empty() {
        commands.spawn((XrHead, GazeHead, Transform::default(), Name::new("XR head")));
        for d in &desktop {
            commands.entity(d).remove::<GazeHead>();
        }
    }
}

type HeadItem = (&'static mut Transform, &'static mut GlobalTransform);
type HeadOnly = (With<XrHead>, Without<XrCamera>);

/// Puts the [`XrHead`] at the midpoint of the eyes with their mean orientation (the quaternions'
/// normalised sum, signs aligned to the first eye: exact for two eyes, which differ by little).
/// Without eyes (between sessions) the head stays where it was.
fn follow_eyes(eyes: Query<(&XrCamera, &GlobalTransform)>, mut heads: Query<HeadItem, HeadOnly>) {
    let Some((_, first)) = eyes.iter().min_by_key(|(eye, _)| eye.0) else {
        return;
    };
    let reference = Vec4::from(first.rotation());
    let (mut position, mut sum, mut n) = (Vec3::ZERO, Vec4::ZERO, 0.0);
    for (_, at) in &eyes {
        let (_, rotation, translation) = at.to_scale_rotation_translation();
        position += translation;
        n += 1.0;
        let q = Vec4::from(rotation);
        sum += if q.dot(reference) < 0.0 { -q } else { q };
    }
    let head =
        Transform::from_translation(position / n).with_rotation(Quat::from_vec4(sum).normalize());
    for (mut t, mut g) in &mut heads {
        *t = head;
        *g = GlobalTransform::from(head);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eye_gaze_only_with_the_extension_and_a_tracker() {
        let eyes = choose_xr_gaze(&GazeSource::Mouse, true, Ok(true)).unwrap();
        assert_eq!(eyes.0, GazeSource::OpenXr);
        // Monado offers the extension with no eye device: head gaze, and the log says why.
        let (source, why) = choose_xr_gaze(&GazeSource::Mouse, true, Ok(false)).unwrap();
        assert_eq!(source, GazeSource::Head);
        assert!(why.contains("supportsEyeGazeInteraction is false"), "{why}");
        let (source, why) = choose_xr_gaze(&GazeSource::Mouse, false, Ok(true)).unwrap();
        assert_eq!(source, GazeSource::Head);
        assert!(why.contains("no XR_EXT_eye_gaze_interaction"), "{why}");
        let (source, why) = choose_xr_gaze(
            &GazeSource::Mouse,
            true,
            Err("ERROR_RUNTIME_FAILURE".into()),
        )
        .unwrap();
        assert_eq!(source, GazeSource::Head);
        assert!(why.contains("ERROR_RUNTIME_FAILURE"), "{why}");
        // A source the app chose stays, with or without eye tracking.
        for chosen in [
            GazeSource::Fixed(Vec2::new(0.5, 0.5)),
            GazeSource::Hid,
            GazeSource::Head,
        ] {
            assert_eq!(choose_xr_gaze(&chosen, true, Ok(true)), None);
            assert_eq!(choose_xr_gaze(&chosen, false, Ok(false)), None);
        }
    }

    #[test]
    fn an_ending_session_takes_its_eye_gaze_space_along() {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, XrPlayerPlugin));
        let space = app
            .world_mut()
            .spawn((EyeGazeSpace, Transform::default()))
            .id();
        let other = app.world_mut().spawn(Transform::default()).id();
        app.world_mut().run_schedule(XrPreDestroySession);
        let world = app.world_mut();
        assert!(
            world.get_entity(space).is_err(),
            "the session's space stayed"
        );
        assert!(
            world.get_entity(other).is_ok(),
            "an unrelated entity went too"
        );
        let left = world
            .query_filtered::<(), With<EyeGazeSpace>>()
            .iter(world)
            .count();
        assert_eq!(left, 0);
    }

    #[test]
    fn the_head_is_the_midpoint_of_the_eyes_and_outlives_them() {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, TransformPlugin, XrPlayerPlugin));
        let desktop = app
            .world_mut()
            .spawn((
                PlayerCamera {
                    yaw_deg: 0.0,
                    pitch_deg: 0.0,
                },
                GazeHead,
            ))
            .id();
        let forward = Quat::from_rotation_y(0.4) * Quat::from_rotation_x(-0.1);
        // Eyes 6.4 cm apart along the head's right axis, canted 2 degrees outwards each.
        let right = forward * Vec3::X;
        let centre = Vec3::new(0.1, 1.6, -0.2);
        let cant = Quat::from_rotation_y(2f32.to_radians());
        let eye = |i: u32, side: f32, turn: Quat| {
            (
                XrCamera(i),
                Transform::from_translation(centre + side * 0.032 * right)
                    .with_rotation(forward * turn),
            )
        };
        let left = app.world_mut().spawn(eye(0, -1.0, cant)).id();
        let right_eye = app.world_mut().spawn(eye(1, 1.0, cant.inverse())).id();
        app.update();
        app.update();
        let world = app.world_mut();
        let mut heads = world.query_filtered::<(Entity, &GlobalTransform), With<GazeHead>>();
        let found: Vec<(Entity, GlobalTransform)> =
            heads.iter(world).map(|(e, g)| (e, *g)).collect();
        assert_eq!(found.len(), 1, "one GazeHead: {found:?}");
        let (head, at) = found[0];
        assert!(world.get::<XrHead>(head).is_some());
        assert!(world.get::<GazeHead>(desktop).is_none());
        assert!(world.get::<GazeHead>(left).is_none());
        assert!(at.translation().distance(centre) < 1e-5, "{at:?}");
        assert!(at.rotation().angle_between(forward) < 1e-4, "{at:?}");
        // The right eye sees the right eye's sphere, the left eye the default layer only.
        let layers = world
            .get::<RenderLayers>(right_eye)
            .expect("right-eye layers");
        assert!(layers.intersects(&RenderLayers::layer(RIGHT_EYE_LAYER)));
        assert!(layers.intersects(&RenderLayers::layer(0)));
        assert!(world.get::<RenderLayers>(left).is_none());
        // A session ends (the eyes go) and another starts: the one head stays, and follows.
        world.entity_mut(left).despawn();
        world.entity_mut(right_eye).despawn();
        app.update();
        let moved = centre + Vec3::new(0.0, 0.0, 0.5);
        let world = app.world_mut();
        world.spawn((
            XrCamera(0),
            Transform::from_translation(moved - 0.03 * Vec3::X),
        ));
        world.spawn((
            XrCamera(1),
            Transform::from_translation(moved + 0.03 * Vec3::X),
        ));
        app.update();
        app.update();
        let world = app.world_mut();
        let at: Vec<GlobalTransform> = world
            .query_filtered::<&GlobalTransform, With<GazeHead>>()
            .iter(world)
            .copied()
            .collect();
        assert_eq!(at.len(), 1);
        assert!(at[0].translation().distance(moved) < 1e-5, "{:?}", at[0]);
    }
}
