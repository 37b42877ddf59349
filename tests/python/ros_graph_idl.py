"""ROS 2's standard rmw_dds_common and rcl_interfaces types as cyclonedds IdlStructs, written
from the ROS definitions (rmw_dds_common/msg/*.msg and rcl_interfaces/{msg,srv}/*), with the DDS
type names rmw uses, so that a Cyclone DDS peer can read the ROS graph and call parameter
services on the wire.

Gid is the Iron-and-later `uint8[16] data` (Humble had `uint8[24]`). Field order is the wire
layout (plain CDR): it must be exactly ROS's.
"""

from dataclasses import dataclass, field

import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

# rcl_interfaces/msg/ParameterType
PARAMETER_NOT_SET, PARAMETER_BOOL, PARAMETER_INTEGER, PARAMETER_DOUBLE, PARAMETER_STRING = range(5)
PARAMETER_INTEGER_ARRAY = 7


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: t.array[t.uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: t.sequence[Gid] = field(default_factory=list)
    writer_gid_seq: t.sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: t.sequence[NodeEntitiesInfo] = field(default_factory=list)


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: t.uint8 = PARAMETER_NOT_SET
    bool_value: bool = False
    integer_value: t.int64 = 0
    double_value: t.float64 = 0.0
    string_value: str = ""
    byte_array_value: t.sequence[t.uint8] = field(default_factory=list)
    bool_array_value: t.sequence[bool] = field(default_factory=list)
    integer_array_value: t.sequence[t.int64] = field(default_factory=list)
    double_array_value: t.sequence[t.float64] = field(default_factory=list)
    string_array_value: t.sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str = ""
    value: ParameterValue = field(default_factory=ParameterValue)


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool = False
    reason: str = ""


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: t.sequence[str] = field(default_factory=list)
    prefixes: t.sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    values: t.sequence[ParameterValue] = field(default_factory=list)


@dataclass
class SetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    parameters: t.sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    results: t.sequence[SetParametersResult] = field(default_factory=list)


@dataclass
class ListParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    prefixes: t.sequence[str] = field(default_factory=list)
    depth: t.uint64 = 0


@dataclass
class ListParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    result: ListParametersResult = field(default_factory=ListParametersResult)


@dataclass
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: t.float64 = 0.0
    to_value: t.float64 = 0.0
    step: t.float64 = 0.0


@dataclass
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: t.int64 = 0
    to_value: t.int64 = 0
    step: t.uint64 = 0


@dataclass
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str = ""
    type: t.uint8 = PARAMETER_NOT_SET
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: t.sequence[FloatingPointRange, 1] = field(default_factory=list)
    integer_range: t.sequence[IntegerRange, 1] = field(default_factory=list)


@dataclass
class DescribeParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Request_"):
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class DescribeParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Response_"):
    descriptors: t.sequence[ParameterDescriptor] = field(default_factory=list)


# Service name -> (request, response) types.
SERVICES = {
    "get_parameters": (GetParameters_Request, GetParameters_Response),
    "set_parameters": (SetParameters_Request, SetParameters_Response),
    "list_parameters": (ListParameters_Request, ListParameters_Response),
    "describe_parameters": (DescribeParameters_Request, DescribeParameters_Response),
}


def value_of(v):
    """A ParameterValue as the Python value it holds (None when not set)."""
    return {
        PARAMETER_NOT_SET: None,
        PARAMETER_BOOL: v.bool_value,
        PARAMETER_INTEGER: v.integer_value,
        PARAMETER_DOUBLE: v.double_value,
        PARAMETER_STRING: v.string_value,
        PARAMETER_INTEGER_ARRAY: list(v.integer_array_value),
    }[v.type]


def parameter_value(x):
    """A Python bool, int, float, str or list of ints as a ParameterValue of the matching type."""
    if isinstance(x, list):
        return ParameterValue(type=PARAMETER_INTEGER_ARRAY, integer_array_value=x)
    if isinstance(x, bool):
        return ParameterValue(type=PARAMETER_BOOL, bool_value=x)
    if isinstance(x, int):
        return ParameterValue(type=PARAMETER_INTEGER, integer_value=x)
    if isinstance(x, float):
        return ParameterValue(type=PARAMETER_DOUBLE, double_value=x)
    return ParameterValue(type=PARAMETER_STRING, string_value=x)
