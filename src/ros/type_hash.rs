//! ROS 2 type descriptions and their RIHS01 type hashes (REP 2011), as rosidl makes them
//! (rosidl_generator_type_description, Jazzy): no DDS here.
//!
//! A type's description is its own fields (an `IndividualTypeDescription`: each field's
//! `FieldType` type id, capacity, string capacity and nested type name) and the individual
//! descriptions of every type it references, directly or not, sorted by name. Its hash is the
//! SHA-256 of the description as rosidl writes it to JSON (default values left out), prefixed
//! `RIHS01_`. Types the project mirrors (src/protocol/msgs.rs) are described from the mirrors, the
//! form the nodes really put on the wire; the others the nodes speak through ros2-client (its
//! /rosout and parameter events, the parameter services, ~/get_type_description) from their
//! .msg/.srv files, copied from the ROS 2 Jazzy packages into src/ros/type_sources/. Those
//! files, and msg/msg/ for dac_msgs, are also the type sources `~/get_type_description` hands
//! out, as rosidl_generator_c embeds them.

use crate::protocol::msgs::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};

/// type_description_interfaces/msg/FieldType.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldType {
    pub type_id: u8,
    pub capacity: u64,
    pub string_capacity: u64,
    pub nested_type_name: String,
}

/// type_description_interfaces/msg/Field.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Field {
    pub name: String,
    #[serde(rename = "type")]
    pub field_type: FieldType,
    pub default_value: String,
}

/// type_description_interfaces/msg/IndividualTypeDescription.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IndividualTypeDescription {
    pub type_name: String,
    pub fields: Vec<Field>,
}

/// type_description_interfaces/msg/TypeDescription.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TypeDescription {
    pub type_description: IndividualTypeDescription,
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}

/// type_description_interfaces/msg/TypeSource.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TypeSource {
    pub type_name: String,
    pub encoding: String,
    pub raw_file_contents: String,
}

/// type_description_interfaces/msg/KeyValue.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

// type_description_interfaces/msg/FieldType's constants: the element types, and the offsets of
// their fixed arrays, bounded and unbounded sequences.
pub const FIELD_TYPE_NESTED_TYPE: u8 = 1;
pub const FIELD_TYPE_STRING: u8 = 17;
pub const FIELD_TYPE_WSTRING: u8 = 18;
pub const FIELD_TYPE_BOUNDED_STRING: u8 = 21;
pub const FIELD_TYPE_BOUNDED_WSTRING: u8 = 22;
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

/// The FieldType id of a .msg primitive (`char` is uint8 and `byte` an octet, as rosidl maps
/// .msg onto IDL).
fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => FIELD_TYPE_STRING,
        "wstring" => FIELD_TYPE_WSTRING,
        _ => return None,
    })
}

