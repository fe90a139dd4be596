//! HID eye trackers: report descriptor parsing and Tracking Data decoding.
//!
//! # The usage page
//!
//! USB-IF HID usage page `0x12`, *Eye and Head Trackers*, was added by the
//! HID Usage Table Review Request **HUTRR74, "Usage Page for Head and Eye
//! Trackers"** (submitted by Tobii with Microsoft, Intel and EyeTech DS),
//! <https://www.usb.org/sites/default/files/hutrr74_-_usage_page_for_head_and_eye_trackers_0.pdf>,
//! now part of the HID Usage Tables. An eye tracker is an Application
//! collection with usage Eye Tracker (`0x12:0x01`). Its Tracking Data input
//! report carries a sensor timestamp, the gaze point on the display, both
//! eye positions and, optionally, the head position and direction. The
//! Capabilities, Configuration, Status and Control reports (mostly feature
//! reports) are left to the caller.
//!
//! The usage ids in [`usages`] were checked against Microsoft's reference
//! driver headers that cite HUTRR74 (`inc/Tracker.h` in
//! <https://github.com/MSREnable/GazeHid>, `Dmf_VirtualEyeGaze.c` in
//! <https://github.com/microsoft/DMF>), the `GazeHidUsages` tables of
//! <https://github.com/microsoft/GazeInteractionApps> and of the Windows
//! Community Toolkit, and a header generated from the USB-IF usage table
//! (which gives the spec's names, such as *Sensor Timestamp*); all agree.
//!
//! # Units and frame
//!
//! Microsoft's reference descriptor (`Dmf_VirtualEyeGaze.c`, which "now
//! matches both published documentation (HUTRR74 ...) as well as known good
//! implementation", microsoft/DMF pull request 138) declares:
//!
//! * Sensor Timestamp: Unit `0x1001` (SI linear, seconds) with Unit Exponent
//!   -6, i.e. **microseconds**, sent as eight 8-bit fields, least
//!   significant byte first (this module joins such fields; it rejects single
//!   fields wider than 32 bits).
//! * Positions: Unit `0x11` (SI linear, centimetres) with Unit Exponent -4,
//!   i.e. **micrometres**, signed 32-bit, logical range ±2 000 000.
//! * Gaze Point: X and Y on the display plane, origin at the **upper-left
//!   corner** of the display, +X to the right and +Y down: the reference
//!   drivers (MSREnable/GazeHid `drivers/gazepoint`, `drivers/eyetech`) scale
//!   the tracker's normalised, top-left based point of gaze by the Calibrated
//!   Screen Width/Height.
//! * Head Direction Point: a collection holding Rotation about X/Y/Z Axis;
//!   the reference descriptor leaves the length unit in force there, so no
//!   angle unit is settled by it.
//!
//! The decoder honours whatever Unit and Unit Exponent a device declares and
//! returns timestamps in microseconds and lengths in micrometres. Fields that
//! declare no unit are taken to be in those native units already, as the
//! older reference driver (MSREnable/GazeHid `drivers/driver.c`) sends them.
//!
//! Eye, head and head-direction positions use the same Position X/Y/Z usages
//! as the gaze point, and this module treats them as lying in the same
//! display frame, with +Z the distance from the display plane towards the
//! user (an eye in front of the screen has Z > 0). The HUTRR74 prose itself
//! could not be consulted while writing this module, so that frame is taken
//! from the reference implementations above rather than quoted from the spec.
//! Note that X right, Y down, Z towards the user is a left-handed frame.
//!
//! # API
//!
//! * [`ReportDescriptor::parse`] turns a raw report descriptor into
//!   [`InputField`]s (report id, bit offset and size, count, logical range,
//!   units, usages and collection path).
//! * [`EyeTrackerLayout::from_descriptor`] finds the Tracking Data fields and
//!   [`EyeTrackerLayout::decode`] turns one input report into a
//!   [`TrackingSample`]; [`TrackingSample::gaze_direction`] gives a unit
//!   vector from the eyes to the gaze point.
//! * [`DeviceFilter`] picks the device from hidapi's enumeration without
//!   depending on hidapi.
//!
//! Every function here returns an error rather than panicking on any input. The crate has no
//! Bevy and no hidapi dependency: `lfvr_gaze` (feature `hid`) opens the device and feeds it.

#![forbid(unsafe_code)]

use thiserror::Error;

/// The Eye and Head Trackers usage page.
pub const EYE_HEAD_TRACKERS_PAGE: u16 = 0x0012;

/// Usage ids of the Eye and Head Trackers page (`0x12`), named as in the
/// HID Usage Tables. The usage type from the tables follows each name.
pub mod usages {
    /// Eye Tracker (CA): the top-level collection of an eye tracker.
    pub const EYE_TRACKER: u16 = 0x0001;
    /// Head Tracker (CA): the top-level collection of a head tracker.
    pub const HEAD_TRACKER: u16 = 0x0002;
    /// Tracking Data (CP): the input report with the samples.
    pub const TRACKING_DATA: u16 = 0x0010;
    /// Capabilities (CL): feature report describing the tracker.
    pub const CAPABILITIES: u16 = 0x0011;
    /// Configuration (CL): feature report describing the calibrated display.
    pub const CONFIGURATION: u16 = 0x0012;
    /// Status (CL): tracker status report.
    pub const STATUS: u16 = 0x0013;
    /// Control (CL): feature report that requests a device mode.
    pub const CONTROL: u16 = 0x0014;
    /// Sensor Timestamp (DV): time of the sample, microseconds.
    pub const SENSOR_TIMESTAMP: u16 = 0x0020;
    /// Position X (DV).
    pub const POSITION_X: u16 = 0x0021;
    /// Position Y (DV).
    pub const POSITION_Y: u16 = 0x0022;
    /// Position Z (DV).
    pub const POSITION_Z: u16 = 0x0023;
    /// Gaze Point (CP): X and Y of the gaze on the display plane.
    pub const GAZE_POINT: u16 = 0x0024;
    /// Left Eye Position (CP): X, Y and Z of the left eye.
    pub const LEFT_EYE_POSITION: u16 = 0x0025;
    /// Right Eye Position (CP): X, Y and Z of the right eye.
    pub const RIGHT_EYE_POSITION: u16 = 0x0026;
    /// Head Position (CP): X, Y and Z of the head.
    pub const HEAD_POSITION: u16 = 0x0027;
    /// Head Direction Point (CP): where the head points.
    pub const HEAD_DIRECTION_POINT: u16 = 0x0028;
    /// Rotation about X Axis (DV).
    pub const ROTATION_ABOUT_X_AXIS: u16 = 0x0029;
    /// Rotation about Y Axis (DV).
    pub const ROTATION_ABOUT_Y_AXIS: u16 = 0x002A;
    /// Rotation about Z Axis (DV).
    pub const ROTATION_ABOUT_Z_AXIS: u16 = 0x002B;
    /// Tracker Quality (SV).
    pub const TRACKER_QUALITY: u16 = 0x0100;
    /// Minimum Tracking Distance (SV), micrometres.
    pub const MINIMUM_TRACKING_DISTANCE: u16 = 0x0101;
    /// Optimum Tracking Distance (SV), micrometres.
    pub const OPTIMUM_TRACKING_DISTANCE: u16 = 0x0102;
    /// Maximum Tracking Distance (SV), micrometres.
    pub const MAXIMUM_TRACKING_DISTANCE: u16 = 0x0103;
    /// Maximum Screen Plane Width (SV), micrometres.
    pub const MAXIMUM_SCREEN_PLANE_WIDTH: u16 = 0x0104;
    /// Maximum Screen Plane Height (SV), micrometres.
    pub const MAXIMUM_SCREEN_PLANE_HEIGHT: u16 = 0x0105;
    /// Display Manufacturer ID (SV).
    pub const DISPLAY_MANUFACTURER_ID: u16 = 0x0200;
    /// Display Product ID (SV).
    pub const DISPLAY_PRODUCT_ID: u16 = 0x0201;
    /// Display Serial Number (SV).
    pub const DISPLAY_SERIAL_NUMBER: u16 = 0x0202;
    /// Display Manufacturer Date (SV).
    pub const DISPLAY_MANUFACTURER_DATE: u16 = 0x0203;
    /// Calibrated Screen Width (SV), micrometres.
    pub const CALIBRATED_SCREEN_WIDTH: u16 = 0x0204;
    /// Calibrated Screen Height (SV), micrometres.
    pub const CALIBRATED_SCREEN_HEIGHT: u16 = 0x0205;
    /// Sampling Frequency (DV).
    pub const SAMPLING_FREQUENCY: u16 = 0x0300;
    /// Configuration Status (DV).
    pub const CONFIGURATION_STATUS: u16 = 0x0301;
    /// Device Mode Request (DV).
    pub const DEVICE_MODE_REQUEST: u16 = 0x0400;
}

