"""Shared ROS-side glue of the ACM graph and the bag, report and benchmark tools.

Modules
-------
qos
    The QoS profile of every stream, defined once.
ros_settings
    Declares a node's ROS parameters from a settings dataclass of a core.
sim_sync
    The sim-time block protocol between the time source and the participants.
diagnostics
    Small helpers to publish diagnostic_msgs/DiagnosticArray.
"""