/// The FieldType of a field declared with the .msg type `ros_type` (`float32[]`, `string<=8`,
/// `uint8[16]`, `Time[<=1]`, `std_msgs/Header`, `std_msgs/msg/Header`) in `package`.
pub fn field_type(ros_type: &str, package: &str) -> Result<FieldType, String> {
    let bad = |why: &str| format!("type '{ros_type}': {why}");
    let number = |text: &str| text.parse::<u64>().map_err(|_| bad("bad bound"));
    let (element, offset, capacity) =
        match ros_type.strip_suffix(']').and_then(|t| t.rsplit_once('[')) {
            None => (ros_type, 0, 0),
            Some((element, "")) => (element, UNBOUNDED_SEQUENCE, 0),
            Some((element, bound)) => match bound.strip_prefix("<=") {
                Some(n) => (element, BOUNDED_SEQUENCE, number(n)?),
                None => (element, ARRAY, number(bound)?),
            },
        };
    let (id, string_capacity, nested_type_name) = if let Some(id) = primitive_id(element) {
        (id, 0, String::new())
    } else if let Some(n) = element.strip_prefix("string<=") {
        (FIELD_TYPE_BOUNDED_STRING, number(n)?, String::new())
    } else if let Some(n) = element.strip_prefix("wstring<=") {
        (FIELD_TYPE_BOUNDED_WSTRING, number(n)?, String::new())
    } else {
        let parts: Vec<&str> = element.split('/').collect();
        let name = match parts[..] {
            [ty] => format!("{package}/msg/{ty}"),
            [pkg, ty] => format!("{pkg}/msg/{ty}"),
            [pkg, kind, ty] => format!("{pkg}/{kind}/{ty}"),
            _ => return Err(bad("not a type name")),
        };
        if name
            .split('/')
            .any(|p| p.is_empty() || !p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        {
            return Err(bad("not a type name"));
        }
        (FIELD_TYPE_NESTED_TYPE, 0, name)
    };
    Ok(FieldType {
        type_id: id + offset,
        capacity,
        string_capacity,
        nested_type_name,
    })
}

/// The individual description of `type_name` (`pkg/msg/Type`) with `fields` (name, .msg
/// type, default value as rosidl writes it or "").
fn individual(
    type_name: &str,
    fields: &[(String, String, String)],
) -> Result<IndividualTypeDescription, String> {
    let package = type_name.split('/').next().unwrap_or_default();
    let fields = fields
        .iter()
        .map(|(name, ty, default_value)| {
            Ok(Field {
                name: name.clone(),
                field_type: field_type(ty, package)?,
                default_value: default_value.clone(),
            })
        })
        .collect::<Result<Vec<_>, String>>()
        .map_err(|e| format!("{type_name}: {e}"))?;
    Ok(IndividualTypeDescription {
        type_name: type_name.to_string(),
        fields,
    })
}

/// A .msg (or one half of a .srv): its fields (name, type, default), constants and comments
/// left out. A default is written as rosidl's JSON has it: `True`/`False` for booleans, the
/// literal otherwise (the only defaults among the described types are booleans and integers).
pub fn parse_msg(text: &str) -> Result<Vec<(String, String, String)>, String> {
    let mut fields = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| format!("'{line}': no field name"))?;
        let rest = rest.trim();
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let (name, tail) = rest.split_at(name_end);
        let tail = tail.trim();
        if tail.starts_with('=') {
            continue; // a constant
        }
        let default = match tail {
            "" => String::new(),
            "true" | "True" | "1" if ty == "bool" => "True".to_string(),
            "false" | "False" | "0" if ty == "bool" => "False".to_string(),
            other => other.to_string(),
        };
        fields.push((name.to_string(), ty.to_string(), default));
    }
    Ok(fields)
}

/// How rosidl_generator_c embeds a source file: its lines joined by `\n`, the last without one.
fn raw_contents(text: &str) -> String {
    text.lines().collect::<Vec<_>>().join("\n")
}

/// Every type this module can describe, by name: its individual description and its source
/// (encoding, contents; `implicit` and empty for a service's request, response and event).
pub struct Registry {
    types: BTreeMap<String, (IndividualTypeDescription, TypeSource)>,
}

macro_rules! mirrors {
    ($($m:ty),* $(,)?) => {
        vec![$((<$m as RosMessage>::NAME, <$m as RosMessage>::fields())),*]
    };
}

macro_rules! sources {
    ($($name:literal),* $(,)?) => {
        &[$(($name, include_str!(concat!("type_sources/", $name)))),*]
    };
}

/// The .msg and .srv files of the standard types, from the ROS 2 Jazzy packages
/// (src/ros/type_sources/README.md).
const STANDARD_SOURCES: &[(&str, &str)] = sources!(
    "builtin_interfaces/msg/Time.msg",
    "std_msgs/msg/Header.msg",
    "std_msgs/msg/Bool.msg",
    "std_msgs/msg/Float64.msg",
    "std_msgs/msg/Float64MultiArray.msg",
    "std_msgs/msg/MultiArrayLayout.msg",
    "std_msgs/msg/MultiArrayDimension.msg",
    "rosgraph_msgs/msg/Clock.msg",
    "sensor_msgs/msg/JointState.msg",
    "rcl_interfaces/msg/Log.msg",
    "rcl_interfaces/msg/ParameterEvent.msg",
    "rcl_interfaces/msg/Parameter.msg",
    "rcl_interfaces/msg/ParameterValue.msg",
    "rcl_interfaces/msg/ParameterDescriptor.msg",
    "rcl_interfaces/msg/FloatingPointRange.msg",
    "rcl_interfaces/msg/IntegerRange.msg",
    "rcl_interfaces/msg/SetParametersResult.msg",
    "rcl_interfaces/msg/ListParametersResult.msg",
    "rcl_interfaces/srv/GetParameters.srv",
    "rcl_interfaces/srv/GetParameterTypes.srv",
    "rcl_interfaces/srv/SetParameters.srv",
    "rcl_interfaces/srv/SetParametersAtomically.srv",
    "rcl_interfaces/srv/ListParameters.srv",
    "rcl_interfaces/srv/DescribeParameters.srv",
    "service_msgs/msg/ServiceEventInfo.msg",
    "type_description_interfaces/msg/Field.msg",
    "type_description_interfaces/msg/FieldType.msg",
    "type_description_interfaces/msg/IndividualTypeDescription.msg",
    "type_description_interfaces/msg/KeyValue.msg",
    "type_description_interfaces/msg/TypeDescription.msg",
    "type_description_interfaces/msg/TypeSource.msg",
    "type_description_interfaces/srv/GetTypeDescription.srv",
);

