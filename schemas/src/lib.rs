//! The `gait.v1` messages exchanged by the nodes, the Foxglove messages we publish, and their
//! protobuf descriptors.
//!
//! Every message knows its fully qualified name ([`prost::Name`]); [`schema_for`] returns the
//! self-contained `FileDescriptorSet` (the message's file and all its imports) that an MCAP
//! schema record or a Foxglove channel needs to decode it without any other file.

pub mod time;
pub mod topics;
pub mod views;

#[allow(clippy::all, missing_docs)]
pub mod gait {
    pub mod v1 {
        include!(concat!(env!("OUT_DIR"), "/gait.v1.rs"));
    }
}

#[allow(clippy::all, missing_docs)]
pub mod foxglove {
    include!(concat!(env!("OUT_DIR"), "/foxglove.rs"));
}

pub use gait::v1;

use std::sync::OnceLock;

use prost::Message;
use prost_reflect::{DescriptorPool, FileDescriptor};

/// The descriptor set of every file in `proto/`, with its imports, as compiled at build time.
pub const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/descriptor_set.bin"));

#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    #[error("unknown message type `{0}` (not a gait.v1 or foxglove schema of this build)")]
    UnknownMessage(String),
    #[error("the embedded descriptor set is invalid: {0}")]
    InvalidDescriptors(String),
}

/// The pool of all messages compiled into this crate.
pub fn pool() -> Result<&'static DescriptorPool, SchemaError> {
    static POOL: OnceLock<Result<DescriptorPool, String>> = OnceLock::new();
    POOL.get_or_init(|| DescriptorPool::decode(DESCRIPTOR_SET).map_err(|e| e.to_string()))
        .as_ref()
        .map_err(|e| SchemaError::InvalidDescriptors(e.clone()))
}

/// Encoded `google.protobuf.FileDescriptorSet` holding the file that defines `full_name`
/// and, before it, every file it imports (transitively), dependencies first.
pub fn schema_for(full_name: &str) -> Result<Vec<u8>, SchemaError> {
    let message = pool()?
        .get_message_by_name(full_name)
        .ok_or_else(|| SchemaError::UnknownMessage(full_name.to_owned()))?;
    let mut ordered: Vec<FileDescriptor> = Vec::new();
    push_with_dependencies(message.parent_file(), &mut ordered);
    let set = prost_types::FileDescriptorSet {
        file: ordered
            .iter()
            .map(|f| f.file_descriptor_proto().clone())
            .collect(),
    };
    Ok(set.encode_to_vec())
}

fn push_with_dependencies(file: FileDescriptor, ordered: &mut Vec<FileDescriptor>) {
    if ordered.iter().any(|f| f.name() == file.name()) {
        return;
    }
    for dependency in file.dependencies() {
        push_with_dependencies(dependency, ordered);
    }
    ordered.push(file);
}

/// Whether `full_name` is a message this build can describe.
pub fn is_known(full_name: &str) -> bool {
    pool().is_ok_and(|p| p.get_message_by_name(full_name).is_some())
}

/// Messages that start with a [`v1::Header`] (field 1), so publishers can stamp sequence numbers.
pub trait Stamped: prost::Message + prost::Name + Default {
    fn header(&self) -> Option<&v1::Header>;
    fn header_mut(&mut self) -> &mut v1::Header;

    /// Measurement time (header.stamp) in Unix-epoch nanoseconds.
    fn stamp_ns(&self) -> Option<u64> {
        self.header()?
            .stamp
            .as_ref()
            .and_then(time::ns_from_timestamp)
    }
}

/// A message a publisher can put on the bus: it is numbered there (`header.seq`, and the device
/// id filled in) when it has a [`v1::Header`]; Foxglove's own messages have none.
pub trait BusMessage: prost::Message + prost::Name + Default {
    /// Sets the per-topic sequence number (and an empty device id); a no-op without a header.
    fn number(&mut self, seq: u64, device: &str);
    /// The sequence number it was given, if it has a header.
    fn seq(&self) -> Option<u64>;
}