/// Most bits a single field may have; wider fields are rejected.
pub const MAX_FIELD_BITS: u32 = 32;
/// Most bytes one report may have, not counting its report id.
pub const MAX_REPORT_BYTES: u64 = 4096;
/// How deep collections may nest; real devices use a handful of levels.
const MAX_COLLECTION_DEPTH: usize = 32;
/// How deep Push may nest.
const MAX_PUSH_DEPTH: usize = 16;

/// Errors from descriptor parsing, report decoding and filter parsing.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum HidError {
    /// An item's data runs past the end of the descriptor.
    #[error(
        "descriptor item at byte offset {offset} needs {needed} data byte(s), {available} remain"
    )]
    Truncated {
        /// Byte offset of the item's prefix.
        offset: usize,
        /// Bytes the prefix announces after itself.
        needed: usize,
        /// Bytes left after the prefix.
        available: usize,
    },
    /// An End Collection with no open collection.
    #[error("End Collection at byte offset {offset} has no open Collection to close")]
    UnbalancedCollection {
        /// Byte offset of the End Collection item.
        offset: usize,
    },
    /// The descriptor ends inside collections.
    #[error("descriptor ends with {open} Collection(s) open; expected an End Collection for each")]
    UnclosedCollection {
        /// Collections left open.
        open: usize,
    },
    /// Collections or Pushes nest deeper than this parser allows.
    #[error("{item} at byte offset {offset} nests deeper than {max} levels")]
    TooDeep {
        /// Byte offset of the item.
        offset: usize,
        /// "Collection" or "Push".
        item: &'static str,
        /// The limit.
        max: usize,
    },
    /// A Pop with nothing pushed.
    #[error("Pop at byte offset {offset} has no matching Push")]
    PopWithoutPush {
        /// Byte offset of the Pop item.
        offset: usize,
    },
    /// A Report Size wider than [`MAX_FIELD_BITS`].
    #[error("Report Size {bits} at byte offset {offset}; expected at most 32 bits per field")]
    ReportSizeTooLarge {
        /// Byte offset of the Report Size item.
        offset: usize,
        /// The size given.
        bits: u32,
    },
    /// A report longer than [`MAX_REPORT_BYTES`].
    #[error("{kind} report {report_id} reaches {bytes} bytes at byte offset {offset}; max 4096")]
    ReportTooLong {
        /// Byte offset of the main item that overflowed.
        offset: usize,
        /// "input", "output" or "feature".
        kind: &'static str,
        /// The report's id (0 without report ids).
        report_id: u8,
        /// The length it would reach.
        bytes: u64,
    },
    /// A Report ID of 0 or above 255.
    #[error("Report ID {id} at byte offset {offset}; expected 1 to 255")]
    InvalidReportId {
        /// Byte offset of the Report ID item.
        offset: usize,
        /// The id given.
        id: u32,
    },
    /// No Tracking Data input field of page 0x12.
    #[error(
        "descriptor has no Eye and Head Trackers (page 0x12) input fields with usages 0x20-0x2B"
    )]
    NoTrackingData,
    /// An input report shorter than the descriptor declares.
    #[error("input report {report_id} is {actual} byte(s) long; expected at least {expected}")]
    ReportTooShort {
        /// The report id the layout decodes.
        report_id: u8,
        /// Bytes expected, report id included.
        expected: usize,
        /// Bytes given.
        actual: usize,
    },
    /// A device filter that is not hex `VID:PID`.
    #[error("device filter {input:?} is invalid: {reason}; expected hex VID:PID such as 2104:0127")]
    InvalidDeviceFilter {
        /// The text given.
        input: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// A usage: the page is the high half of a 32-bit extended usage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Usage {
    /// Usage page.
    pub page: u16,
    /// Usage id within the page.
    pub id: u16,
}

/// Consecutive usages `min..=max` on one page (a lone Usage has
/// `min == max`), kept unexpanded so that Usage Minimum/Maximum cost no
/// memory per usage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UsageRange {
    /// Usage page.
    pub page: u16,
    /// First usage id.
    pub min: u16,
    /// Last usage id, inclusive.
    pub max: u16,
}

/// One Input main item: `count` fields of `bit_size` bits each.
#[derive(Debug, Clone, PartialEq)]
pub struct InputField {
    /// Report id, or 0 when the descriptor uses none.
    pub report_id: u8,
    /// Bit offset of the first field in the report, after the id byte.
    pub bit_offset: u32,
    /// Bits per field, 1 to 32.
    pub bit_size: u32,
    /// Number of fields.
    pub count: u32,
    /// The Input item's flags (bit 0 Constant, bit 1 Variable, ...).
    pub flags: u32,
    /// Logical Minimum; negative means the fields are signed.
    pub logical_min: i64,
    /// Logical Maximum.
    pub logical_max: i64,
    /// Physical Minimum (both physical bounds 0 means "same as logical").
    pub physical_min: i64,
    /// Physical Maximum.
    pub physical_max: i64,
    /// Unit: system in the low nibble, then the exponents of length, mass,
    /// time, temperature, current and luminous intensity.
    pub unit: u32,
    /// Unit Exponent: the physical value is scaled by ten to this power.
    pub unit_exponent: i8,
    /// Usages in order; the last one repeats for any remaining fields.
    pub usages: Vec<UsageRange>,
    /// Usages of the enclosing collections, outermost first.
    pub collection_path: Vec<Usage>,
}

