"""
The rclpy glue.

One module per executable, and what the nodes share (QoS, stamps, diagnostics, parameters, the one
``main()``).
"""