macro_rules! stamped {
    ($($t:ty),* $(,)?) => {$(
        impl Stamped for $t {
            fn header(&self) -> Option<&v1::Header> {
                self.header.as_ref()
            }
            fn header_mut(&mut self) -> &mut v1::Header {
                self.header.get_or_insert_with(Default::default)
            }
        }
        impl BusMessage for $t {
            fn number(&mut self, seq: u64, device: &str) {
                let header = self.header_mut();
                header.seq = seq;
                if header.device_id.is_empty() {
                    header.device_id = device.to_owned();
                }
            }
            fn seq(&self) -> Option<u64> {
                self.header().map(|h| h.seq)
            }
        }
    )*};
}

impl BusMessage for foxglove::FrameTransform {
    fn number(&mut self, _seq: u64, _device: &str) {}
    fn seq(&self) -> Option<u64> {
        None
    }
}

impl BusMessage for foxglove::Log {
    fn number(&mut self, _seq: u64, _device: &str) {}
    fn seq(&self) -> Option<u64> {
        None
    }
}

stamped!(
    v1::HeaderOnly,
    v1::ImuRaw,
    v1::ImuCalibrated,
    v1::Calibration,
    v1::NoiseModel,
    v1::Orientation,
    v1::GaitEvent,
    v1::Progress,
    v1::Turn,
    v1::Step,
    v1::Stride,
    v1::WalkingBout,
    v1::NodeStatus,
    v1::DeviceInfo,
);

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Name;
    use prost_reflect::DynamicMessage;

    #[test]
    fn every_message_has_a_self_contained_schema() {
        let names = [
            v1::ImuRaw::full_name(),
            v1::ImuCalibrated::full_name(),
            v1::Calibration::full_name(),
            v1::NoiseModel::full_name(),
            v1::Orientation::full_name(),
            v1::GaitEvent::full_name(),
            v1::Turn::full_name(),
            v1::Step::full_name(),
            v1::Stride::full_name(),
            v1::WalkingBout::full_name(),
            v1::NodeStatus::full_name(),
            v1::DeviceInfo::full_name(),
            foxglove::FrameTransform::full_name(),
            foxglove::Log::full_name(),
        ];
        for name in names {
            let bytes = schema_for(&name).unwrap();
            // A fresh pool built from this set alone must resolve the message: no import missing.
            let alone = DescriptorPool::decode(bytes.as_slice()).unwrap();
            assert!(alone.get_message_by_name(&name).is_some(), "{name}");
        }
    }

    #[test]
    fn imports_come_before_their_users() {
        let set = prost_types::FileDescriptorSet::decode(
            schema_for("foxglove.FrameTransform").unwrap().as_slice(),
        )
        .unwrap();
        let names: Vec<_> = set.file.iter().map(|f| f.name().to_owned()).collect();
        assert_eq!(names.last().unwrap(), "foxglove/FrameTransform.proto");
        assert!(names.contains(&"google/protobuf/timestamp.proto".to_owned()));
        assert!(names.contains(&"foxglove/Vector3.proto".to_owned()));
        assert_eq!(names.len(), 4);
    }

    #[test]
    fn generated_code_and_descriptor_agree() {
        let mut raw = v1::ImuRaw {
            acc_x: -123,
            gyr_z: 4567,
            has_mag: true,
            ..Default::default()
        };
        raw.header_mut().seq = 42;
        let bytes = raw.encode_to_vec();
        let descriptor = pool()
            .unwrap()
            .get_message_by_name("gait.v1.ImuRaw")
            .unwrap();
        let dynamic = DynamicMessage::decode(descriptor, bytes.as_slice()).unwrap();
        assert_eq!(
            dynamic.get_field_by_name("acc_x").unwrap().as_i32(),
            Some(-123)
        );
        assert_eq!(
            dynamic.get_field_by_name("gyr_z").unwrap().as_i32(),
            Some(4567)
        );
        let header = v1::HeaderOnly::decode(bytes.as_slice()).unwrap();
        assert_eq!(header.header.unwrap().seq, 42);
    }

    #[test]
    fn unknown_message_is_an_error() {
        assert!(matches!(
            schema_for("gait.v1.NoSuchThing"),
            Err(SchemaError::UnknownMessage(_))
        ));
        assert!(!is_known("x.Y"));
        assert!(is_known("gait.v1.ImuRaw"));
    }
}
