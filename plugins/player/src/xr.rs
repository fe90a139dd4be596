//! The player in an OpenXR headset (bevy_mod_openxr), with a logged desktop fallback.
//!
//! [`xr_plugins`] swaps Bevy's renderer for bevy_mod_openxr's. Without an OpenXR runtime (no
//! loader, no runtime installed, or no headset) bevy_mod_openxr logs the error, keeps the
//! normal renderer and sets [`XrState::Unavailable`]; [`XrPlayerPlugin`] then logs the
//! fallback reason once and the desktop camera and window go on as usual. With a session, the
//! per-eye cameras get the exact-colour settings of [`crate::exact_camera`], and an [`XrHead`]
//! entity at the midpoint of the eyes, turned as they are, becomes the [`GazeHead`]: gaze
//! mapping, the refocus viewport and the 3DoF+ head pose follow the headset, and a 3DoF+ view
//! is synthesized at the centre of the head, not at one eye. Each eye camera is an
//! [`EyeView`] (view 0 the left eye, view 1 the right), so each samples the panorama in its
//! own direction, and in stereo the right eye sees the right eye's image
//! ([`lfvr_assets::DisplayedPanorama::right_eye`]) and the left eye the left's. The distance
//! between the eye views is measured every frame into [`ViewerEyes`], so a stereo 3DoF+ view is
//! synthesized at the wearer's own eye distance (the runtime's), not a default one.
//!
//! **Where the wearer stands** ([`XrRecentre`]): a headset tracks the head in its own space,
//! whose origin bevy_mod_openxr's default `STAGE` reference space puts on the floor. A
//! capture's origin is its rig's centre, at eye height. So at the first tracked pose of each
//! session, and on each [`RecentreHead`] message (the `Home` key in the window), the player
//! moves bevy_mod_xr's `XrTrackingRoot` so that the wearer's head is at the rig's centre,
//! facing the capture's forward direction ([`recentring`]): the 3DoF+ viewer starts inside
//! the captured volume, whatever the standing height, and can walk back to its centre.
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

#[cfg(test)]
use crate::PlayerCamera;
use bevy::app::PluginGroupBuilder;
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
use bevy_mod_xr::session::{
    XrPreDestroySession, XrSessionCreated, XrState, XrTrackingRoot, session_available,
};
use bevy_mod_xr::spaces::XrSpaceLocationFlags;
use lfvr_assets::{Eye, EyeView, ViewerEyes};
use lfvr_gaze::{Gaze, GazeHead, GazeSettings, GazeSource, GazeSourceKind, GazeSystems};

/// The OpenXR eye-gaze interaction profile and its pose input.
pub const EYE_GAZE_PROFILE: &str = "/interaction_profiles/ext/eye_gaze_interaction";
/// The eye-gaze pose binding path.
pub const EYE_GAZE_POSE: &str = "/user/eyes_ext/input/gaze_ext/pose";