impl InputField {
    /// Whether values are two's complement: the HID spec signals that with
    /// a negative Logical Minimum.
    pub fn is_signed(&self) -> bool {
        self.logical_min < 0
    }

    /// Whether the item is Constant (padding or a fixed value).
    pub fn is_constant(&self) -> bool {
        self.flags & 1 != 0
    }

    /// Whether each field is a value (Variable) rather than an array index.
    pub fn is_variable(&self) -> bool {
        self.flags & 2 != 0
    }

    /// The usage of field `index`; past the listed usages the last repeats.
    pub fn usage(&self, index: u32) -> Option<Usage> {
        let mut left = index;
        for r in &self.usages {
            let span = u32::from(r.max.saturating_sub(r.min));
            if left <= span {
                return Some(Usage {
                    page: r.page,
                    id: r.min + left as u16,
                });
            }
            left -= span + 1;
        }
        self.usages.last().map(|r| Usage {
            page: r.page,
            id: r.max.max(r.min),
        })
    }
}

/// The input side of a parsed report descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportDescriptor {
    /// Every Input item with at least one bit, in descriptor order.
    pub fields: Vec<InputField>,
    /// Whether reports start with a report id byte.
    pub uses_report_ids: bool,
    input_bits: Vec<(u8, u64)>,
}

/// A global item's data as given, so that its sign can be decided when a
/// main item uses it.
#[derive(Debug, Clone, Copy, Default)]
struct Raw {
    value: u32,
    size: usize,
}

impl Raw {
    fn signed(self) -> i64 {
        sign_extend(u64::from(self.value), (self.size * 8) as u32)
    }

