"""rclpy glue: one module per executable; parameters map to the core's dataclasses."""
