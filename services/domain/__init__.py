"""What every service means by the same words: the shared domain.

Geometry (one point-in-polygon rule), frames and door geometry, the object classes and their
fiducial markers, the TOSM class taxonomy, and the rule that turns a failed plan into the next
request. Pure (schemas and numpy only); it imports no service and no middleware, and every
service may import it (tests/test_architecture.py holds both rules).

The one pose type is the contract's `schemas.sensors.Pose` (world frame: x east, y north, z up;
yaw, pitch, roll in radians); the simulator's kinematics and the ROS 2 driver use it too.
"""