    /// A maximum is unsigned unless its minimum is negative, as Linux reads
    /// it, so that `Logical Maximum (255)` written as the byte `0xFF` is not -1.
    fn max_for(self, min: i64) -> i64 {
        if min < 0 {
            self.signed()
        } else {
            i64::from(self.value)
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Globals {
    usage_page: u16,
    logical_min: Raw,
    logical_max: Raw,
    physical_min: Raw,
    physical_max: Raw,
    unit_exponent: i8,
    unit: u32,
    report_size: u32,
    report_id: u8,
    report_count: u32,
}

/// A local usage whose page stays `None` until the main item, because a
/// Usage Page may legally come after the usages it applies to.
type LocalUsage = (Option<u16>, u16, u16);

#[derive(Debug, Default)]
struct Parser {
    globals: Globals,
    stack: Vec<Globals>,
    locals: Vec<LocalUsage>,
    usage_min: Option<(Option<u16>, u16)>,
    collections: Vec<Usage>,
    lengths: Vec<(&'static str, u8, u64)>,
    fields: Vec<InputField>,
    uses_report_ids: bool,
}

fn sign_extend(value: u64, bits: u32) -> i64 {
    if bits == 0 || bits >= 64 {
        return value as i64;
    }
    ((value << (64 - bits)) as i64) >> (64 - bits)
}

impl Parser {
    fn main_item(&mut self, offset: usize, tag: u8, flags: u32) -> Result<(), HidError> {
        if let Some((page, id)) = self.usage_min.take() {
            self.locals.push((page, id, id));
        }
        let page = self.globals.usage_page;
        let usages: Vec<UsageRange> = self
            .locals
            .drain(..)
            .map(|(p, min, max)| UsageRange {
                page: p.unwrap_or(page),
                min,
                max,
            })
            .collect();
        match tag {
            0x8 | 0x9 | 0xB => return self.report_item(offset, tag, flags, usages),
            0xA if self.collections.len() >= MAX_COLLECTION_DEPTH => {
                let max = MAX_COLLECTION_DEPTH;
                return Err(HidError::TooDeep {
                    offset,
                    item: "Collection",
                    max,
                });
            }
            0xA => {
                let first = usages.first().map_or(Usage { page, id: 0 }, |r| Usage {
                    page: r.page,
                    id: r.min,
                });
                self.collections.push(first);
            }
            0xC if self.collections.pop().is_none() => {
                return Err(HidError::UnbalancedCollection { offset });
            }
            _ => {}
        }
        Ok(())
    }

    fn report_item(
        &mut self,
        offset: usize,
        tag: u8,
        flags: u32,
        usages: Vec<UsageRange>,
    ) -> Result<(), HidError> {
        let g = self.globals;
        let kind = ["input", "output", "feature"][usize::from(tag - 8).min(2)];
        let bits = u64::from(g.report_size) * u64::from(g.report_count);
        let index = self
            .lengths
            .iter()
            .position(|l| l.0 == kind && l.1 == g.report_id)
            .unwrap_or_else(|| {
                self.lengths.push((kind, g.report_id, 0));
                self.lengths.len() - 1
            });
        let start = self.lengths[index].2;
        let total = start + bits;
        if total > MAX_REPORT_BYTES * 8 {
            let (report_id, bytes) = (g.report_id, total.div_ceil(8));
            return Err(HidError::ReportTooLong {
                offset,
                kind,
                report_id,
                bytes,
            });
        }
        self.lengths[index].2 = total;
        if kind == "input" && bits > 0 {
            let logical_min = g.logical_min.signed();
            let physical_min = g.physical_min.signed();
            self.fields.push(InputField {
                report_id: g.report_id,
                bit_offset: start as u32,
                bit_size: g.report_size,
                count: g.report_count,
                flags,
                logical_min,
                logical_max: g.logical_max.max_for(logical_min),
                physical_min,
                physical_max: g.physical_max.max_for(physical_min),
                unit: g.unit,
                unit_exponent: g.unit_exponent,
                usages,
                collection_path: self.collections.clone(),
            });
        }
        Ok(())
    }

    fn global_item(&mut self, offset: usize, tag: u8, raw: Raw) -> Result<(), HidError> {
        let (g, data) = (&mut self.globals, raw.value);
        match tag {
            0x0 => g.usage_page = data as u16,
            0x1 => g.logical_min = raw,
            0x2 => g.logical_max = raw,
            0x3 => g.physical_min = raw,
            0x4 => g.physical_max = raw,
            // The spec stores a 4-bit two's complement nibble; some devices
            // write a whole signed byte instead.
            0x5 if data <= 0xF => g.unit_exponent = ((data as i8) << 4) >> 4,
            0x5 => g.unit_exponent = raw.signed().clamp(-128, 127) as i8,
            0x6 => g.unit = data,
            0x7 if data > MAX_FIELD_BITS => {
                return Err(HidError::ReportSizeTooLarge { offset, bits: data });
            }
            0x7 => g.report_size = data,
            0x8 if data == 0 || data > 255 => {
                return Err(HidError::InvalidReportId { offset, id: data });
            }
            0x8 => {
                g.report_id = data as u8;
                self.uses_report_ids = true;
            }
            0x9 => g.report_count = data,
            0xA if self.stack.len() >= MAX_PUSH_DEPTH => {
                return Err(HidError::TooDeep {
                    offset,
                    item: "Push",
                    max: MAX_PUSH_DEPTH,
                });
            }
            0xA => self.stack.push(*g),
            0xB => {
                *g = self
                    .stack
                    .pop()
                    .ok_or(HidError::PopWithoutPush { offset })?
            }
            _ => {}
        }
        Ok(())
    }

    fn local_item(&mut self, tag: u8, raw: Raw) {
        let (page, id) = match raw.size {
            4 => (Some((raw.value >> 16) as u16), raw.value as u16),
            _ => (None, raw.value as u16),
        };
        match tag {
            0x0 => self.locals.push((page, id, id)),
            0x1 => {
                if let Some((page, id)) = self.usage_min.replace((page, id)) {
                    self.locals.push((page, id, id));
                }
            }
            0x2 => {
                let (min_page, min) = self.usage_min.take().unwrap_or((page, id));
                self.locals
                    .push((min_page.or(page), min.min(id), min.max(id)));
            }
            _ => {}
        }
    }
}

impl ReportDescriptor {
    /// Parses a report descriptor. Long items are skipped; reserved and
    /// unsupported short items (designators, strings, delimiters) ignored.
    pub fn parse(bytes: &[u8]) -> Result<Self, HidError> {
        let mut parser = Parser::default();
        let mut offset = 0;
        while let Some(&prefix) = bytes.get(offset) {
            let available = bytes.len() - offset - 1;
            let long = prefix == 0xFE;
            let needed = match long {
                true => 2 + bytes.get(offset + 1).map_or(0, |&n| usize::from(n)),
                false => [0, 1, 2, 4][usize::from(prefix & 3)],
            };
            if needed > available {
                return Err(HidError::Truncated {
                    offset,
                    needed,
                    available,
                });
            }
            let data = &bytes[offset + 1..offset + 1 + needed];
            let value = data
                .iter()
                .rev()
                .fold(0u32, |acc, &b| (acc << 8) | u32::from(b));
            let raw = Raw {
                value,
                size: needed,
            };
            let tag = prefix >> 4;
            match (long, (prefix >> 2) & 3) {
                (true, _) => {}
                (false, 0) => parser.main_item(offset, tag, value)?,
                (false, 1) => parser.global_item(offset, tag, raw)?,
                (false, 2) => parser.local_item(tag, raw),
                _ => {}
            }
            offset += 1 + needed;
        }
        if !parser.collections.is_empty() {
            return Err(HidError::UnclosedCollection {
                open: parser.collections.len(),
            });
        }
        let inputs = parser.lengths.iter().filter(|l| l.0 == "input");
        Ok(Self {
            fields: parser.fields,
            uses_report_ids: parser.uses_report_ids,
            input_bits: inputs.map(|l| (l.1, l.2)).collect(),
        })
    }

    /// Bytes of input report `report_id` after its id byte, if it exists.
    pub fn input_report_len(&self, report_id: u8) -> Option<usize> {
        let bits = self.input_bits.iter().find(|(id, _)| *id == report_id)?.1;
        Some(bits.div_ceil(8) as usize)
    }
}

/// Where one value sits in the report and how to scale it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    bit_offset: u32,
    bit_size: u32,
    signed: bool,
    logical: (i64, i64),
    physical: (i64, i64),
    unit: u32,
    exponent: i8,
}

impl Slot {
    fn new(field: &InputField, index: u32) -> Self {
        Self {
            bit_offset: field.bit_offset + index * field.bit_size,
            bit_size: field.bit_size,
            signed: field.is_signed(),
            logical: (field.logical_min, field.logical_max),
            physical: (field.physical_min, field.physical_max),
            unit: field.unit,
            exponent: field.unit_exponent,
        }
    }

    fn bits(&self, payload: &[u8]) -> u64 {
        let first = (self.bit_offset / 8) as usize;
        let shift = self.bit_offset % 8;
        let bytes = (shift + self.bit_size).div_ceil(8) as usize;
        let word = (0..bytes).fold(0u64, |acc, i| {
            acc | u64::from(payload.get(first + i).copied().unwrap_or(0)) << (8 * i)
        });
        (word >> shift) & ((1u64 << self.bit_size) - 1)
    }

    /// The logical value, or `None` outside the logical range: HID devices
    /// report "no data" (for example an eye not found) that way.
    fn logical(&self, payload: &[u8]) -> Option<i64> {
        let bits = self.bits(payload);
        let value = if self.signed {
            sign_extend(bits, self.bit_size)
        } else {
            bits as i64
        };
        let (min, max) = self.logical;
        let declared = min != 0 || max != 0;
        (!declared || min > max || (min..=max).contains(&value)).then_some(value)
    }

    fn physical(&self, value: i64) -> f64 {
        let (lmin, lmax) = self.logical;
        let (pmin, pmax) = self.physical;
        if (pmin == 0 && pmax == 0) || lmin == lmax {
            return value as f64;
        }
        (value - lmin) as f64 * (pmax - pmin) as f64 / (lmax - lmin) as f64 + pmin as f64
    }

    /// Micrometres: SI linear length is centimetres, English linear is
    /// inches, and no unit means micrometres already.
    fn micrometres(&self, payload: &[u8]) -> Option<f64> {
        let value = self.physical(self.logical(payload)?);
        let exp = i32::from(self.exponent);
        Some(match (self.unit & 0xF, self.unit >> 4) {
            (1, 1) => pow10(value, exp + 4),
            (3, 1) => pow10(value * 25_400.0, exp),
            _ => pow10(value, exp),
        })
    }

    /// Degrees: SI rotation is radians, English rotation degrees; any other
    /// unit leaves the value as the device gives it, exponent applied.
    fn degrees(&self, payload: &[u8]) -> Option<f64> {
        let value = pow10(
            self.physical(self.logical(payload)?),
            i32::from(self.exponent),
        );
        Some(if self.unit == 0x12 {
            value.to_degrees()
        } else {
            value
        })
    }
}

/// `value * 10^exp`, dividing for negative powers so that whole numbers of
/// micrometres stay exact.
fn pow10(value: f64, exp: i32) -> f64 {
    if exp >= 0 {
        value * 10f64.powi(exp)
    } else {
        value / 10f64.powi(-exp)
    }
}

/// Reads every axis of a group; `None` if any axis is missing or out of range.
fn read<const N: usize>(
    slots: &[Option<Slot>; N],
    value: impl Fn(&Slot) -> Option<f64>,
) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for (axis, slot) in out.iter_mut().zip(slots) {
        *axis = value(slot.as_ref()?)?;
    }
    Some(out)
}

/// The Tracking Data input report of an eye tracker, found in its descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct EyeTrackerLayout {
    report_id: u8,
    uses_report_ids: bool,
    payload_len: usize,
    timestamp: Vec<Slot>,
    gaze_point: [Option<Slot>; 2],
    left_eye: [Option<Slot>; 3],
    right_eye: [Option<Slot>; 3],
    head_position: [Option<Slot>; 3],
    head_direction_point: [Option<Slot>; 3],
    head_rotation: [Option<Slot>; 3],
}

/// One decoded Tracking Data report. Each group is `None` when the device
/// does not report it or reports a value outside its logical range.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingSample {
    /// Sensor Timestamp in microseconds (`None` if absent or not
    /// representable in a `u64`).
    pub timestamp: Option<u64>,
    /// Gaze point on the display plane, micrometres from the display's
    /// upper-left corner, +X right, +Y down.
    pub gaze_point: Option<[f64; 2]>,
    /// Left eye position, micrometres, display frame (+Z towards the user).
    pub left_eye: Option<[f64; 3]>,
    /// Right eye position, micrometres, display frame (+Z towards the user).
    pub right_eye: Option<[f64; 3]>,
    /// Head position, micrometres, display frame.
    pub head_position: Option<[f64; 3]>,
    /// Head Direction Point given as Position X/Y/Z, micrometres, display frame.
    pub head_direction_point: Option<[f64; 3]>,
    /// Rotation about the X, Y and Z axes, degrees when the device declares
    /// a rotation unit, otherwise its value with the unit exponent applied.
    pub head_rotation: Option<[f64; 3]>,
}

