"""The TerraSentia ROS 1 topics and message types, shared by the bag converter and the simulator."""

from __future__ import annotations

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

TERRABOT_MSGTYPE = "fpn_msgs/msg/Terrabot"
# fpn_msgs/Terrabot as logged on the robot (PAAD reference); drive_mode 2 = autonomous, 1 = manual.
TERRABOT_DEFINITION = """Header header
int8 datalog_switch
int8 drive_mode
int8 robot_controller_selection
"""
DRIVE_MODE_AUTONOMOUS = 2
DRIVE_MODE_MANUAL = 1

DEFAULT_TOPICS = {
    "image": "/terrasentia/usb_cam_node/rotated/compressed",
    "scan": "/terrasentia/scan",
    "plan": "/terrasentia/mpc_node/mpc_pred_vals",
    "nav_mode": "/terrasentia/nav_mode",
}
TOPIC_MSGTYPES = {
    "image": "sensor_msgs/msg/CompressedImage",
    "scan": "sensor_msgs/msg/LaserScan",
    "plan": "geometry_msgs/msg/PoseArray",
    "nav_mode": TERRABOT_MSGTYPE,
}


def terrasentia_typestore():
    """A ROS 1 Noetic typestore with the custom ``fpn_msgs/Terrabot`` registered."""
    typestore = get_typestore(Stores.ROS1_NOETIC)
    typestore.register(get_types_from_msg(TERRABOT_DEFINITION, TERRABOT_MSGTYPE))
    return typestore
