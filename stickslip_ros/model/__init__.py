"""
The physics of the rig.

Friction, the plant (carriage, belt, drive), the sensors, the actuator guard.

Scalar for one rig, numpy arrays for a batch of machines; no ROS.
"""
