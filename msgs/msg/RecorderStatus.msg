# What a recording node (`recorder`, `trainer capture`) has written into its bag, per topic and per
# publisher, published on /recorder/status whenever it changes. A world node told to wait for a recorder
# reads it before leaving: its last samples are in the bag once every count reaches what it sent.

std_msgs/Header header
string bag                    # the bag folder being written
string[] topics               # one entry per (topic, publisher) heard from
string[] publishers           # the publisher's GID, 16 bytes as 32 hex digits; empty (with 0) for a
                              # topic recorded but not heard from yet
uint64[] received             # samples of that publisher on that topic written so far
bool finished                 # the bag is closed (summary and metadata.yaml written)
