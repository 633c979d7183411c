//! The `std_msgs` types on the wire, and how an episode id travels inside them.
//!
//! The structs mirror the ROS2 IDL of `std_msgs/msg/Float64MultiArray`,
//! `std_msgs/msg/MultiArrayLayout`, `std_msgs/msg/MultiArrayDimension` and
//! `std_msgs/msg/String` field for field, so their CDR encoding (little-endian plain CDR, as
//! every ROS2 RMW writes it) is the one any ROS2 tool reads. Their DDS type names are
//! `std_msgs::msg::dds_::Float64MultiArray_` and `std_msgs::msg::dds_::String_`.
//!
//! **Episode id convention.** Every numeric message is a `Float64MultiArray` whose first
//! element `data[0]` is the episode id, a whole number below 2^53 (so exact in a `float64`),
//! followed by the payload: `[id, theta_1 .. theta_d]` for parameters, `[id, J]` for a return.
//! The layout has one dimension of size `1 + n` whose label names the fields, e.g.
//! `"episode,theta"`; readers need only `data[0]` and `data[1..]`. JSON messages
//! (`std_msgs/String`) carry the id as the field `"episode"`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// DDS type name of `std_msgs/msg/Float64MultiArray`.
pub const FLOAT64_MULTI_ARRAY_TYPE: &str = "std_msgs::msg::dds_::Float64MultiArray_";
/// DDS type name of `std_msgs/msg/String`.
pub const STRING_TYPE: &str = "std_msgs::msg::dds_::String_";

/// Largest episode id: ids must be exact in a `float64`.
pub const MAX_EPISODE_ID: u64 = (1 << 53) - 1;

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Number of elements along it.
    pub size: u32,
    /// Elements per step of the enclosing dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions, outermost first.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`; always 0 here.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout of `data`.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMessage {
    /// The text (JSON in every `ibo` topic that uses it).
    pub data: String,
}

/// An episode id with its payload, decoded from a [`Float64MultiArray`].
#[derive(Debug, Clone, PartialEq)]
pub struct Framed {
    /// The episode id.
    pub episode: u64,
    /// `data[1..]`.
    pub values: Vec<f64>,
}

impl Float64MultiArray {
    /// `[episode, values..]` with one dimension labelled `label` (e.g. `"episode,theta"`).
    ///
    /// Panics if `episode > MAX_EPISODE_ID` (ids are made by this crate, never by input).
    pub fn framed(episode: u64, values: &[f64], label: &str) -> Self {
        assert!(episode <= MAX_EPISODE_ID, "episode id {episode} is not exact in a float64");
        let size = u32::try_from(values.len() + 1).expect("fewer than 2^32 values");
        let mut data = Vec::with_capacity(values.len() + 1);
        data.push(episode as f64);
        data.extend_from_slice(values);
        let dim = vec![MultiArrayDimension { label: label.to_string(), size, stride: size }];
        Self { layout: MultiArrayLayout { dim, data_offset: 0 }, data }
    }

    /// Splits `data` into the episode id and the payload. `topic` names the topic in errors.
    /// Errors: empty data, a nonzero `data_offset`, or an id that is not a whole number in
    /// `0..=MAX_EPISODE_ID`.
    pub fn unframe(&self, topic: &str) -> Result<Framed> {
        let malformed = |reason: String| Error::Message { topic: topic.to_string(), reason };
        if self.layout.data_offset != 0 {
            return Err(malformed(format!(
                "layout.data_offset is {}; send 0 and put the episode id in data[0]",
                self.layout.data_offset
            )));
        }
        let (&first, rest) = self.data.split_first().ok_or_else(|| {
            malformed("data is empty; data[0] must be the episode id".to_string())
        })?;
        let whole = first.is_finite() && first >= 0.0 && first.fract().abs() < f64::EPSILON;
        if !whole || first > MAX_EPISODE_ID as f64 {
            return Err(malformed(format!(
                "data[0] = {first} is not an episode id (a whole number from 0 to 2^53 - 1)"
            )));
        }
        Ok(Framed { episode: first as u64, values: rest.to_vec() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::serialization::{from_bytes, to_vec};

    /// The CDR bytes of `Float64MultiArray { layout: { dim: [{label: "ab", size: 2,
    /// stride: 2}], data_offset: 0 }, data: [7.0, 0.5] }`, derived by hand from the OMG CDR
    /// rules (little endian, alignment relative to the start of the payload): dim count u32 1;
    /// string length u32 3 (with the NUL) + "ab\0"; pad 1 to 4; size u32 2; stride u32 2;
    /// data_offset u32 0; data count u32 2 at offset 28; pad 4 to 8; two f64.
    #[test]
    fn float64_multi_array_encodes_as_plain_cdr() {
        let message = Float64MultiArray::framed(7, &[0.5], "ab");
        let bytes = to_vec::<_, byteorder::LittleEndian>(&message).unwrap();
        let mut expected = vec![1, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0, 2, 0, 0, 0, 2, 0, 0, 0];
        expected.extend([0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0]);
        expected.extend(7.0f64.to_le_bytes());
        expected.extend(0.5f64.to_le_bytes());
        assert_eq!(bytes, expected);
        let back = from_bytes::<Float64MultiArray, byteorder::LittleEndian>(&bytes).unwrap().0;
        assert_eq!(back, message);
    }

    #[test]
    fn framing_round_trips_and_labels_the_dimension() {
        let message = Float64MultiArray::framed(42, &[1.0, -2.5], "episode,theta");
        assert_eq!(message.data, vec![42.0, 1.0, -2.5]);
        assert_eq!(message.layout.dim[0].size, 3);
        let framed = message.unframe("/t").unwrap();
        assert_eq!(framed, Framed { episode: 42, values: vec![1.0, -2.5] });
        let largest = Float64MultiArray::framed(MAX_EPISODE_ID, &[], "episode");
        assert_eq!(largest.unframe("/t").unwrap().episode, MAX_EPISODE_ID);
    }

    #[test]
    fn bad_episode_ids_are_rejected_with_the_topic_named() {
        for bad in [-1.0, 0.5, f64::NAN, f64::INFINITY, 2f64.powi(53)] {
            let mut message = Float64MultiArray::framed(0, &[1.0], "episode,return");
            message.data[0] = bad;
            let error = message.unframe("/ibo/episode/return").unwrap_err().to_string();
            assert!(error.contains("/ibo/episode/return") && error.contains("episode id"));
        }
        let mut empty = Float64MultiArray::framed(0, &[], "episode");
        empty.data.clear();
        assert!(empty.unframe("/t").unwrap_err().to_string().contains("empty"));
        let mut offset = Float64MultiArray::framed(0, &[], "episode");
        offset.layout.data_offset = 1;
        assert!(offset.unframe("/t").unwrap_err().to_string().contains("data_offset"));
    }

    #[test]
    fn string_message_is_a_cdr_string() {
        let bytes =
            to_vec::<_, byteorder::LittleEndian>(&StringMessage { data: "hi".into() }).unwrap();
        assert_eq!(bytes, vec![3, 0, 0, 0, b'h', b'i', 0]);
    }
}
