"""
The control laws, one ``step()`` per sample.

Trajectory, PID, friction and adaptive feed-forward, sliding mode, optimum active damping, the
mode-switching controller, and the closed loop without ROS.
"""
