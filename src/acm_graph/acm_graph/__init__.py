"""What every node of the ACM graph needs (layer 1, below the node packages).

Modules
-------
sim_sync
    The sim-time block protocol: time source and participants.
observer
    Listening participants of the protocol (recorders, test probes).
qos
    The QoS profile of each kind of stream and the topic names of the graph contract.
node_main
    The Jazzy ``main()`` idiom of every node, with one-line start-up errors.
ros_settings
    Frozen settings dataclasses as declared, validated ROS parameters.
diagnostics
    ``/diagnostics`` publishing with levels and key values.
msg_arrays
    Message arrays to and from numpy without copies where possible.
"""
