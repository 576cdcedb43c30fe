# Travel times between entry points predicted by the trainer; they become the graph's weights.
std_msgs/Header header              # frame_id "map"
GraphEdge[] edges                   # cost_source = COST_PREDICTED
