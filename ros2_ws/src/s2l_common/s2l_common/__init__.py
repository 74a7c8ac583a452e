"""Shared, ROS-light pieces of the s2l contract.

The layer above the interfaces (s2l_msgs) that every other package builds on.

- `s2l_common.topics`: the /s2l topic names, types, QoS and rates (ROS-free to import).
- `s2l_common.contract`: the message contract's values (TrialEvent kinds, stamps, labels).
- `s2l_common.bags`: the one bag layer (typestore, definitions, QoS, metadata, writing, reading).
- `s2l_common.params`: typed, documented, validated node parameters in one schema.
- `s2l_common.node_main`: the one way an s2l node executable starts and shuts down.
- `s2l_common.blocks`: SensorBlock data <-> numpy.
- `s2l_common.diagnostics`: /diagnostics messages and rate meters.
- `s2l_common.paths`: a package's installed data files, with the source tree as fallback.
- `s2l_common.plain`: numpy results as plain YAML / strict JSON data.
"""
