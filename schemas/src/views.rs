//! Partial views of `gait.v1` messages for readers that need a few of their fields at full
//! speed (the offline analysis reads a recording-hour's 360 000 `ImuCalibrated` in well under
//! a second). prost decodes a view's fields as it decodes the whole message's, with the same
//! checks, and skips the fields a view leaves out as unknown ones (their wire format still
//! checked, not their contents): no string is copied or checked for UTF-8 per sample. The tags are the `.proto` files' (the tests check them against the
//! descriptors and each view against its whole message).
use prost_types::Timestamp;

use crate::foxglove::Vector3;

/// What an analysis needs of a `gait.v1.ImuCalibrated`: its stamp, its frame and the vectors.
#[derive(Clone, PartialEq, prost::Message)]
pub struct ImuSampleView {
    #[prost(message, optional, tag = "1")]
    pub header: Option<HeaderView>,
    #[prost(message, optional, tag = "2")]
    pub acc_mps2: Option<Vector3>,
    #[prost(message, optional, tag = "3")]
    pub gyr_radps: Option<Vector3>,
    #[prost(bool, tag = "4")]
    pub has_mag: bool,
    #[prost(message, optional, tag = "5")]
    pub mag_ut: Option<Vector3>,
}

/// A `gait.v1.Header`'s stamp and frame (its device id and sequence number skipped). The frame
/// is a string, as in the `.proto`: prost decodes a string in place into the reused buffer,
/// where a `bytes` field goes through a new `Bytes` per message (an allocation and a second
/// copy: 4 % of the offline analysis's instructions).
#[derive(Clone, PartialEq, prost::Message)]
pub struct HeaderView {
    #[prost(message, optional, tag = "1")]
    pub stamp: Option<Timestamp>,
    #[prost(string, tag = "4")]
    pub frame_id: String,
}

impl ImuSampleView {
    /// Measurement time (header.stamp) in Unix-epoch nanoseconds, as [`crate::Stamped::stamp_ns`].
    pub fn stamp_ns(&self) -> Option<u64> {
        self.header
            .as_ref()?
            .stamp
            .as_ref()
            .and_then(crate::time::ns_from_timestamp)
    }

    /// Whether the vectors are in body axes (frame `pelvis`) rather than the sensor's.
    pub fn in_body_axes(&self) -> bool {
        self.header.as_ref().is_some_and(|h| h.frame_id == "pelvis")
    }

    /// Empties the view for the next message, keeping the frame's buffer.
    pub fn reset(&mut self) {
        let mut header = self.header.take().unwrap_or_default();
        header.stamp = None;
        header.frame_id.clear();
        *self = ImuSampleView {
            header: Some(header),
            ..Default::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Stamped;
    use crate::v1::{Header, ImuCalibrated};
    use prost::Message;

    fn vector(x: f64) -> Option<Vector3> {
        Some(Vector3 {
            x,
            y: -2.0 * x,
            z: x + 0.5,
        })
    }

    /// Every field of the view has the name and tag of the message's field.
    #[test]
    fn the_views_tags_are_the_messages() {
        let pool = crate::pool().unwrap();
        let message = pool.get_message_by_name("gait.v1.ImuCalibrated").unwrap();
        for (name, tag) in [
            ("header", 1),
            ("acc_mps2", 2),
            ("gyr_radps", 3),
            ("has_mag", 4),
            ("mag_ut", 5),
        ] {
            assert_eq!(message.get_field_by_name(name).unwrap().number(), tag);
        }
        let header = pool.get_message_by_name("gait.v1.Header").unwrap();
        assert_eq!(header.get_field_by_name("stamp").unwrap().number(), 1);
        assert_eq!(header.get_field_by_name("frame_id").unwrap().number(), 4);
    }

    /// Whole messages of every shape read through the view (reused, as the reader reuses it)
    /// give their own stamp, frame and vectors; the fields it skips change nothing.
    #[test]
    fn the_view_reads_what_the_whole_message_holds() {
        let mut view = ImuSampleView::default();
        let mut cases = Vec::new();
        for i in 0..64u64 {
            let header = (i % 5 != 0).then(|| Header {
                stamp: (i % 7 != 0).then(|| crate::time::timestamp_from_ns(1_700_000_000 + i)),
                seq: i * 3,
                device_id: if i % 2 == 0 {
                    "lb01".into()
                } else {
                    String::new()
                },
                frame_id: ["", "imu", "pelvis", "pelvis2"][(i % 4) as usize].into(),
            });
            cases.push(ImuCalibrated {
                header,
                acc_mps2: (i % 3 != 0).then(|| vector(i as f64)).flatten(),
                gyr_radps: vector(-(i as f64) * 0.01),
                has_mag: i % 2 == 1,
                mag_ut: (i % 4 == 1).then(|| vector(40.0)).flatten(),
                has_temperature: i % 3 == 1,
                temperature_c: 31.5,
                calibration_id: "cal-7".into(),
                source_seq: i,
                flags: (i % 4) as u32,
            });
        }
        for whole in &cases {
            let bytes = whole.encode_to_vec();
            view.reset();
            view.merge(bytes.as_slice()).unwrap();
            assert_eq!(view.stamp_ns(), whole.stamp_ns());
            assert_eq!(
                view.in_body_axes(),
                whole
                    .header
                    .as_ref()
                    .is_some_and(|h| h.frame_id == "pelvis")
            );
            assert_eq!(view.acc_mps2, whole.acc_mps2);
            assert_eq!(view.gyr_radps, whole.gyr_radps);
            assert_eq!(view.has_mag, whole.has_mag);
            assert_eq!(view.mag_ut, whole.mag_ut);
        }
        // What is not a message is refused by both.
        for bad in [&[0x0a, 0x05, 0x01][..], &[0xff; 3][..], &[0x12, 0x80][..]] {
            view.reset();
            assert!(ImuCalibrated::decode(bad).is_err());
            assert!(view.merge(bad).is_err(), "{bad:?}");
        }
    }
}