impl EyeTrackerLayout {
    /// Parses `descriptor` and locates the Tracking Data fields.
    ///
    /// The report used is the input report of the first field that maps to
    /// a Tracking Data value (Sensor Timestamp to Rotation about Z Axis). Position X/Y/Z go to the
    /// group of their innermost collection (Gaze Point, Left/Right Eye
    /// Position, Head Position, Head Direction Point). Constant items are
    /// kept, since Microsoft's reference descriptor marks its positions
    /// Constant; array items are skipped as they hold usage indices.
    pub fn from_descriptor(descriptor: &[u8]) -> Result<Self, HidError> {
        use usages::*;
        let parsed = ReportDescriptor::parse(descriptor)?;
        let mut layout = Self {
            report_id: 0,
            uses_report_ids: parsed.uses_report_ids,
            payload_len: 0,
            timestamp: Vec::new(),
            gaze_point: [None; 2],
            left_eye: [None; 3],
            right_eye: [None; 3],
            head_position: [None; 3],
            head_direction_point: [None; 3],
            head_rotation: [None; 3],
        };
        let (mut report, mut timestamp_bits) = (None, 0);
        for field in parsed.fields.iter().filter(|f| f.is_variable()) {
            let parent = field
                .collection_path
                .last()
                .filter(|u| u.page == EYE_HEAD_TRACKERS_PAGE);
            for index in 0..field.count {
                let Some(Usage { page, id }) = field.usage(index) else {
                    break;
                };
                if page != EYE_HEAD_TRACKERS_PAGE {
                    continue;
                }
                // The first field that is used fixes the report.
                let mut same_report = || *report.get_or_insert(field.report_id) == field.report_id;
                let slot = Slot::new(field, index);
                let (group, axis): (&mut [Option<Slot>], u16) = match (id, parent.map(|u| u.id)) {
                    (id, _) if !(SENSOR_TIMESTAMP..=ROTATION_ABOUT_Z_AXIS).contains(&id) => {
                        continue;
                    }
                    (SENSOR_TIMESTAMP, _) => {
                        if same_report() && timestamp_bits + slot.bit_size <= 64 {
                            timestamp_bits += slot.bit_size;
                            layout.timestamp.push(slot);
                        }
                        continue;
                    }
                    (ROTATION_ABOUT_X_AXIS..=ROTATION_ABOUT_Z_AXIS, _) => {
                        (&mut layout.head_rotation, id - ROTATION_ABOUT_X_AXIS)
                    }
                    (_, Some(GAZE_POINT)) => (&mut layout.gaze_point, id - POSITION_X),
                    (_, Some(LEFT_EYE_POSITION)) => (&mut layout.left_eye, id - POSITION_X),
                    (_, Some(RIGHT_EYE_POSITION)) => (&mut layout.right_eye, id - POSITION_X),
                    (_, Some(HEAD_POSITION)) => (&mut layout.head_position, id - POSITION_X),
                    (_, Some(HEAD_DIRECTION_POINT)) => {
                        (&mut layout.head_direction_point, id - POSITION_X)
                    }
                    _ => continue,
                };
                if let Some(place) = group.get_mut(usize::from(axis))
                    && same_report()
                {
                    place.get_or_insert(slot);
                }
            }
        }
        layout.report_id = report.ok_or(HidError::NoTrackingData)?;
        layout.payload_len = parsed.input_report_len(layout.report_id).unwrap_or(0);
        Ok(layout)
    }

    /// The Tracking Data report id (0 when the device uses no report ids).
    pub fn report_id(&self) -> u8 {
        self.report_id
    }

    /// Length of a full Tracking Data report, report id byte included.
    pub fn report_len(&self) -> usize {
        self.payload_len + usize::from(self.uses_report_ids)
    }

    /// Decodes one raw input report as hidapi's `read` returns it, starting
    /// with the report id byte when the descriptor uses report ids. Reports
    /// with another id give `Ok(None)`.
    pub fn decode(&self, report: &[u8]) -> Result<Option<TrackingSample>, HidError> {
        let payload = match (self.uses_report_ids, report.split_first()) {
            (false, _) => report,
            (true, Some((&id, rest))) if id == self.report_id => rest,
            (true, Some(_)) => return Ok(None),
            (true, None) => &[],
        };
        if payload.len() < self.payload_len || (self.uses_report_ids && report.is_empty()) {
            let (report_id, expected) = (self.report_id, self.report_len());
            return Err(HidError::ReportTooShort {
                report_id,
                expected,
                actual: report.len(),
            });
        }
        let length = |s: &Slot| s.micrometres(payload);
        Ok(Some(TrackingSample {
            timestamp: self.timestamp(payload),
            gaze_point: read(&self.gaze_point, length),
            left_eye: read(&self.left_eye, length),
            right_eye: read(&self.right_eye, length),
            head_position: read(&self.head_position, length),
            head_direction_point: read(&self.head_direction_point, length),
            head_rotation: read(&self.head_rotation, |s| s.degrees(payload)),
        }))
    }

    /// Joins the timestamp fields little-endian (the first holds the least
    /// significant bits) and scales to microseconds in integers, so that a
    /// 64-bit counter keeps every bit.
    fn timestamp(&self, payload: &[u8]) -> Option<u64> {
        let first = self.timestamp.first()?;
        let (mut raw, mut shift) = (0u64, 0);
        for slot in &self.timestamp {
            slot.logical(payload)?;
            raw |= slot.bits(payload).checked_shl(shift).unwrap_or(0);
            shift += slot.bit_size;
        }
        let seconds = first.unit & 0xF != 0 && first.unit >> 4 == 0x100;
        let exp = i32::from(first.exponent) + if seconds { 6 } else { 0 };
        match u32::try_from(exp) {
            Ok(up) => 10u64.checked_pow(up).and_then(|p| raw.checked_mul(p)),
            Err(_) => Some(10u64.checked_pow(exp.unsigned_abs()).map_or(0, |p| raw / p)),
        }
    }
}

