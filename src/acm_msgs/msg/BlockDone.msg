# Sim-time block handshake (see acm_tools/sim_sync.py for the protocol).
# A participant publishes this on /sim/block_done after it has consumed its
# inputs up to block_end_ns and published all its outputs for that block.
# The cumulative counts let a consumer check that every message the
# participant published for the block has arrived before it goes on, since
# DDS does not order messages across topics.

std_msgs/Header header
string node                       # fully qualified name of the participant, e.g. "/mount_sim"
int64 block_end_ns                # end of the block that is done [ns]
uint64 sequence                   # blocks this participant has completed, counting from 1
string[] topics                   # output topics of the participant
uint64[] published                # messages published on each of topics so far (cumulative)
