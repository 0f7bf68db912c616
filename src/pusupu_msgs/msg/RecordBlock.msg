# The serialized messages one node published, handed to the recorder in one message
# (docs/design.md §3.5): the recorder takes one delivery per block instead of one per
# message, and writes each message into the bag under its own topic, byte for byte.

string node             # the publishing node
string[] topics         # the topics of this block's messages
uint16[] topic_index    # per message: its topic, an index into topics
int64[] log_time_ns     # per message: its sim time (the stamp it carries) [ns]
uint32[] size           # per message: its length in data [bytes]
uint8[] data            # the messages' serialized CDR bytes, one after another
