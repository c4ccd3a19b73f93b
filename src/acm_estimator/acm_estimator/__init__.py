"""Sensorless firing-harmonic estimator of the ACM (paper Section 5).

The method lives in :mod:`acm_estimator.core` (plain Python and numpy, no ROS):
60-2 crank decoding with the cam phase, tooth-pitch error learning during fuel
cut, engine-order analysis of the crank speed in the angle domain, and the gain
map from the crank-speed harmonic to the chassis force. The ROS node is a thin
shell around :class:`acm_estimator.core.Estimator`.
"""
