//! `aeris_msgs`: the AERIS ROS 2 interface package as a Rust crate.
//!
//! The types are generated at build time from `msg/*.msg` (and, for the few standard types ros2-client does
//! not ship, from `ros_std/`), so the `.msg` files that `colcon build` reads are the one source of truth.
//! Besides the types: CDR (de)serialization with the DDS encapsulation header, the rosbag2 `ros2msg` schema
//! text of every type, and the versioned layout of the local observation vector.

pub mod contract;
pub mod layout;
pub mod msgdef;

include!(concat!(env!("OUT_DIR"), "/generated.rs"));

pub use self::aeris_msgs::msg::{
    EpisodeCommit, EpisodeSummary, RecorderStatus, TrainerProgress, UavAction, UavObservation, WorldState,
};
pub use self::builtin_interfaces::msg::Duration;
pub use self::builtin_interfaces::msg::Time;
pub use self::geometry_msgs::msg::Point;
pub use self::geometry_msgs::msg::{Pose, Quaternion, Vector3};
pub use self::rosgraph_msgs::msg::Clock;
pub use self::std_msgs::msg::{ColorRGBA, Header};
pub use self::visualization_msgs::msg::{Marker, MarkerArray};

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

/// What every generated message type knows about itself.
pub trait RosMessage: Serialize + DeserializeOwned + Clone + PartialEq + std::fmt::Debug + Default {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    /// rosbag2's `ros2msg` schema data: the .msg text, then each dependency after a `MSG:` separator.
    const SCHEMA_TEXT: &'static str;
    const FIELD_NAMES: &'static [&'static str];
    const FIELD_TYPES: &'static [&'static str];

    /// `pkg/msg/Type`, the name rosbag2 and `ros2 topic` use.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// `pkg::msg::dds_::Type_`, the name on the DDS wire.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    #[error("CDR payload of {len} bytes is too short for the 4-byte encapsulation header")]
    TooShort { len: usize },
    #[error("unsupported CDR encapsulation {0:02x?} (expected plain CDR, 00 00 or 00 01)")]
    Encapsulation([u8; 2]),
    #[error("malformed {type_name} payload: {source}")]
    Decode {
        type_name: String,
        #[source]
        source: cdr_encoding::Error,
    },
    #[error("{type_name} payload has {extra} bytes after the message")]
    TrailingBytes { type_name: String, extra: usize },
    #[error("cannot encode {type_name}: {source}")]
    Encode {
        type_name: String,
        #[source]
        source: cdr_encoding::Error,
    },
}

