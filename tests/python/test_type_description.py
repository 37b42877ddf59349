"""`~/get_type_description` on a running `dac learner`, called from an independent DDS peer (the
cyclonedds Python binding, with the Enhanced request-id mapping, as test_ros_graph.py calls the
parameter services), for dac_msgs/msg/Observation under the RIHS01 hash rosidl gives it.

The expected hash comes from rosidl itself: the JSON type description colcon writes when it
builds msg/ (.deps/ros_ws/install/share/dac_msgs/msg/Observation.json, once the project's ROS
setup makes one), or else the one rosidl_adapter, rosidl_parser and
rosidl_generator_type_description (ROS 2's Python packages) compute from msg/msg/Observation.msg
and the installed std_msgs/msg/Header.json. With neither, the test is skipped: the hash would
only be the node's own. The description that comes back is hashed again with rosidl's
calculate_type_hash where that is importable.
"""

import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field

import pytest
from cyclonedds.idl import IdlStruct
import cyclonedds.idl.types as t

from conftest import ROOT, ServiceClient, dac_binary, loopback_participant, node_env, stop, wait_for

# Other tests use domains 100 and up; this one takes 97-99.
DOMAIN = 97 + os.getpid() % 3
TYPE = "dac_msgs/msg/Observation"
DEADLINE_S = 30


# type_description_interfaces, from its .msg/.srv files (Jazzy), with rmw's DDS type names.
@dataclass
class FieldType(IdlStruct, typename="type_description_interfaces::msg::dds_::FieldType_"):
    type_id: t.uint8 = 0
    capacity: t.uint64 = 0
    string_capacity: t.uint64 = 0
    nested_type_name: t.bounded_str[255] = ""


@dataclass
class Field(IdlStruct, typename="type_description_interfaces::msg::dds_::Field_"):
    name: str = ""
    type: FieldType = field(default_factory=FieldType)
    default_value: str = ""


@dataclass
class IndividualTypeDescription(IdlStruct, typename="type_description_interfaces::msg::dds_::IndividualTypeDescription_"):
    type_name: t.bounded_str[255] = ""
    fields: t.sequence[Field] = field(default_factory=list)


@dataclass
class TypeDescription(IdlStruct, typename="type_description_interfaces::msg::dds_::TypeDescription_"):
    type_description: IndividualTypeDescription = field(default_factory=IndividualTypeDescription)
    referenced_type_descriptions: t.sequence[IndividualTypeDescription] = field(default_factory=list)


@dataclass
class TypeSource(IdlStruct, typename="type_description_interfaces::msg::dds_::TypeSource_"):
    type_name: str = ""
    encoding: str = ""
    raw_file_contents: str = ""


