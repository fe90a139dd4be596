//! MPEG immersive-video camera parameters (RVS 4 / TMIV JSON files) and the 3D warping of
//! thesis 4.2.1: unprojection, the affine transform between two cameras, projection.
//!
//! # Conventions (exactly as RVS and TMIV)
//!
//! - Axes are OMAF's: right-handed, `x` forward, `y` left, `z` up; positions in metres.
//! - `Rotation` is `[yaw, pitch, roll]` in degrees, `R = Rz(yaw) Ry(pitch) Rx(roll)` with the
//!   usual right-handed rotation matrices, and camera-to-world is `X_w = R X_c + Position`. A
//!   camera looks along its local `+x`, so positive yaw turns it left and positive pitch turns it
//!   down (a test checks both, and that the real Museum rig then looks outward).
//! - Continuous pixel coordinates have the centre of pixel `(u, v)` at `(u + 0.5, v + 0.5)`.
//! - Equirectangular: `phi = Hor_range[1] - (Hor_range[1] - Hor_range[0]) x / W`,
//!   `theta = Ver_range[1] - (Ver_range[1] - Ver_range[0]) y / H` for continuous `(x, y)`;
//!   direction `(cos theta cos phi, cos theta sin phi, sin theta)`; depth is the radial distance.
//! - Perspective: `x_px = -fx y / x + px`, `y_px = -fy z / x + py`; depth is the forward (`x`)
//!   component.
//! - Depth maps store normalised inverse depth (see [`depth_from_level`]).
//!
//! # Modules
//!
//! - [`Camera`], [`Projection`]: one camera with [`Camera::unproject`], [`Camera::project`],
//!   [`Camera::to_world`], [`Camera::to_camera`] and [`relative_transform`] (thesis's
//!   `y = a x + b`).
//! - [`CameraFile`]: a whole camera parameter file, read with [`CameraFile::from_json_file`] and
//!   written with [`CameraFile::write`]; unknown keys are kept verbatim.
//! - [`depth_from_level`], [`level_from_depth`]: the depth-map sample coding.
//! - [`Camera::to_render_camera`]: an MPEG camera in the Bevy frame of [`crate::render`],
//!   through [`crate::pose`]'s [`omaf_to_bevy`] (re-exported here).
//! - [`config`]: RVS synthesis configuration files ([`SynthesisConfig`]).
//! - [`rig`]: built-in rigs ([`MuseumRig`], [`ClassroomRig`]): camera files generated from a
//!   rig's description, the default of every command that takes a camera file.
//! - [`yuv`]: planar YUV 4:2:0 / 4:0:0 texture and depth files as RVS and TMIV read them
//!   ([`read_frame`], [`frame_count`], [`write_frames`]), conversion to and from RGB in a
//!   [`YuvCoding`] (BT.709 limited range by default; [`rgb_to_yuv_frame`], [`yuv_frame_to_rgb`])
//!   and depth maps in metres ([`depth_to_frame`], [`frame_to_depth`]).

mod camera;
pub mod config;
mod depth;
mod json;
pub mod rig;
pub mod yuv;

#[cfg(test)]
mod tests;

pub use camera::{Camera, Projection, relative_transform, rotation_from_ypr_deg};
pub use config::SynthesisConfig;
pub use depth::{FAR_INFINITY_M, depth_from_level, is_infinite_far, level_from_depth};
pub use json::CameraFile;
pub use rig::{ClassroomRig, MuseumRig, RigLayout};
pub use yuv::{
    Chroma, YuvCoding, YuvFormat, YuvFrame, YuvMatrix, YuvRange, depth_to_frame, frame_count,
    frame_to_depth, read_depth_frame, read_frame, read_texture, rgb_to_yuv_frame,
    undo_opencv_yuv_to_rgb, write_frames, yuv_frame_to_rgb,
};

// The frame conversions live with the pose type; camera code reaches them here too.
pub use crate::pose::{bevy_to_omaf, omaf_rotation_to_bevy, omaf_to_bevy, omaf_to_bevy_matrix};