/// The encapsulation header ROS 2 writes in front of every little-endian CDR payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Serializes `msg` as ROS 2 does on the wire and in bags: encapsulation header, then little-endian CDR.
pub fn to_cdr<M: RosMessage>(msg: &M) -> Result<Vec<u8>, MsgError> {
    let body = cdr_encoding::to_vec::<M, LittleEndian>(msg)
        .map_err(|source| MsgError::Encode { type_name: M::type_name(), source })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Parses a CDR payload with its encapsulation header (either byte order). Never panics on bad input.
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> Result<M, MsgError> {
    if bytes.len() < 4 {
        return Err(MsgError::TooShort { len: bytes.len() });
    }
    let body = &bytes[4..];
    let decoded = match [bytes[0], bytes[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<M, BigEndian>(body),
        other => return Err(MsgError::Encapsulation(other)),
    };
    let (msg, used) = decoded.map_err(|source| MsgError::Decode { type_name: M::type_name(), source })?;
    // CDR pads the end of a message to 4 bytes at most; anything longer is not this type.
    let extra = body.len() - used;
    if extra > 3 {
        return Err(MsgError::TrailingBytes { type_name: M::type_name(), extra });
    }
    Ok(msg)
}

/// A `/world/state` payload in any layout `WorldState` has had: today's; the one before its trailing
/// `next_global_state` (bags recorded until 2026-12-25), read with it empty; or the one before its
/// `attempt` too (until 2026-12-23), read with `attempt` 0. So older bags stay readable.
pub fn world_state_from_cdr(bytes: &[u8]) -> Result<WorldState, MsgError> {
    let error = match from_cdr::<WorldState>(bytes) {
        Err(error @ MsgError::Decode { .. }) if bytes.len() > 4 => error,
        other => return other,
    };
    // An older layout is today's without its last fields: append what they hold when unset. An empty
    // sequence is its 4-byte length (the `attempt` before it ends 8-aligned); `attempt` comes at its
    // 8-byte alignment.
    let mut without_next = bytes.to_vec();
    without_next.extend_from_slice(&[0; 4]);
    if let Ok(state) = from_cdr::<WorldState>(&without_next) {
        return Ok(state);
    }
    let pad = (8 - (bytes.len() - 4) % 8) % 8;
    let mut without_attempt = bytes.to_vec();
    without_attempt.resize(bytes.len() + pad + 8 + 4, 0);
    from_cdr::<WorldState>(&without_attempt).map_err(|_| error)
}

/// A payload of type `type_name` in today's layout: a `/world/state` of an older layout decoded by
/// [`world_state_from_cdr`] and encoded again, any other payload as it is. For code that hands recorded
/// messages on as today's type (the player).
pub fn in_todays_layout<'a>(type_name: &str, bytes: &'a [u8]) -> Result<std::borrow::Cow<'a, [u8]>, MsgError> {
    if type_name != WorldState::type_name() || from_cdr::<WorldState>(bytes).is_ok() {
        return Ok(std::borrow::Cow::Borrowed(bytes));
    }
    Ok(std::borrow::Cow::Owned(to_cdr(&world_state_from_cdr(bytes)?)?))
}

/// The parsed definition of `package/Name` from the .msg files the types were generated from.
pub fn definition(package: &str, name: &str) -> Option<msgdef::MsgDef> {
    DEFINITIONS
        .iter()
        .find(|(p, n, _)| *p == package && *n == name)
        .and_then(|(p, n, text)| msgdef::parse_msg(p, n, text).ok())
}

impl Time {
    /// Simulation time of a control slot: slot `t` starts at `t * slot_seconds`.
    pub fn from_seconds(seconds: f64) -> Self {
        let whole = seconds.floor();
        let nanosec = ((seconds - whole) * 1e9).round().min(999_999_999.0) as u32;
        Time { sec: whole as i32, nanosec }
    }

    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

/// The frame every AERIS position is expressed in.
pub const WORLD_FRAME: &str = "world";

impl Header {
    pub fn at(stamp: Time) -> Self {
        Header { stamp, frame_id: WORLD_FRAME.to_string() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_ros2_conventions() {
        assert_eq!(UavObservation::type_name(), "aeris_msgs/msg/UavObservation");
        assert_eq!(UavObservation::dds_type_name(), "aeris_msgs::msg::dds_::UavObservation_");
        assert_eq!(Header::type_name(), "std_msgs/msg/Header");
        assert_eq!(Clock::type_name(), "rosgraph_msgs/msg/Clock");
    }

    #[test]
    fn header_cdr_matches_hand_encoding() {
        let h = Header { stamp: Time { sec: 3, nanosec: 5 }, frame_id: "ab".into() };
        let bytes = to_cdr(&h).unwrap();
        // header, sec, nanosec, string length 3 (with NUL), "ab\0"
        let expected = [0, 1, 0, 0, 3, 0, 0, 0, 5, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0];
        assert_eq!(bytes, expected);
        assert_eq!(from_cdr::<Header>(&bytes).unwrap(), h);
    }

    #[test]
    fn big_endian_payloads_decode() {
        let bytes = [0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 5, 0, 0, 0, 1, 0];
        let h: Header = from_cdr(&bytes).unwrap();
        assert_eq!(h.stamp, Time { sec: 3, nanosec: 5 });
        assert_eq!(h.frame_id, "");
    }

    #[test]
    fn action_round_trips_and_rejects_garbage() {
        let a = UavAction {
            header: Header::at(Time::from_seconds(12.5)),
            episode: 2,
            slot: 12,
            uav_id: 1,
            action: vec![0.5, -1.0, 0.0, 0.25, f32::NAN, 1.0],
        };
        let bytes = to_cdr(&a).unwrap();
        let back: UavAction = from_cdr(&bytes).unwrap();
        assert_eq!(back.action[..4], a.action[..4]);
        assert!(back.action[4].is_nan());
        assert!(matches!(from_cdr::<UavAction>(&bytes[..bytes.len() - 6]), Err(MsgError::Decode { .. })));
        assert!(matches!(from_cdr::<UavAction>(&[1, 2]), Err(MsgError::TooShort { .. })));
        assert!(matches!(from_cdr::<UavAction>(&[9, 9, 0, 0, 1]), Err(MsgError::Encapsulation(_))));
        let mut long = bytes.clone();
        long.extend_from_slice(&[0; 16]);
        assert!(matches!(from_cdr::<UavAction>(&long), Err(MsgError::TrailingBytes { .. })));
    }

    #[test]
    fn schema_text_lists_each_dependency_once() {
        let text = UavObservation::SCHEMA_TEXT;
        assert!(text.starts_with("# Local observation"));
        for dep in ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Point"] {
            assert_eq!(text.matches(&format!("MSG: {dep}\n")).count(), 1, "{dep} in\n{text}");
        }
        let separator = format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80));
        assert!(text.contains(&separator));
        // Header comes before the Time it contains.
        assert!(text.find("MSG: std_msgs/Header").unwrap() < text.find("MSG: builtin_interfaces/Time").unwrap());
    }

