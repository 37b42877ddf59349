"""cyclonedds IdlStruct types for the standard ROS 2 messages a robot stack speaks, with the DDS
type names ROS 2 gives them ("<pkg>::msg::dds_::<Name>_"), so that a Cyclone DDS peer can play
a robot against `dac learner`'s robot-stack mode. Field order and types are ROS's own (CDR
serialises fields in declaration order):

- builtin_interfaces/Time: int32 sec, uint32 nanosec
- std_msgs/Header: Time stamp, string frame_id
- sensor_msgs/JointState: Header header, string[] name, float64[] position, float64[] velocity,
  float64[] effort
- std_msgs/MultiArrayDimension: string label, uint32 size, uint32 stride
- std_msgs/MultiArrayLayout: MultiArrayDimension[] dim, uint32 data_offset
- std_msgs/Float64MultiArray: MultiArrayLayout layout, float64[] data
- std_msgs/Float64: float64 data
- std_msgs/Bool: bool data
"""

from dataclasses import dataclass, field

import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: t.sequence[str] = field(default_factory=list)
    position: t.sequence[t.float64] = field(default_factory=list)
    velocity: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: t.uint32 = 0
    stride: t.uint32 = 0


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: t.sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: t.uint32 = 0


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: t.sequence[t.float64] = field(default_factory=list)


@dataclass
class Float64(IdlStruct, typename="std_msgs::msg::dds_::Float64_"):
    data: t.float64 = 0.0


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool = False
