# A block of messages one node published on its topics, handed to one reader at once instead of
# one delivery each (stewart_ros.blocks): the lockstep recorder's feed (/recorder/feed) and the
# trajectory's look-ahead demands to the controller (/platform/demand_blocks). Each message is
# the CDR the node published on its topic, encapsulation header included, in the order
# published; the reader takes each as if it had received it on that topic. Transport only:
# never recorded itself.

string publisher                   # the node that sent the block ("plant", "controller", "trajectory")
uint32 sequence                    # the block's number among that node's on this topic, from 0 (a gap: a block lost)
string[] topics                    # the topics of this block's messages (suite names)
uint8[] topic_index                # per message: its topic, an index into topics
uint32[] end_byte                  # per message: the end of its bytes in data [bytes]
uint8[] data                       # the messages' CDR bytes, one after the other
