# Sim-time block handshake: a participant tells the time source that it has
# consumed its inputs up to block_end_ns and published its outputs for that block.

std_msgs/Header header
string node                       # fully qualified name of the participant
int64 block_end_ns                # end of the block that is done [ns]
uint64 sequence                   # block counter of the time source that was answered
