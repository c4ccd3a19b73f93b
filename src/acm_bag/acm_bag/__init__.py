"""Bags of the ACM graph: record, replay, bag-repair (rosbag2 directories in MCAP storage).

Without rosbag2 (not on PyPI), these tools read and write the bags ``ros2 bag``
would, through ``rosbags`` and ``mcap``: a directory with ``metadata.yaml``
(rosbag2 version 9) and one ``.mcap`` file holding the CDR bytes rclpy
serialized and, as MCAP schemas, the full definitions of their types (a reader
without this project, e.g. ``mcap`` + ``mcap-ros2-support`` or Foxglove,
decodes them). Chunks carry a CRC and are flushed twice a second while
recording, so a killed recording keeps what was flushed and ``bag-repair``
completes it.

Command-line tools (console scripts of ``acm_bag``, run as ``ros2 run
acm_bag <tool>`` on a ROS install or from the venv's PATH; ``acm-report``, which
reads a bag back into figures, is ``acm_tools``')::

    record OUT_DIR [--topics T ...] [--regex R] [--all] [--duration S] [--sync]
                   [--stamp {receive,header}] [--flush-s S] [--ros-args ...]
    record --repair BAG            (or: bag-repair BAG [--no-backup] [--salvage])
    replay BAG [--topics T ...] [--remap FROM:=TO ...] [--start S] [--duration S]
               [--participants NODE ...] [--block-s S] [--wall] [--rate F]
               [--progress | --no-progress] [--ros-args ...]
    acm-report BAG [--out DIR] [--on-at S] [--settle S] [--frame-s S] [--cylinders N]
    python -m acm_bag.synth OUT [--duration S] [--rpm A[:B]] [--on-at S] ...

Every tool answers a bad input (a missing path, a folder that is no bag, a
sqlite3 bag, a truncated or damaged MCAP, missing topics, unknown message
types) with one line on stderr naming the file and the problem, and exit code 2.

Modules
-------
errors
    :class:`BagError`, the one error root, and its kinds.
typestore
    The rosbags typestore with the acm_msgs types from their installed ``.msg`` files.
recorder
    The streaming recorder core (no rclpy) and the tolerant MCAP scan.
repair
    ``bag-repair``'s core (no rclpy): a complete bag of a killed or damaged recording.
record_node
    ``record`` and ``bag-repair``: the ROS shell of the recorder.
replay
    Reading bags (no rclpy): checks, streaming, blocks, pacing.
replay_node
    ``replay``: the ROS shell, a sim-time source like ``engine_sim``.
synth
    Synthetic graph bags with known answers (tests, measurements).
"""

from acm_bag.errors import BagError

__all__ = ['BagError']
