"""Model-based feed-forward controller of the sensorless active engine mount (ACM).

The algorithm lives in :mod:`acm_controller.core` (pure Python, no ROS): the
anti-vibration force through the mount's active transmissibility (Eq. 24),
current shaping (Eqs. 17-18), coil-supply pre-compensation, the enable/ramp/
watchdog supervisor, and a filtered-x LMS full-sensor peer for comparison.
"""
