# The sparse navigation graph G = (V, E) over entry points (paper Sec. IV.A.2).
std_msgs/Header header              # frame_id "map"
GraphNode[] nodes
GraphEdge[] edges
