//! RIHS01 type-description hashes (REP 2011), which ROS 2 Jazzy stores with every bag topic: SHA-256 of the
//! JSON form of the type description (the type, then every type it references, sorted by name), with the
//! field type ids of `type_description_interfaces/msg/FieldType`. No Rust crate computes them.

use aeris_msgs::msgdef::{ArrayKind, BaseType, MsgDef, Primitive};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HashError {
    #[error("type {0} is not among the known message definitions")]
    UnknownType(String),
}

/// `type_description_interfaces/msg/FieldType` id of a primitive.
fn primitive_id(p: Primitive) -> u8 {
    match p {
        Primitive::Int8 => 2,
        Primitive::UInt8 => 3,
        Primitive::Int16 => 4,
        Primitive::UInt16 => 5,
        Primitive::Int32 => 6,
        Primitive::UInt32 => 7,
        Primitive::Int64 => 8,
        Primitive::UInt64 => 9,
        Primitive::Float32 => 10,
        Primitive::Float64 => 11,
        Primitive::Char => 13,
        Primitive::Bool => 15,
        Primitive::Byte => 16,
        Primitive::String => 17,
    }
}

fn ros_name(package: &str, name: &str) -> String {
    format!("{package}/msg/{name}")
}

/// The JSON of one type as REP 2011 hashes it (Python `json.dumps` separators: ", " and ": ").
fn describe(def: &MsgDef) -> String {
    let fields: Vec<String> = if def.fields.is_empty() {
        // An empty message gets the member every IDL struct must have.
        vec![field_json("structure_needs_at_least_one_member", 3, 0, "")]
    } else {
        def.fields
            .iter()
            .map(|f| {
                let (offset, capacity) = match f.ty.array {
                    ArrayKind::Scalar => (0, 0),
                    ArrayKind::Fixed(n) => (48, n),
                    ArrayKind::Bounded(n) => (96, n),
                    ArrayKind::Unbounded => (144, 0),
                };
                let (id, nested) = match &f.ty.base {
                    BaseType::Primitive(p) => (primitive_id(*p), String::new()),
                    BaseType::Nested { package, name } => (1, ros_name(package, name)),
                };
                field_json(&f.name, offset + id as usize, capacity, &nested)
            })
            .collect()
    };
    format!("{{\"type_name\": \"{}\", \"fields\": [{}]}}", ros_name(&def.package, &def.name), fields.join(", "))
}

fn field_json(name: &str, type_id: usize, capacity: usize, nested: &str) -> String {
    format!(
        "{{\"name\": \"{name}\", \"type\": {{\"type_id\": {type_id}, \"capacity\": {capacity}, \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}"
    )
}

/// `RIHS01_<hex>` of `package/msg/name`, looking definitions up with `lookup`.
pub fn type_hash(
    package: &str,
    name: &str,
    lookup: &dyn Fn(&str, &str) -> Option<MsgDef>,
) -> Result<String, HashError> {
    let top = lookup(package, name).ok_or_else(|| HashError::UnknownType(ros_name(package, name)))?;
    let mut referenced: BTreeMap<String, MsgDef> = BTreeMap::new();
    let mut pending = aeris_msgs::msgdef::nested_types(&top);
    while let Some((p, n)) = pending.pop() {
        let key = ros_name(&p, &n);
        if referenced.contains_key(&key) {
            continue;
        }
        let def = lookup(&p, &n).ok_or_else(|| HashError::UnknownType(key.clone()))?;
        pending.extend(aeris_msgs::msgdef::nested_types(&def));
        referenced.insert(key, def);
    }
    let refs: Vec<String> = referenced.values().map(describe).collect();
    let json = format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        describe(&top),
        refs.join(", ")
    );
    let digest = Sha256::digest(json.as_bytes());
    Ok(format!("RIHS01_{}", digest.iter().map(|b| format!("{b:02x}")).collect::<String>()))
}

/// The hash of one of the AERIS (or bundled standard) message types.
pub fn hash_of<M: aeris_msgs::RosMessage>() -> String {
    type_hash(M::PACKAGE, M::NAME, &aeris_msgs::definition).expect("generated types have their definitions")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_types_hash_as_ros2_jazzy_does() {
        // The values of rosbags 0.11.9's `hash_rihs01` with its ROS2_JAZZY type store (the interop test
        // checks the AERIS types against it too).
        let cases = [
            (hash_of::<aeris_msgs::Time>(), "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"),
            (
                hash_of::<aeris_msgs::Header>(),
                "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
            ),
            (hash_of::<aeris_msgs::Point>(), "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"),
            (hash_of::<aeris_msgs::Clock>(), "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"),
            (
                hash_of::<aeris_msgs::Quaternion>(),
                "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
            ),
            (hash_of::<aeris_msgs::Pose>(), "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa"),
            (
                hash_of::<aeris_msgs::ColorRGBA>(),
                "RIHS01_77a7a5b9ae477306097665106e0413ba74440245b1f3d0c6d6405fe5c7813fe8",
            ),
            (
                hash_of::<aeris_msgs::Marker>(),
                "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0",
            ),
            (
                hash_of::<aeris_msgs::MarkerArray>(),
                "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
            ),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
    }
}
