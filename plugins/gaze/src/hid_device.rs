//! A HID eye tracker as a gaze source (feature `hid`): hidapi with its pure-Rust Linux backend.
//!
//! [`HidGazePlugin`] opens the first device matching [`HidGazeSettings::filter`] (usage page
//! 0x12, or given vendor/product ids), parses its report descriptor with [`crate::hid`] and
//! reads tracking-data reports on a background thread. Each sample's gaze direction (tracker
//! frame: `+x` right, `+y` down, `+z` from the display towards the user) becomes a head-space
//! direction in Bevy's axes `(x, -y, z)`, the display being straight ahead of the viewer. No
//! device, no permission or a descriptor without tracking data is a logged fallback: the gaze
//! source stays what it was.

use crate::hid::{DeviceFilter, EyeTrackerLayout};
use crate::{Gaze, GazeSettings, GazeSource, GazeSourceKind, GazeSystems};
use bevy::prelude::*;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, channel};

/// Which tracker to open.
#[derive(Resource, Clone, Debug, Default, PartialEq, Eq)]
pub struct HidGazeSettings {
    /// Vendor/product ids (`None`: any eye tracker, usage page 0x12 usage 0x01).
    pub filter: DeviceFilter,
}

/// Reads a HID eye tracker into [`Gaze`] while [`GazeSource::Hid`] is selected (it is, at
/// start-up, when a tracker is found).
#[derive(Default)]
pub struct HidGazePlugin {
    /// Which tracker.
    pub settings: HidGazeSettings,
}

/// Samples from the reader thread: head-space direction.
#[derive(Resource)]
struct HidSamples(Mutex<Receiver<Vec3>>);

impl Plugin for HidGazePlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.settings.clone());
        match open(&self.settings.filter) {
            Ok((name, device, layout)) => {
                info!("HID eye tracker: {name}");
                let (tx, rx) = channel();
                std::thread::Builder::new()
                    .name("hid-eye-tracker".into())
                    .spawn(move || {
                        let mut buf = vec![0u8; layout.report_len().max(64) + 1];
                        loop {
                            match device.read_timeout(&mut buf, 100) {
                                Ok(0) => continue,
                                Ok(n) => match layout.decode(&buf[..n]) {
                                    Ok(Some(s)) => {
                                        if let Some(d) = s.gaze_direction() {
                                            let head =
                                                Vec3::new(d[0] as f32, -d[1] as f32, d[2] as f32);
                                            if tx.send(head).is_err() {
                                                return;
                                            }
                                        }
                                    }
                                    Ok(None) => {}
                                    Err(e) => warn!("HID eye tracker report ignored: {e}"),
                                },
                                Err(e) => {
                                    warn!("HID eye tracker stopped: {e}");
                                    return;
                                }
                            }
                        }
                    })
                    .map(|_| ())
                    .unwrap_or_else(|e| warn!("cannot start the HID reader thread: {e}"));
                app.insert_resource(HidSamples(Mutex::new(rx)))
                    .add_systems(Update, receive_hid.in_set(GazeSystems::Sample));
                crate::prefer_source(app, GazeSource::Hid);
            }
            Err(reason) => {
                warn!("no HID eye tracker ({reason}); keeping the current gaze source");
            }
        }
    }
}

fn open(filter: &DeviceFilter) -> Result<(String, hidapi::HidDevice, EyeTrackerLayout), String> {
    let api = hidapi::HidApi::new().map_err(|e| format!("hidapi: {e}"))?;
    let info = api
        .device_list()
        .find(|d| filter.matches(d.vendor_id(), d.product_id(), d.usage_page(), d.usage()))
        .ok_or_else(|| format!("no device matches {filter:?}"))?;
    let name = format!(
        "{:04x}:{:04x} {}",
        info.vendor_id(),
        info.product_id(),
        info.product_string().unwrap_or("")
    );
    let device = api
        .open_path(info.path())
        .map_err(|e| format!("cannot open {name}: {e}"))?;
    let mut desc = vec![0u8; 4096];
    let n = device
        .get_report_descriptor(&mut desc)
        .map_err(|e| format!("cannot read the report descriptor of {name}: {e}"))?;
    let layout =
        EyeTrackerLayout::from_descriptor(&desc[..n]).map_err(|e| format!("{name}: {e}"))?;
    Ok((name, device, layout))
}

fn receive_hid(
    samples: Res<HidSamples>,
    settings: Res<GazeSettings>,
    time: Res<Time>,
    mut gaze: ResMut<Gaze>,
) {
    let Ok(rx) = samples.0.lock() else { return };
    // Drained every frame, so that a later switch to this source starts from a fresh sample.
    let latest = rx.try_iter().last();
    if settings.source != GazeSource::Hid {
        return;
    }
    if let Some(d) = latest {
        gaze.head_direction = d.normalize_or(Vec3::NEG_Z);
        gaze.fixed_normalized = None;
        gaze.timestamp = time.elapsed();
        gaze.source = GazeSourceKind::Hid;
        gaze.confidence = 1.0;
    }
}
