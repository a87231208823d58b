"""The ROS 2 layer: the only place rclpy and message types are imported.

Nodes convert messages with `conversions`, call the core, and convert back.
"""