/// dac_msgs' .msg files (msg/msg/).
const DAC_SOURCES: &[(&str, &str)] = &[
    (
        "dac_msgs/msg/Action.msg",
        include_str!("../../msg/msg/Action.msg"),
    ),
    (
        "dac_msgs/msg/EnvInfo.msg",
        include_str!("../../msg/msg/EnvInfo.msg"),
    ),
    (
        "dac_msgs/msg/LearnerStats.msg",
        include_str!("../../msg/msg/LearnerStats.msg"),
    ),
    (
        "dac_msgs/msg/Observation.msg",
        include_str!("../../msg/msg/Observation.msg"),
    ),
    (
        "dac_msgs/msg/Reward.msg",
        include_str!("../../msg/msg/Reward.msg"),
    ),
    (
        "dac_msgs/msg/Transition.msg",
        include_str!("../../msg/msg/Transition.msg"),
    ),
];

impl Registry {
    /// The standard types above, the project's mirrors (src/protocol/msgs.rs) and dac_msgs.
    pub fn new() -> Self {
        let mut types = BTreeMap::new();
        let source = |name: &str, encoding: &str, text: &str| TypeSource {
            type_name: name.to_string(),
            encoding: encoding.to_string(),
            raw_file_contents: raw_contents(text),
        };
        for (path, text) in STANDARD_SOURCES.iter().chain(DAC_SOURCES) {
            let (name, encoding) = path.rsplit_once('.').unwrap();
            if encoding == "msg" {
                let fields = parse_msg(text).unwrap_or_else(|e| panic!("{path}: {e}"));
                types.insert(
                    name.to_string(),
                    (
                        individual(name, &fields).unwrap(),
                        source(name, encoding, text),
                    ),
                );
                continue;
            }
            // A service: its request and response, an event message that carries either,
            // and the service type holding the three.
            let lines: Vec<&str> = text.lines().collect();
            let split = lines
                .iter()
                .position(|l| l.trim() == "---")
                .unwrap_or_else(|| panic!("{path}: no ---"));
            let (request, response) = (lines[..split].join("\n"), lines[split + 1..].join("\n"));
            let implicit = |suffix: &str, fields: Vec<(String, String, String)>| {
                let type_name = format!("{name}_{suffix}");
                (
                    type_name.clone(),
                    (
                        individual(&type_name, &fields).unwrap(),
                        source(&type_name, "implicit", ""),
                    ),
                )
            };
            let nested = |field: &str, ty: String| (field.to_string(), ty, String::new());
            types.extend([
                implicit(
                    "Request",
                    parse_msg(&request).unwrap_or_else(|e| panic!("{path}: {e}")),
                ),
                implicit(
                    "Response",
                    parse_msg(&response).unwrap_or_else(|e| panic!("{path}: {e}")),
                ),
                implicit(
                    "Event",
                    vec![
                        nested("info", "service_msgs/msg/ServiceEventInfo".into()),
                        nested("request", format!("{name}_Request[<=1]")),
                        nested("response", format!("{name}_Response[<=1]")),
                    ],
                ),
            ]);
            let fields = ["request_message", "response_message", "event_message"]
                .into_iter()
                .zip(["Request", "Response", "Event"])
                .map(|(field, suffix)| nested(field, format!("{name}_{suffix}")))
                .collect::<Vec<_>>();
            types.insert(
                name.to_string(),
                (
                    individual(name, &fields).unwrap(),
                    source(name, encoding, text),
                ),
            );
        }
        // The mirrored types as the Rust structs have them (their sources stay the files').
        let mirrored = mirrors!(
            Time,
            Header,
            Clock,
            JointState,
            MultiArrayDimension,
            MultiArrayLayout,
            Float64MultiArray,
            Float64,
            Bool,
            Observation,
            Reward,
            Action,
            TransitionMsg,
            EnvInfo,
            LearnerStats,
        );
        for (name, fields) in mirrored {
            let fields: Vec<_> = fields
                .into_iter()
                .map(|(n, t)| (n.to_string(), t, String::new()))
                .collect();
            let description = individual(name, &fields).unwrap();
            let entry = types
                .get_mut(name)
                .unwrap_or_else(|| panic!("{name} has no source"));
            entry.0 = description;
        }
        Self { types }
    }

