"""
The paper's stick-slip theory.

eqs. (2)-(8) as published and exact, the event-driven reference of eq. (1), and the measures of
stick-slip (stick phases, jumps, periods); no ROS.
"""