impl TrackingSample {
    /// Unit vector from the eyes to the gaze point in the display frame of
    /// the module docs: +X right, +Y down, +Z from the display towards the
    /// user, display plane at Z = 0.
    ///
    /// The origin is the mean of the eye positions present and the target
    /// the gaze point at Z = 0, so a user in front of the display looks
    /// along -Z. `None` without a gaze point or any eye, or when the eye is
    /// on the gaze point.
    pub fn gaze_direction(&self) -> Option<[f64; 3]> {
        let [gx, gy] = self.gaze_point?;
        let eyes = [self.left_eye, self.right_eye];
        let (mut sum, mut n) = ([0.0; 3], 0.0);
        for eye in eyes.iter().flatten() {
            (0..3).for_each(|i| sum[i] += eye[i]);
            n += 1.0;
        }
        if n == 0.0 {
            return None;
        }
        let d = [gx - sum[0] / n, gy - sum[1] / n, -sum[2] / n];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (len.is_finite() && len > 0.0).then(|| d.map(|c| c / len))
    }
}

/// Picks an eye tracker from a HID enumeration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceFilter {
    /// USB vendor id to require, if any.
    pub vendor_id: Option<u16>,
    /// USB product id to require, if any.
    pub product_id: Option<u16>,
}

impl DeviceFilter {
    /// Parses `VID:PID` or just `VID`, in hex with or without `0x`, such as
    /// `2104:0127`.
    pub fn parse(text: &str) -> Result<Self, HidError> {
        let error = |reason| HidError::InvalidDeviceFilter {
            input: text.to_owned(),
            reason,
        };
        let hex = |part: &str, reason| {
            let part = part.trim();
            let digits = part
                .strip_prefix("0x")
                .or(part.strip_prefix("0X"))
                .unwrap_or(part);
            let ok =
                (1..=4).contains(&digits.len()) && digits.bytes().all(|b| b.is_ascii_hexdigit());
            ok.then(|| u16::from_str_radix(digits, 16).ok())
                .flatten()
                .ok_or_else(|| error(reason))
        };
        let mut parts = text.split(':');
        let vendor = hex(
            parts.next().unwrap_or(""),
            "the vendor id is not 1 to 4 hex digits",
        )?;
        let product = parts
            .next()
            .map(|p| hex(p, "the product id is not 1 to 4 hex digits"));
        if parts.next().is_some() {
            return Err(error("it has more than one ':'"));
        }
        Ok(Self {
            vendor_id: Some(vendor),
            product_id: product.transpose()?,
        })
    }

