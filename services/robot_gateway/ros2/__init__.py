"""A ROS 2 robot driver that speaks rmw_zenoh on the Zenoh bus, with no ROS installed (docs/ros2.md).

config (settings and the config file), cdr (rosbags type store and hashes), keys (rmw_zenoh's
key expressions, liveliness tokens, attachments), msgs (encode/decode pairs), rmf (doors and
lifts), link (one robot's entities on the bus), robot (the gateway Driver and the fleet).
"""

from .cdr import type_hash
from .config import (
    ODOMETRY,
    POSE_COV_STAMPED,
    POSE_STAMPED,
    Convention,
    RmfConfig,
    Ros2Config,
    Ros2Error,
    Ros2Site,
    load_site,
    site_from_dict,
)
from .keys import (
    attachment,
    dds_type_name,
    gid_for,
    liveliness_token,
    node_token,
    parse_attachment,
    topic_key,
)
from .link import GoalHandle, GoalStatus, Ros2Link
from .msgs import StampedPose, decode_pose, encode_goal, encode_pose
from .robot import PASSIVE_ACTIONS, Ros2Fleet, Ros2Robot, build_fleet

__all__ = ["Convention", "Ros2Config", "RmfConfig", "Ros2Site", "Ros2Error", "load_site", "site_from_dict",
           "StampedPose", "dds_type_name", "type_hash", "topic_key", "liveliness_token", "node_token", "encode_goal",
           "decode_pose", "encode_pose", "attachment", "parse_attachment", "gid_for", "Ros2Link", "GoalHandle",
           "GoalStatus", "Ros2Robot", "Ros2Fleet", "build_fleet", "PASSIVE_ACTIONS", "POSE_STAMPED",
           "POSE_COV_STAMPED", "ODOMETRY"]