    /// Every type described, by name.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.types.keys().map(String::as_str)
    }

    /// The full description of `type_name` (`pkg/msg/Type`, `pkg/srv/Type`, or `pkg/Type`
    /// for a message): its own and those of every type it references, sorted by name.
    pub fn describe(&self, type_name: &str) -> Option<TypeDescription> {
        let type_name = full_name(type_name);
        let (top, _) = self.types.get(&type_name)?;
        let mut referenced = BTreeSet::new();
        let mut queue: Vec<&str> = nested_names(top).collect();
        while let Some(name) = queue.pop() {
            if referenced.insert(name.to_string()) {
                queue.extend(nested_names(&self.types.get(name)?.0));
            }
        }
        Some(TypeDescription {
            type_description: top.clone(),
            referenced_type_descriptions: referenced
                .iter()
                .map(|name| self.types[name].0.clone())
                .collect(),
        })
    }

    /// The sources of a full description, as rcl hands them out: the type's own, then those of
    /// its referenced types in order.
    pub fn sources(&self, description: &TypeDescription) -> Vec<TypeSource> {
        std::iter::once(&description.type_description)
            .chain(&description.referenced_type_descriptions)
            .filter_map(|d| {
                self.types
                    .get(&d.type_name)
                    .map(|(_, source)| source.clone())
            })
            .collect()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::new()
    }
}

/// `pkg/Type` as `pkg/msg/Type`; full names as they are.
pub fn full_name(type_name: &str) -> String {
    match type_name.split('/').collect::<Vec<_>>()[..] {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => type_name.to_string(),
    }
}

fn nested_names(d: &IndividualTypeDescription) -> impl Iterator<Item = &str> {
    d.fields
        .iter()
        .map(|f| f.field_type.nested_type_name.as_str())
        .filter(|n| !n.is_empty())
}

/// A string as Python's json.dumps writes it with ensure_ascii.
fn json_string(s: &str, out: &mut String) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            ' '..='~' => out.push(c),
            _ => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{unit:04x}"));
                }
            }
        }
    }
    out.push('"');
}

fn individual_json(d: &IndividualTypeDescription, out: &mut String) {
    out.push_str("{\"type_name\": ");
    json_string(&d.type_name, out);
    out.push_str(", \"fields\": [");
    for (i, f) in d.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(&f.name, out);
        let t = &f.field_type;
        out.push_str(&format!(", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ", t.type_id, t.capacity, t.string_capacity));
        json_string(&t.nested_type_name, out);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// What rosidl hashes: the description as `json.dumps(..., separators=(', ', ': '))` writes
/// it, default values removed.
pub fn hashable_json(d: &TypeDescription) -> String {
    let mut out = String::from("{\"type_description\": ");
    individual_json(&d.type_description, &mut out);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, r) in d.referenced_type_descriptions.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        individual_json(r, &mut out);
    }
    out.push_str("]}");
    out
}