    /// Whether an enumerated top-level collection is the wanted tracker.
    ///
    /// Without ids, any Eye Tracker collection (page 0x12, usage 0x01)
    /// matches. With ids, the ids must match and the collection must be an
    /// Eye Tracker or of unknown usage (hidapi reports 0/0 where its backend
    /// cannot tell), so that the other collections of a composite device,
    /// which hidapi lists separately, are passed over.
    pub fn matches(&self, vendor: u16, product: u16, usage_page: u16, usage: u16) -> bool {
        let eye_tracker = usage_page == EYE_HEAD_TRACKERS_PAGE && usage == usages::EYE_TRACKER;
        if self.vendor_id.is_none() && self.product_id.is_none() {
            return eye_tracker;
        }
        self.vendor_id.is_none_or(|v| v == vendor)
            && self.product_id.is_none_or(|p| p == product)
            && (eye_tracker || (usage_page, usage) == (0, 0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An eye tracker in the layout of Microsoft's reference descriptor.
    #[rustfmt::skip]
    const DESCRIPTOR: &[u8] = &[
        0x05, 0x12,                   // Usage Page (Eye and Head Trackers)
        0x09, 0x01,                   // Usage (Eye Tracker)
        0xA1, 0x01,                   // Collection (Application)
        0x09, 0x10,                   //   Usage (Tracking Data)
        0xA1, 0x02,                   //   Collection (Logical)
        0x85, 0x10,                   //     Report ID (0x10)
        0x15, 0x00,                   //     Logical Minimum (0)
        0x26, 0xFF, 0x00,             //     Logical Maximum (255)
        0x75, 0x08,                   //     Report Size (8)
        0x95, 0x08,                   //     Report Count (8): a 64-bit timestamp
        0x66, 0x01, 0x10,             //     Unit (SI Linear, seconds)
        0x55, 0x0A,                   //     Unit Exponent (-6): microseconds
        0x09, 0x20,                   //     Usage (Sensor Timestamp)
        0x81, 0x02,                   //     Input (Data, Variable, Absolute)
        0x17, 0x80, 0x7B, 0xE1, 0xFF, //     Logical Minimum (-2000000)
        0x27, 0x80, 0x84, 0x1E, 0x00, //     Logical Maximum (2000000)
        0x75, 0x20,                   //     Report Size (32)
        0x65, 0x11,                   //     Unit (SI Linear, centimetres)
        0x55, 0x0C,                   //     Unit Exponent (-4): micrometres
        0x09, 0x24,                   //     Usage (Gaze Point)
        0xA1, 0x00,                   //     Collection (Physical)
        0x95, 0x02,                   //       Report Count (2)
        0x09, 0x21, 0x09, 0x22,       //       Usage (Position X), Usage (Position Y)
        0x81, 0x02,                   //       Input (Data, Variable, Absolute)
        0xC0,                         //     End Collection
        0x09, 0x25,                   //     Usage (Left Eye Position)
        0xA1, 0x00,                   //     Collection (Physical)
        0x95, 0x03,                   //       Report Count (3)
        0x09, 0x21, 0x09, 0x22, 0x09, 0x23, // Usage (Position X, Y, Z)
        0x81, 0x03,                   //       Input (Constant, Variable), as the reference does
        0xC0,                         //     End Collection
        0x09, 0x26,                   //     Usage (Right Eye Position)
        0xA1, 0x00,                   //     Collection (Physical)
        0x19, 0x21, 0x29, 0x23,       //       Usage Minimum (X), Usage Maximum (Z)
        0x81, 0x02,                   //       Input (Data, Variable, Absolute)
        0xC0,                         //     End Collection
        0x09, 0x27,                   //     Usage (Head Position)
        0xA1, 0x00,                   //     Collection (Physical)
        0x09, 0x21, 0x09, 0x22, 0x09, 0x23, // Usage (Position X, Y, Z)
        0x81, 0x02,                   //       Input (Data, Variable, Absolute)
        0xC0,                         //     End Collection
        0xC0,                         //   End Collection
        0x09, 0x11,                   //   Usage (Capabilities)
        0xA1, 0x02,                   //   Collection (Logical)
        0x85, 0x11,                   //     Report ID (0x11)
        0x75, 0x08, 0x95, 0x01,       //     Report Size (8), Report Count (1)
        0x15, 0x00, 0x25, 0x01,       //     Logical Minimum (0), Logical Maximum (1)
        0x0A, 0x00, 0x01,             //     Usage (Tracker Quality)
        0xB1, 0x02,                   //     Feature (Data, Variable, Absolute)
        0xC0,                         //   End Collection
        0xC0,                         // End Collection
    ];

    /// A Tracking Data report for `DESCRIPTOR`, little-endian fields.
    #[rustfmt::skip]
    const REPORT: &[u8] = &[
        0x10,                                           // Report ID
        0xAB, 0x89, 0x67, 0x45, 0x23, 0x01, 0x00, 0x00, // timestamp 0x0123_4567_89AB us
        0x90, 0xD0, 0x03, 0x00, 0xE0, 0x22, 0x02, 0x00, // gaze 250000, 140000
        0x00, 0x83, 0xFF, 0xFF, 0x10, 0x27, 0x00, 0x00, // left eye -32000, 10000,
        0xC0, 0x27, 0x09, 0x00,                         //   600000
        0x18, 0x79, 0x00, 0x00, 0x04, 0x29, 0x00, 0x00, // right eye 31000, 10500,
        0xA8, 0x2B, 0x09, 0x00,                         //   601000
        0x0C, 0xFE, 0xFF, 0xFF, 0xE0, 0x2E, 0x00, 0x00, // head -500, 12000,
        0x10, 0xEB, 0x09, 0x00,                         //   650000
    ];

    /// No report ids, extended usages under another page, 12-bit signed
    /// gaze fields without units, a skipped long item and Push/Pop.
    #[rustfmt::skip]
    const SMALL: &[u8] = &[
        0x05, 0x01,                   // Usage Page (Generic Desktop)
        0x0B, 0x01, 0x00, 0x12, 0x00, // Usage (0x12:0x01 Eye Tracker), extended
        0xA1, 0x01,                   // Collection (Application)
        0xFE, 0x02, 0x10, 0xAA, 0xBB, //   long item, skipped
        0x16, 0x00, 0xF8,             //   Logical Minimum (-2048)
        0x26, 0xFF, 0x07,             //   Logical Maximum (2047)
        0xA4,                         //   Push
        0x75, 0x20,                   //     Report Size (32), discarded by Pop
        0xB4,                         //   Pop
        0x75, 0x0C, 0x95, 0x02,       //   Report Size (12), Report Count (2)
        0x0B, 0x24, 0x00, 0x12, 0x00, //   Usage (0x12:0x24 Gaze Point), extended
        0xA1, 0x00,                   //   Collection (Physical)
        0x0B, 0x21, 0x00, 0x12, 0x00, //     Usage (0x12:0x21 Position X)
        0x0B, 0x22, 0x00, 0x12, 0x00, //     Usage (0x12:0x22 Position Y)
        0x81, 0x02,                   //     Input (Data, Variable, Absolute)
        0xC0,                         //   End Collection
        0xC0,                         // End Collection
    ];

    use HidError::*;

    fn parse_err(bytes: &[u8]) -> HidError {
        ReportDescriptor::parse(bytes).unwrap_err()
    }

    #[test]
    fn parses_fields_offsets_and_paths() {
        let parsed = ReportDescriptor::parse(DESCRIPTOR).unwrap();
        assert!(parsed.uses_report_ids);
        assert_eq!(parsed.fields.len(), 5);
        let gaze = &parsed.fields[1];
        assert_eq!(
            (gaze.report_id, gaze.bit_offset, gaze.bit_size, gaze.count),
            (0x10, 64, 32, 2)
        );
        assert_eq!(
            (gaze.logical_min, gaze.logical_max),
            (-2_000_000, 2_000_000)
        );
        assert_eq!((gaze.unit, gaze.unit_exponent), (0x11, -4));
        assert!(gaze.is_signed() && gaze.is_variable() && !gaze.is_constant());
        let page = |id| Usage { page: 0x12, id };
        assert_eq!(gaze.collection_path, [page(0x01), page(0x10), page(0x24)]);
        assert_eq!(gaze.usage(1), Some(page(0x22)));
        assert_eq!(parsed.fields[3].usage(2), Some(page(0x23)));
        assert!(parsed.fields[2].is_constant());
        assert!(!parsed.fields[0].is_signed());
        assert_eq!(parsed.fields[0].logical_max, 255);
        assert_eq!(parsed.input_report_len(0x10), Some(52));
        assert_eq!(parsed.input_report_len(0x11), None);
    }

    #[test]
    fn decodes_recorded_report() {
        let layout = EyeTrackerLayout::from_descriptor(DESCRIPTOR).unwrap();
        assert_eq!((layout.report_id(), layout.report_len()), (0x10, 53));
        let sample = layout.decode(REPORT).unwrap().unwrap();
        let expected = TrackingSample {
            timestamp: Some(0x0123_4567_89AB),
            gaze_point: Some([250_000.0, 140_000.0]),
            left_eye: Some([-32_000.0, 10_000.0, 600_000.0]),
            right_eye: Some([31_000.0, 10_500.0, 601_000.0]),
            head_position: Some([-500.0, 12_000.0, 650_000.0]),
            head_direction_point: None,
            head_rotation: None,
        };
        assert_eq!(sample, expected);
    }

    #[test]
    fn out_of_range_value_means_no_data() {
        let layout = EyeTrackerLayout::from_descriptor(DESCRIPTOR).unwrap();
        let mut report = REPORT.to_vec();
        report[29..33].copy_from_slice(&i32::MIN.to_le_bytes());
        let sample = layout.decode(&report).unwrap().unwrap();
        assert_eq!(sample.right_eye, None);
        assert_eq!(sample.left_eye, Some([-32_000.0, 10_000.0, 600_000.0]));
    }

    #[test]
    fn signed_12_bit_fields_sign_extend() {
        let layout = EyeTrackerLayout::from_descriptor(SMALL).unwrap();
        assert_eq!((layout.report_id(), layout.report_len()), (0, 3));
        // X = -5 (0xFFB) in bits 0..12, Y = 7 in bits 12..24.
        let sample = layout.decode(&[0xFB, 0x7F, 0x00]).unwrap().unwrap();
        assert_eq!(sample.gaze_point, Some([-5.0, 7.0]));
        assert_eq!((sample.timestamp, sample.gaze_direction()), (None, None));
    }

    #[test]
    fn nanosecond_timestamp_and_rotation_in_degrees() {
        #[rustfmt::skip]
        let descriptor = [
            0x05, 0x12, 0x09, 0x01, 0xA1, 0x01, // Eye Tracker application collection
            0x75, 0x20, 0x95, 0x01,             //   Report Size (32), Report Count (1)
            0x66, 0x01, 0x10, 0x55, 0xF7,       //   Unit (seconds), Unit Exponent (-9, as a byte)
            0x09, 0x20, 0x81, 0x02,             //   Usage (Sensor Timestamp), Input
            0x16, 0x00, 0x80, 0x26, 0xFF, 0x7F, //   Logical Minimum (-32768), Maximum (32767)
            0x75, 0x10, 0x95, 0x03,             //   Report Size (16), Report Count (3)
            0x65, 0x14, 0x55, 0x0E,             //   Unit (English Rotation, degrees), Exponent (-2)
            0x09, 0x28, 0xA1, 0x00,             //   Usage (Head Direction Point), Physical
            0x19, 0x29, 0x29, 0x2B, 0x81, 0x02, //     Usage (Rotation about X..Z), Input
            0xC0, 0xC0,                         //   End Collection, End Collection
        ];
        let layout = EyeTrackerLayout::from_descriptor(&descriptor).unwrap();
        // 123456789 ns, then 45.00, -90.00 and 0.00 degrees.
        let report = [0x15, 0xCD, 0x5B, 0x07, 0x94, 0x11, 0xD8, 0xDC, 0x00, 0x00];
        let sample = layout.decode(&report).unwrap().unwrap();
        assert_eq!(sample.timestamp, Some(123_456));
        assert_eq!(sample.head_rotation, Some([45.0, -90.0, 0.0]));
    }

    #[test]
    fn other_report_ids_are_skipped() {
        let layout = EyeTrackerLayout::from_descriptor(DESCRIPTOR).unwrap();
        assert_eq!(layout.decode(&[0x11, 0x01]), Ok(None));
    }

    #[test]
    fn short_reports_and_descriptors_are_errors() {
        let layout = EyeTrackerLayout::from_descriptor(DESCRIPTOR).unwrap();
        let short = ReportTooShort {
            report_id: 0x10,
            expected: 53,
            actual: 40,
        };
        assert_eq!(layout.decode(&REPORT[..40]), Err(short));
        assert!(matches!(
            layout.decode(&[]),
            Err(ReportTooShort { actual: 0, .. })
        ));
        assert_eq!(
            parse_err(&[0x05]),
            Truncated {
                offset: 0,
                needed: 1,
                available: 0
            }
        );
        let four = parse_err(&[0x05, 0x12, 0x27, 0x00]);
        assert_eq!(
            four,
            Truncated {
                offset: 2,
                needed: 4,
                available: 1
            }
        );
        assert!(four.to_string().contains("byte offset 2 needs 4"));
        let long = parse_err(&[0xFE, 0x05, 0x00, 0x01]);
        assert_eq!(
            long,
            Truncated {
                offset: 0,
                needed: 7,
                available: 3
            }
        );
    }

    #[test]
    fn descriptor_errors() {
        #[rustfmt::skip]
        let mouse = [0x05, 0x01, 0x09, 0x02, 0xA1, 0x01, 0x75, 0x08, 0x95, 0x02,
                     0x09, 0x30, 0x09, 0x31, 0x81, 0x06, 0xC0];
        assert_eq!(
            EyeTrackerLayout::from_descriptor(&mouse),
            Err(NoTrackingData)
        );
        assert_eq!(parse_err(&[0xC0]), UnbalancedCollection { offset: 0 });
        assert_eq!(parse_err(&[0xA1, 0x01]), UnclosedCollection { open: 1 });
        assert_eq!(parse_err(&[0xA4, 0xB4, 0xB4]), PopWithoutPush { offset: 2 });
        assert_eq!(
            parse_err(&[0x75, 0x21]),
            ReportSizeTooLarge {
                offset: 0,
                bits: 33
            }
        );
        assert_eq!(
            parse_err(&[0x85, 0x00]),
            InvalidReportId { offset: 0, id: 0 }
        );
        let too_long = ReportTooLong {
            offset: 5,
            kind: "input",
            report_id: 0,
            bytes: 4100,
        };
        assert_eq!(
            parse_err(&[0x75, 0x20, 0x96, 0x01, 0x04, 0x81, 0x02]),
            too_long
        );
        let deep = parse_err(&[0xA1, 0x00].repeat(40));
        assert_eq!(
            deep,
            TooDeep {
                offset: 64,
                item: "Collection",
                max: 32
            }
        );
    }

    #[test]
    fn gaze_direction_points_at_the_display() {
        let mut sample = TrackingSample {
            timestamp: None,
            gaze_point: Some([0.0, 0.0]),
            left_eye: Some([0.0, 0.0, 600_000.0]),
            right_eye: None,
            head_position: None,
            head_direction_point: None,
            head_rotation: None,
        };
        assert_eq!(sample.gaze_direction(), Some([0.0, 0.0, -1.0]));
        sample.left_eye = Some([-32_000.0, 0.0, 600_000.0]);
        sample.right_eye = Some([32_000.0, 0.0, 600_000.0]);
        assert_eq!(sample.gaze_direction(), Some([0.0, 0.0, -1.0]));
        sample.gaze_point = Some([300_000.0, 0.0]);
        let [x, _, z] = sample.gaze_direction().unwrap();
        assert!(x > 0.0 && z < 0.0);
        (sample.left_eye, sample.right_eye) = (None, None);
        assert_eq!(sample.gaze_direction(), None);
    }

    #[test]
    fn device_filter_parses_and_matches() {
        let filter = DeviceFilter::parse("2104:0127").unwrap();
        assert_eq!(
            (filter.vendor_id, filter.product_id),
            (Some(0x2104), Some(0x0127))
        );
        assert_eq!(DeviceFilter::parse("0x2104").unwrap().product_id, None);
        assert_eq!(
            DeviceFilter::parse("ABCD:ef01").unwrap().product_id,
            Some(0xEF01)
        );
        for bad in [
            "",
            ":",
            "2104:",
            "12345:1",
            "21g4:0127",
            "2104:0127:1",
            "-1:2",
            "0x",
        ] {
            let err = DeviceFilter::parse(bad).unwrap_err();
            assert!(matches!(err, InvalidDeviceFilter { .. }), "{bad}");
            assert!(err.to_string().contains("VID:PID"));
        }
        assert!(filter.matches(0x2104, 0x0127, 0x12, 0x01));
        assert!(filter.matches(0x2104, 0x0127, 0, 0));
        assert!(!filter.matches(0x2104, 0x0127, 0x01, 0x06));
        assert!(!filter.matches(0x2104, 0x0128, 0x12, 0x01));
        let any = DeviceFilter::default();
        assert!(any.matches(0x1234, 0x5678, 0x12, 0x01));
        assert!(!any.matches(0x1234, 0x5678, 0x12, 0x02));
    }

    #[test]
    fn never_panics_on_prefixes_or_noise() {
        let layout = EyeTrackerLayout::from_descriptor(DESCRIPTOR).unwrap();
        for bytes in [DESCRIPTOR, SMALL, REPORT] {
            for end in 0..=bytes.len() {
                let _ = EyeTrackerLayout::from_descriptor(&bytes[..end]);
                let _ = layout.decode(&bytes[..end]);
            }
        }
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for round in 0..4000 {
            let len = (next() % 96) as usize;
            let mut bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            if round % 2 == 0 {
                // Half the inputs start like a real descriptor to get deeper.
                let keep = next() as usize % DESCRIPTOR.len();
                bytes.splice(0..0, DESCRIPTOR[..keep].iter().copied());
            }
            if let Ok(found) = EyeTrackerLayout::from_descriptor(&bytes) {
                let _ = (found.decode(&bytes), found.decode(REPORT));
            }
            let _ = layout.decode(&bytes);
            let _ = DeviceFilter::parse(&String::from_utf8_lossy(&bytes));
        }
    }
}