@dataclass
class KeyValue(IdlStruct, typename="type_description_interfaces::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class GetTypeDescription_Request(IdlStruct, typename="type_description_interfaces::srv::dds_::GetTypeDescription_Request_"):
    type_name: str = ""
    type_hash: str = ""
    include_type_sources: bool = True


@dataclass
class GetTypeDescription_Response(IdlStruct, typename="type_description_interfaces::srv::dds_::GetTypeDescription_Response_"):
    successful: bool = False
    failure_reason: str = ""
    type_description: TypeDescription = field(default_factory=TypeDescription)
    type_sources: t.sequence[TypeSource] = field(default_factory=list)
    extra_information: t.sequence[KeyValue] = field(default_factory=list)


def colcon_hash():
    path = ROOT / ".deps" / "ros_ws" / "install" / "share" / "dac_msgs" / "msg" / "Observation.json"
    if path.exists():
        return json.loads(path.read_text())["type_hashes"][0]["hash_string"]


def share_dir(package):
    """A ROS package's share folder: from AMENT_PREFIX_PATH, else beside this Python."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        if (pathlib.Path(prefix) / "share" / package).is_dir():
            return pathlib.Path(prefix) / "share" / package
    raise FileNotFoundError(f"no share/{package} in {prefixes}")


def rosidl_hash():
    """Observation's hash as rosidl computes it from msg/msg/Observation.msg, as colcon would."""
    try:
        from rosidl_adapter.msg import convert_msg_to_idl
        from rosidl_generator_type_description import (calculate_type_hash, extract_full_type_description,
                                                       serialize_individual_type_description)
        from rosidl_parser.definition import IdlLocator, Message
        from rosidl_parser.parser import parse_idl_file
    except ImportError:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        idl = convert_msg_to_idl(ROOT / "msg", "dac_msgs", pathlib.Path("msg/Observation.msg"), pathlib.Path(tmp) / "msg")
        content = parse_idl_file(IdlLocator(pathlib.Path(tmp), idl.relative_to(tmp))).content
    (message,) = content.get_elements_of_type(Message)
    types = {TYPE: serialize_individual_type_description(message.structure.namespaced_type, message.structure.members)}
    header = json.loads((share_dir("std_msgs") / "msg" / "Header.json").read_text())["type_description_msg"]
    for description in [header["type_description"], *header["referenced_type_descriptions"]]:
        types[description["type_name"]] = description
    return calculate_type_hash(extract_full_type_description(TYPE, types))


def Client(participant):
    """A client of the learner's ~/get_type_description."""
    return ServiceClient(participant, "dac/dac_learner/get_type_description", GetTypeDescription_Request, GetTypeDescription_Response)


@pytest.fixture(scope="module")
def expected_hash():
    hash_string = colcon_hash() or rosidl_hash()
    if hash_string is None:
        pytest.skip("no rosidl hash to compare with: neither a colcon build of msg/ "
                    "(.deps/ros_ws/install/share/dac_msgs/msg/Observation.json) nor ROS 2's rosidl Python "
                    "packages (rosidl_adapter, rosidl_parser, rosidl_generator_type_description)")
    return hash_string


@pytest.fixture(scope="module")
def learner(tmp_path_factory, expected_hash):
    env = node_env(DOMAIN)
    participant = loopback_participant(DOMAIN)
    out = tmp_path_factory.mktemp("learner")
    proc = subprocess.Popen([dac_binary(), "learner", "--out", str(out), "--ros-args", "-p", "task:=InvertedPendulum-v5"],
                            env=env, stdout=subprocess.DEVNULL)
    try:
        yield Client(participant), {"learner": proc}
    finally:
        proc.send_signal(signal.SIGTERM)
        stop(proc, DEADLINE_S)


def test_the_learner_describes_observation_under_rosidls_hash(learner, expected_hash):
    client, nodes = learner
    reply = client.call(GetTypeDescription_Request(type_name=TYPE, type_hash=expected_hash, include_type_sources=True), nodes)
    assert reply.successful, reply.failure_reason
    description = reply.type_description
    assert description.type_description.type_name == TYPE
    assert [(f.name, f.type.type_id) for f in description.type_description.fields] == [
        ("header", 1), ("env_id", 7), ("episode", 9), ("step", 7), ("data", 154), ("applied_action", 154),
        ("terminated", 15), ("truncated", 15)]
    assert [d.type_name for d in description.referenced_type_descriptions] == ["builtin_interfaces/msg/Time", "std_msgs/msg/Header"]
    assert [(s.type_name, s.encoding) for s in reply.type_sources] == [
        (TYPE, "msg"), ("builtin_interfaces/msg/Time", "msg"), ("std_msgs/msg/Header", "msg")]
    assert reply.type_sources[0].raw_file_contents == (ROOT / "msg" / "msg" / "Observation.msg").read_text().rstrip("\n")
    try:
        from rosidl_generator_type_description import calculate_type_hash
    except ImportError:
        return
    as_dict = lambda d: {"type_name": d.type_name, "fields": [
        {"name": f.name, "type": {"type_id": f.type.type_id, "capacity": f.type.capacity, "string_capacity": f.type.string_capacity,
                                  "nested_type_name": f.type.nested_type_name}, "default_value": f.default_value} for f in d.fields]}
    full = {"type_description": as_dict(description.type_description),
            "referenced_type_descriptions": [as_dict(d) for d in description.referenced_type_descriptions]}
    assert calculate_type_hash(full) == expected_hash


def test_unknown_hashes_and_bad_ones_fail_as_in_rcl(learner, expected_hash):
    client, nodes = learner
    wrong = expected_hash[:-1] + ("1" if expected_hash[-1] == "0" else "0")
    for type_hash, reason in [(wrong, "Type not currently in use by this node"), ("RIHS01_1234", "Failed to parse type hash")]:
        reply = client.call(GetTypeDescription_Request(type_name=TYPE, type_hash=type_hash, include_type_sources=False), nodes)
        assert not reply.successful
        assert reply.failure_reason == reason
        assert reply.type_description.type_description.type_name == ""