/// The RIHS01 hash of a full description: `RIHS01_` and 64 lowercase hex digits.
pub fn type_hash(d: &TypeDescription) -> String {
    let digest = Sha256::digest(hashable_json(d).as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("RIHS01_{hex}")
}

/// The 32 bytes of a type hash string, as rcl parses it (`RIHS`, version 01, 64 hex digits of
/// either case), or rcl's reason for refusing it.
pub fn parse_type_hash(text: &str) -> Result<[u8; 32], &'static str> {
    let rest = text
        .strip_prefix("RIHS")
        .ok_or("Hash string doesn't start with RIHS.")?;
    let version = rest
        .get(..2)
        .and_then(|v| u8::from_str_radix(v, 16).ok())
        .ok_or("RIHS version is not a 2-digit hex string.")?;
    if version != 1 {
        return Err("Do not know how to parse RIHS version.");
    }
    let hex = rest[2..]
        .strip_prefix('_')
        .filter(|h| h.len() == 64)
        .ok_or("RIHS string is the incorrect size to contain a RIHS01 value.")?;
    let mut value = [0u8; 32];
    for (i, byte) in value.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
            .map_err(|_| "Type hash string value contained non-hexdigit character.")?;
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RIHS01 hashes rosidl generated for ROS 2 Jazzy: the standard types' from the JSON type
    /// descriptions in the Jazzy wheels' share/<package>/<msg|srv>/<Type>.json (std_msgs
    /// 5.3.6, builtin_interfaces, rosgraph_msgs, sensor_msgs 5.3.6, rcl_interfaces,
    /// service_msgs, type_description_interfaces 2.0.3); dac_msgs' from the JSON files
    /// rosidl_generator_type_description wrote when colcon built msg/ against them
    /// (install/share/dac_msgs/msg/<Type>.json). Copied by hand: a change to msg/ changes
    /// these, and the new values must come from rosidl again.
    const GOLDEN: &[(&str, &str)] = &[
        // dac_msgs: .deps/ros_ws/install/share/dac_msgs/msg/<Type>.json of a colcon build of msg/.
        (
            "dac_msgs/msg/Action",
            "RIHS01_5769e812000de0d7c3de73ef196a69aae2e1226fe47aac17fdf2db7c11c58b25",
        ),
        (
            "dac_msgs/msg/EnvInfo",
            "RIHS01_7ae82f8a9e3a2dc59c344ad68cb2c49ef1dd4203c34690c85b06748ae04aee83",
        ),
        (
            "dac_msgs/msg/LearnerStats",
            "RIHS01_f8044a20fe1d208bcdddf41cf0ea60897bf588d80d5936afe5c307f2e62d81f4",
        ),
        (
            "dac_msgs/msg/Observation",
            "RIHS01_cd5c8c1252507cb37402494d83115edd9834b1af5cd9064c4296403211a0cdbf",
        ),
        (
            "dac_msgs/msg/Reward",
            "RIHS01_f1d06fa014fc6c63344c55f837db19b84e2d527728efdfc33935a5198dae6f09",
        ),
        (
            "dac_msgs/msg/Transition",
            "RIHS01_a99e5f98058536a6d5c2a978467b15e05e02dd36783683821247d0e0b11a75ac",
        ),
        // The standard messages the nodes speak (wheels' share/<package>/msg/<Type>.json).
        (
            "std_msgs/msg/Header",
            "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            "builtin_interfaces/msg/Time",
            "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
        ),
        (
            "rosgraph_msgs/msg/Clock",
            "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
        ),
        (
            "sensor_msgs/msg/JointState",
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
        ),
        (
            "std_msgs/msg/Float64",
            "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
        ),
        (
            "std_msgs/msg/Bool",
            "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
        ),
        (
            "std_msgs/msg/Float64MultiArray",
            "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
        ),
        (
            "std_msgs/msg/MultiArrayLayout",
            "RIHS01_4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6",
        ),
        (
            "std_msgs/msg/MultiArrayDimension",
            "RIHS01_5e773a60a4c7fc8a54985f307c7837aa2994252a126c301957a24e31282c9cbe",
        ),
        // What ros2-client speaks for the nodes: /rosout, parameter events, the parameter
        // services, ~/get_type_description (and the services' implicit request, response and
        // event messages, from the same files' type_hashes lists).
        (
            "rcl_interfaces/msg/Log",
            "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
        ),
        (
            "rcl_interfaces/msg/ParameterEvent",
            "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
        ),
        (
            "rcl_interfaces/msg/Parameter",
            "RIHS01_ddfe6442cffc462317adb5c92536a7b6dd55858c5c3e1e328165a6b73c2831af",
        ),
        (
            "rcl_interfaces/msg/ParameterValue",
            "RIHS01_115fc089a387e23c7ecd3525c9189c379109119d6ab82e8dfbde0fdf6a7f9b68",
        ),
        (
            "rcl_interfaces/msg/ParameterDescriptor",
            "RIHS01_52175dbfda6c51153101d33d2a9da05743f66f02d5ab2ca9ec4709b46b73d704",
        ),
        (
            "rcl_interfaces/msg/FloatingPointRange",
            "RIHS01_e6af23a23c177fee5f3075c8b1e435162a9b63c863d78c06017460b49684262d",
        ),
        (
            "rcl_interfaces/msg/IntegerRange",
            "RIHS01_f7b7fdc0f65f07702e099218e13288c3963bcb9345bde78b560e6cd19800fc5a",
        ),
        (
            "rcl_interfaces/msg/SetParametersResult",
            "RIHS01_cfcc0fb0371ee5159b403960ef4300f8f9d2f1fd6117c8666b7f9654d528a9b1",
        ),
        (
            "rcl_interfaces/msg/ListParametersResult",
            "RIHS01_237ae3428413dcbcfb452b510c42355f3a2b021dc091afa3e18526d57022f1cd",
        ),
        (
            "rcl_interfaces/srv/GetParameters",
            "RIHS01_bf9803d5c74cf989a5de3e0c2e99444599a627c7ff75f97b8c05b01003675cbc",
        ),
        (
            "rcl_interfaces/srv/GetParameterTypes",
            "RIHS01_da199c878688b3e530bdfe3ca8f74cb9fa0c303101e980a9e8f260e25e1c80ca",
        ),
        (
            "rcl_interfaces/srv/SetParameters",
            "RIHS01_56eed9a67e169f9cb6c1f987bc88f868c14a8fc9f743a263bc734c154015d7e0",
        ),
        (
            "rcl_interfaces/srv/SetParametersAtomically",
            "RIHS01_0e192ef259c07fc3c07a13191d27002222e65e00ccec653ca05e856f79285fcd",
        ),
        (
            "rcl_interfaces/srv/ListParameters",
            "RIHS01_3e6062bfbb27bfb8730d4cef2558221f51a11646d78e7bb30a1e83afac3aad9d",
        ),
        (
            "rcl_interfaces/srv/DescribeParameters",
            "RIHS01_845b484d71eb0673dae682f2e3ba3c4851a65a3dcfb97bddd82c5b57e91e4cff",
        ),
        (
            "service_msgs/msg/ServiceEventInfo",
            "RIHS01_41bcbbe07a75c9b52bc96bfd5c24d7f0fc0a08c0cb7921b3373c5732345a6f45",
        ),
        (
            "type_description_interfaces/msg/Field",
            "RIHS01_c0b01379cd4226281285ccaf6be46653968f855f7c5e41614ff5d7a854efef7c",
        ),
        (
            "type_description_interfaces/msg/FieldType",
            "RIHS01_a70b6dd919645a03a3586f7f821defbc886ea3e531a1d95cc0f380a3973ccaa6",
        ),
        (
            "type_description_interfaces/msg/IndividualTypeDescription",
            "RIHS01_55c827d86c3c141bdd318fe6c22e11190e4d3b37c8f4f9751a084aa05ce96560",
        ),
        (
            "type_description_interfaces/msg/KeyValue",
            "RIHS01_274fe56bf14f33c7512e34c646a37579ee36779f745f049a9760763e817f0c42",
        ),
        (
            "type_description_interfaces/msg/TypeDescription",
            "RIHS01_739f2508c9fa3a6f330913ff5b9d25fb74159a077da71e1087f51a60c12a080b",
        ),
        (
            "type_description_interfaces/msg/TypeSource",
            "RIHS01_faeaec7596c04ecf5b6e99ad225e4c7cbb997ad5435f793526fb3984d011aae5",
        ),
        (
            "type_description_interfaces/srv/GetTypeDescription",
            "RIHS01_69b9c19c1021405984cc60dbbb1edceb147a6538b411d812ba6afabeed962cd5",
        ),
        (
            "rcl_interfaces/srv/DescribeParameters_Event",
            "RIHS01_3deba64c035093033c690184834441551a53128ea2539f71f2596fbc4ed9de43",
        ),
        (
            "rcl_interfaces/srv/DescribeParameters_Request",
            "RIHS01_05dd1c2bc87dec2627105c8070d6f9725c781a4f2ab852975bf105462b82b644",
        ),
        (
            "rcl_interfaces/srv/DescribeParameters_Response",
            "RIHS01_ad6747319613c6131589e062e095b469a46cc764f7d0f12a001a49e6cd893995",
        ),
        (
            "rcl_interfaces/srv/GetParameterTypes_Event",
            "RIHS01_9516adca0cc885d46a59c2362fb8eb5f4906b046518266f8c645b454b0dddc60",
        ),
        (
            "rcl_interfaces/srv/GetParameterTypes_Request",
            "RIHS01_87d7ec5ef545d4daa289d500025d31fb2437bc8b8365ca367161c4dac4be33fd",
        ),
        (
            "rcl_interfaces/srv/GetParameterTypes_Response",
            "RIHS01_ac1335dce67c478e669434f6ac2fbff34fcd529580f272d3006785ba8b54e47f",
        ),
        (
            "rcl_interfaces/srv/GetParameters_Event",
            "RIHS01_84eeb9247b09067c35bd8750d5c8555b700e394a616737c4624f15ae02e64c4d",
        ),
        (
            "rcl_interfaces/srv/GetParameters_Request",
            "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6",
        ),
        (
            "rcl_interfaces/srv/GetParameters_Response",
            "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a",
        ),
        (
            "rcl_interfaces/srv/ListParameters_Event",
            "RIHS01_89c5b5aaf68ec925ae9bbc5569ee21de82959b4d1496dbd498792ad825b9b292",
        ),
        (
            "rcl_interfaces/srv/ListParameters_Request",
            "RIHS01_a1b0b5d6b967a5b8ac5bc8563c3ea678f349e312a6a4967227c5a96bc5ce38df",
        ),
        (
            "rcl_interfaces/srv/ListParameters_Response",
            "RIHS01_31b937b82de3612426be79f231e386259f97e8dc843e3f2845288b4bfa296bdd",
        ),
        (
            "rcl_interfaces/srv/SetParametersAtomically_Event",
            "RIHS01_42fc0821e6e8fcff2b150cefc7d8269f0ce65139e1dc715b15267a4bcf63a189",
        ),
        (
            "rcl_interfaces/srv/SetParametersAtomically_Request",
            "RIHS01_db0bd950ed5ed867a0e90b225e44dea382d762c0762ff3e0ee842190042a59e5",
        ),
        (
            "rcl_interfaces/srv/SetParametersAtomically_Response",
            "RIHS01_31b1a38c5b0b9d893ee24da45f69638f4561c78461d82d52750f429b534502b8",
        ),
        (
            "rcl_interfaces/srv/SetParameters_Event",
            "RIHS01_5060f52369bcff7f9dbd6eca21ee521859e471e71b33a8a8df26d5236fe54a80",
        ),
        (
            "rcl_interfaces/srv/SetParameters_Request",
            "RIHS01_130d46386b7e84ea9ecf60608a4d83cbe5e5cb7c6cc5b712b7a4e3a6c254e932",
        ),
        (
            "rcl_interfaces/srv/SetParameters_Response",
            "RIHS01_7a0e8140a0b8d98308fa81a5403a766e610af29a239caf54b7553227906fc266",
        ),
        (
            "type_description_interfaces/srv/GetTypeDescription_Event",
            "RIHS01_491e3350e7a0b11918fb16a523cf01a22d76fdaa53c43b52164fea14aabb5612",
        ),
        (
            "type_description_interfaces/srv/GetTypeDescription_Request",
            "RIHS01_470f56ccbcf13d55c78c8b735fb12da03e639e5acded994426c89d94778d9e28",
        ),
        (
            "type_description_interfaces/srv/GetTypeDescription_Response",
            "RIHS01_648c49d976240861a482f961c5621ddd0d2135d8cce6f297a76d4f6376d93b75",
        ),
    ];

    #[test]
    fn hashes_are_rosidls() {
        let registry = Registry::new();
        let mut wrong = Vec::new();
        for (name, hash) in GOLDEN {
            let description = registry
                .describe(name)
                .unwrap_or_else(|| panic!("{name} is not described"));
            let ours = type_hash(&description);
            if ours != *hash {
                wrong.push(format!("{name}: {ours}, rosidl {hash}"));
            }
        }
        assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    }

    #[test]
    fn every_type_is_described_whole() {
        let registry = Registry::new();
        for name in registry.names() {
            let description = registry
                .describe(name)
                .unwrap_or_else(|| panic!("{name} references a type not described"));
            assert_eq!(
                registry.sources(&description).len(),
                description.referenced_type_descriptions.len() + 1,
                "{name}"
            );
        }
        assert_eq!(
            registry.describe("dac_msgs/Observation"),
            registry.describe("dac_msgs/msg/Observation")
        );
        assert!(registry.describe("dac_msgs/msg/Nothing").is_none());
    }

    #[test]
    fn the_mirrors_agree_with_the_standard_files() {
        for (path, text) in STANDARD_SOURCES {
            let (name, encoding) = path.rsplit_once('.').unwrap();
            if encoding != "msg" {
                continue;
            }
            let from_file = individual(name, &parse_msg(text).unwrap()).unwrap();
            assert_eq!(Registry::new().types[name].0, from_file, "{name}");
        }
    }

    #[test]
    fn field_types_and_defaults_are_rosidls() {
        let t = |ty: &str| field_type(ty, "pkg").unwrap();
        let f = |type_id, capacity, string_capacity, nested: &str| FieldType {
            type_id,
            capacity,
            string_capacity,
            nested_type_name: nested.into(),
        };
        assert_eq!(t("float32[]"), f(154, 0, 0, ""));
        assert_eq!(t("char[16]"), f(51, 16, 0, ""));
        assert_eq!(t("byte[]"), f(160, 0, 0, ""));
        assert_eq!(t("string<=255"), f(21, 0, 255, ""));
        assert_eq!(t("string<=8[<=3]"), f(117, 3, 8, ""));
        assert_eq!(t("Other[<=1]"), f(97, 1, 0, "pkg/msg/Other"));
        assert_eq!(t("std_msgs/Header[]"), f(145, 0, 0, "std_msgs/msg/Header"));
        assert!(field_type("std_msgs/He-ader", "pkg").is_err());
        let registry = Registry::new();
        let default = |ty: &str, field: &str| {
            let d = &registry.types[ty].0;
            d.fields
                .iter()
                .find(|f| f.name == field)
                .unwrap()
                .default_value
                .clone()
        };
        // As in the wheels' JSON descriptions.
        assert_eq!(
            default("rcl_interfaces/msg/ParameterDescriptor", "read_only"),
            "False"
        );
        assert_eq!(
            default(
                "type_description_interfaces/srv/GetTypeDescription_Request",
                "include_type_sources"
            ),
            "True"
        );
        assert_eq!(
            default("type_description_interfaces/msg/FieldType", "type_id"),
            "0"
        );
        assert_eq!(default("rcl_interfaces/msg/Log", "level"), "");
        // Constants are not fields.
        assert_eq!(registry.types["rcl_interfaces/msg/Log"].0.fields.len(), 7);
    }

    #[test]
    fn type_hash_strings_parse_as_in_rcl() {
        let hash = "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01";
        assert_eq!(parse_type_hash(hash).unwrap()[..2], [0xf4, 0x9f]);
        assert_eq!(
            parse_type_hash(&hash.to_uppercase()).unwrap(),
            parse_type_hash(hash).unwrap()
        );
        assert!(parse_type_hash("RIHS02_f49f").is_err());
        assert!(parse_type_hash(&hash[..70]).is_err());
        assert!(parse_type_hash(&hash.replace('f', "g")).is_err());
    }

    /// Writes every description (default values included) as JSON into $DAC_DUMP_TYPES, for
    /// comparing with rosidl's files by hand.
    #[test]
    fn dump_descriptions_when_asked() {
        let Ok(dir) = std::env::var("DAC_DUMP_TYPES") else {
            return;
        };
        let registry = Registry::new();
        for name in registry.names() {
            let path = std::path::Path::new(&dir).join(format!("{}.json", name.replace('/', "__")));
            std::fs::write(
                path,
                serde_json::to_string(&registry.describe(name).unwrap()).unwrap(),
            )
            .unwrap();
        }
    }
}