    #[test]
    fn generated_fields_are_the_msg_files_fields() {
        fn check<M: RosMessage>() {
            let def = definition(M::PACKAGE, M::NAME).expect("definition present");
            let names: Vec<&str> = def.fields.iter().map(|f| f.name.as_str()).collect();
            let types: Vec<String> = def.fields.iter().map(|f| f.ty.to_string()).collect();
            assert_eq!(names, M::FIELD_NAMES);
            assert_eq!(types, M::FIELD_TYPES);
            let text = std::fs::read_to_string(format!(
                "{}/{}/{}.msg",
                env!("CARGO_MANIFEST_DIR"),
                if M::PACKAGE == "aeris_msgs" { "msg".to_string() } else { format!("ros_std/{}/msg", M::PACKAGE) },
                M::NAME
            ))
            .unwrap();
            assert_eq!(def.text, text, "generated from a stale copy of {}", M::NAME);
        }
        check::<UavObservation>();
        check::<UavAction>();
        check::<WorldState>();
        check::<EpisodeSummary>();
        check::<EpisodeCommit>();
        check::<TrainerProgress>();
        check::<RecorderStatus>();
        check::<Header>();
        check::<Time>();
        check::<Point>();
        check::<Clock>();
        check::<Marker>();
        check::<MarkerArray>();
        check::<ColorRGBA>();
        check::<Pose>();
        assert_eq!(UavObservation::LAYOUT_VERSION, layout::LAYOUT_VERSION);
        assert_eq!(UavAction::ACTION_SIZE as usize, layout::ACTION_SIZE);
    }

    proptest::proptest! {
        #[test]
        fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..256)) {
            let _ = from_cdr::<UavObservation>(&bytes);
            let _ = from_cdr::<WorldState>(&bytes);
            let _ = from_cdr::<UavAction>(&bytes);
        }

        #[test]
        fn observation_round_trips(features in proptest::collection::vec(-10.0f32..10.0, 0..64), slot in 0u32..1000) {
            let msg = UavObservation { slot, features, user_ids: vec![1, 4], ..Default::default() };
            let back: UavObservation = from_cdr(&to_cdr(&msg).unwrap()).unwrap();
            proptest::prop_assert_eq!(back, msg);
        }
    }
}