/// `plugins` (e.g. `DefaultPlugins`) with bevy_mod_openxr's session and renderer, asking the
/// runtime for `XR_EXT_eye_gaze_interaction` (enabled only if it offers it). Hand tracking is
/// neither asked for nor its plugin added: nothing in the suite uses it, and runtimes without
/// it warned twice a session.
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
    add_xr_plugins(plugins)
        .disable::<bevy_mod_openxr::features::handtracking::HandTrackingPlugin>()
        .set(OxrInitPlugin {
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
            .init_resource::<XrRecentre>()
            .register_type::<XrRecentre>()
            .add_message::<RecentreHead>()
            .add_systems(PreUpdate, (report_xr_state, adopt_xr_cameras))
            .add_systems(Update, recentre_on_key)
            .add_systems(
                PostUpdate,
                (follow_eyes, recentre_head)
                    .chain()
                    .after(bevy::transform::TransformSystems::Propagate),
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
    /// The session's system has an eye tracker and the gaze space exists: only then is the
    /// action set synced each frame.
    tracking: bool,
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
            Ok(EyeGazeAction {
                set,
                pose,
                tracking: false,
            })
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
    if let Some(a) = action
        && a.tracking
    {
        sync.write(OxrSyncActionSet(a.set.clone()));
    }
}

fn spawn_eye_gaze_space(
    mut commands: Commands,
    mut action: Option<ResMut<EyeGazeAction>>,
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
    if let Some(a) = action.as_mut() {
        a.tracking = eyes;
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

/// How the headset's tracking space is placed on the capture (see the module docs).
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct XrRecentre {
    /// Recentre at the first tracked head pose of each session (default on).
    pub at_start: bool,
    /// Also turn the wearer's heading to the capture's forward direction (MPEG's `+x`, Bevy's
    /// `-z`) when recentring (default on); off, only the position moves.
    pub heading: bool,
    /// The key that recentres ([`RecentreHead`]; default `Home`, `None` for no key).
    pub key: Option<KeyCode>,
    /// A recentre waits for the next tracked head pose.
    pending: bool,
}

impl Default for XrRecentre {
    fn default() -> Self {
        Self {
            at_start: true,
            heading: true,
            key: Some(KeyCode::Home),
            pending: false,
        }
    }
}

/// Asks the player to recentre the headset's space on the wearer's head now (see
/// [`XrRecentre`]).
#[derive(Message, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecentreHead;

/// The transform of the tracking root that puts a head at `head` in the tracking space (its
/// pose relative to the root) at the origin, the rig's centre, and with `heading`, its yaw
/// (about the vertical) at 0, facing `-z`, the capture's forward; its pitch and roll stay.
pub fn recentring(head: Transform, heading: bool) -> Transform {
    let yaw = if heading {
        lightfield::pose::Pose::from_bevy(head.translation.as_dvec3(), head.rotation.as_dquat())
            .yaw_deg
    } else {
        0.0
    };
    let turn = Quat::from_rotation_y(-(yaw as f32).to_radians());
    Transform::from_rotation(turn).with_translation(turn * -head.translation)
}

fn recentre_on_key(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    settings: Res<XrRecentre>,
    mut recentre: MessageWriter<RecentreHead>,
) {
    if let (Some(keys), Some(key)) = (keys, settings.key)
        && keys.just_pressed(key)
    {
        recentre.write(RecentreHead);
    }
}

/// Moves the tracking root so that the head is at the rig's centre, when a recentre is asked
/// for (a [`RecentreHead`], or the first head pose of a session) and the head is tracked (not
/// exactly at the tracking space's origin, where the eyes are until the runtime locates them).
fn recentre_head(
    mut settings: ResMut<XrRecentre>,
    mut asked: MessageReader<RecentreHead>,
    heads: Query<&GlobalTransform, With<XrHead>>,
    eyes: Query<(), With<XrCamera>>,
    mut roots: Query<(&mut Transform, &GlobalTransform), With<XrTrackingRoot>>,
) {
    if asked.read().count() > 0 {
        settings.pending = true;
    }
    if !settings.pending || eyes.is_empty() {
        return;
    }
    let (Ok(head), Ok((mut root, root_global))) = (heads.single(), roots.single_mut()) else {
        return;
    };
    // The head in the tracking space: the root's current placement undone. Until the runtime
    // tracks the head, the eyes sit at the space's origin: wait for a pose.
    let local = head.reparented_to(root_global);
    if local.translation == Vec3::ZERO && local.rotation == Quat::IDENTITY {
        return;
    }
    *root = recentring(local, settings.heading);
    settings.pending = false;
    info!(
        "recentred the headset's space: the head, {:.2} m above the tracking space's origin, is \
         at the rig's centre",
        local.translation.y
    );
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
    desktop: Query<Entity, (With<GazeHead>, Without<XrHead>)>,
    heads: Query<(), With<XrHead>>,
    mut recentre: ResMut<XrRecentre>,
) {
    // A session's first eyes: its first tracked head pose is the rig's centre.
    if !added.is_empty() && recentre.at_start {
        recentre.pending = true;
    }
    for (entity, eye) in &added {
        let mut e = commands.entity(entity);
        e.insert((
            Tonemapping::None,
            DebandDither::Disabled,
            Msaa::Off,
            EyeView::new(Eye::of_view(eye.0)),
        ));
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
/// normalised sum, signs aligned to the first eye: exact for two eyes, which differ by little),
/// and measures the runtime's eye distance into [`ViewerEyes`] (views 0 and 1). Without eyes
/// (between sessions) the head stays where it was and the eye distance is unknown.
fn follow_eyes(
    eyes: Query<(&XrCamera, &GlobalTransform)>,
    mut heads: Query<HeadItem, HeadOnly>,
    viewer: Option<ResMut<ViewerEyes>>,
    mut had_eyes: Local<bool>,
) {
    let view = |i: u32| {
        let mut of = eyes.iter().filter(|(eye, _)| eye.0 == i);
        match (of.next(), of.next()) {
            (Some((_, t)), None) => Some(t.translation().as_dvec3()),
            _ => None,
        }
    };
    let measured = match (view(0), view(1)) {
        (Some(l), Some(r)) => Some(ViewerEyes::between(l, r)),
        _ => None,
    };
    // Written while a session has eyes, and reset once when they go: an app's own value
    // stands without a headset.
    let measured = match (measured, *had_eyes) {
        (Some(m), _) => Some(m),
        (None, true) => Some(ViewerEyes::default()),
        (None, false) => None,
    };
    *had_eyes = measured.is_some_and(|m| m.ipd_m.is_some());
    if let (Some(mut viewer), Some(m)) = (viewer, measured)
        && viewer.differs_from(&m)
    {
        *viewer = m;
    }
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

    /// The recentring puts the head at the origin facing forward, keeps its pitch, and moves
    /// every other tracked point with it (a rigid move of the tracking space).
    #[test]
    fn recentring_puts_the_head_at_the_rig_centre_facing_forward() {
        let yaw = 40f32.to_radians();
        let pitch = -10f32.to_radians();
        let head = Transform::from_xyz(0.2, 1.6, -0.3)
            .with_rotation(Quat::from_rotation_y(yaw) * Quat::from_rotation_x(pitch));
        let root = recentring(head, true);
        let at = root * head;
        assert!(at.translation.length() < 1e-5, "{at:?}");
        let forward = at.rotation * Vec3::NEG_Z;
        // Facing -z, still pitched: no sideways component, the same downward angle.
        assert!(forward.x.abs() < 1e-5, "{forward}");
        assert!((forward.y - pitch.sin()).abs() < 1e-5, "{forward}");
        // A step of 10 cm along the head's heading becomes 10 cm forward (-z) at eye height.
        let step = head.translation + Quat::from_rotation_y(yaw) * Vec3::new(0.0, 0.0, -0.1);
        assert!((root.transform_point(step) - Vec3::new(0.0, 0.0, -0.1)).length() < 1e-5);
        // Without the heading, only the position moves.
        let root = recentring(head, false);
        assert_eq!(root.rotation, Quat::IDENTITY);
        assert!((root * head).translation.length() < 1e-5);
    }

    /// A session's first tracked pose, 1.6 m up in the `STAGE` space and turned, moves the
    /// tracking root so that the head is at the rig's centre; a later `RecentreHead` does it
    /// again where the wearer has walked to.
    #[test]
    fn a_session_starts_and_recentres_at_the_rig_centre() {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, TransformPlugin, XrPlayerPlugin));
        let root = app.world_mut().spawn(XrTrackingRoot).id();
        let turn = Quat::from_rotation_y(0.7);
        let eyes_at = |app: &mut App, centre: Vec3| {
            let world = app.world_mut();
            let mut q = world.query::<(&XrCamera, &mut Transform)>();
            for (eye, mut t) in q.iter_mut(world) {
                let side = if eye.0 == 0 { -0.032 } else { 0.032 };
                *t =
                    Transform::from_translation(centre + turn * Vec3::X * side).with_rotation(turn);
            }
        };
        for i in 0..2 {
            app.world_mut()
                .spawn((XrCamera(i), Transform::default(), ChildOf(root)));
        }
        // Not tracked yet: the eyes at the origin; nothing moves.
        app.update();
        assert_eq!(
            *app.world().get::<Transform>(root).unwrap(),
            Transform::IDENTITY
        );
        let standing = Vec3::new(0.3, 1.6, 0.4);
        eyes_at(&mut app, standing);
        for _ in 0..3 {
            app.update();
        }
        let head = |app: &mut App| {
            let world = app.world_mut();
            *world
                .query_filtered::<&GlobalTransform, With<XrHead>>()
                .single(world)
                .unwrap()
        };
        let at = head(&mut app);
        assert!(at.translation().length() < 1e-4, "{at:?}");
        assert!((at.rotation() * Vec3::NEG_Z).x.abs() < 1e-4, "{at:?}");
        // The wearer walks 0.5 m and asks again.
        eyes_at(&mut app, standing + turn * Vec3::new(0.0, 0.0, -0.5));
        app.update();
        app.update();
        assert!((head(&mut app).translation() - Vec3::new(0.0, 0.0, -0.5)).length() < 1e-4);
        app.world_mut().write_message(RecentreHead);
        for _ in 0..3 {
            app.update();
        }
        assert!(head(&mut app).translation().length() < 1e-4);
    }

    #[test]
    fn the_head_is_the_midpoint_of_the_eyes_and_outlives_them() {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, TransformPlugin, XrPlayerPlugin))
            .init_resource::<ViewerEyes>();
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
        // Each eye camera is its eye's view, and the eyes' distance is the runtime's.
        assert_eq!(world.get::<EyeView>(left), Some(&EyeView::new(Eye::Left)));
        assert_eq!(
            world.get::<EyeView>(right_eye),
            Some(&EyeView::new(Eye::Right))
        );
        let ipd = world
            .resource::<ViewerEyes>()
            .ipd_m
            .expect("the eye distance");
        assert!((ipd - 0.064).abs() < 1e-6, "{ipd}");
        // A session ends (the eyes go) and another starts: the one head stays, and follows.
        world.entity_mut(left).despawn();
        world.entity_mut(right_eye).despawn();
        app.update();
        assert_eq!(app.world().resource::<ViewerEyes>().ipd_m, None, "no eyes");
        let moved = centre + Vec3::new(0.0, 0.0, 0.5);
        let world = app.world_mut();
        let left = world
            .spawn((
                XrCamera(0),
                Transform::from_translation(moved - 0.03 * Vec3::X),
            ))
            .id();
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
        assert_eq!(app.world().resource::<ViewerEyes>().ipd_m, Some(0.06));
        // Tracking noise under 0.2 mm is no change of the eye distance.
        app.world_mut()
            .entity_mut(left)
            .insert(Transform::from_translation(moved - 0.03015 * Vec3::X));
        app.update();
        assert_eq!(app.world().resource::<ViewerEyes>().ipd_m, Some(0.06));
    }
}
