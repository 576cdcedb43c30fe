# A node of the navigation graph: an entry point (doorway centre) shared by the rooms it joins
# (paper Sec. IV.A.2). Start and goal of a query are temporary nodes and never published.
uint32 id                           # stable node id
geometry_msgs/Point position        # [m] doorway centre in frame map, z = 0
uint32[] room_ids                   # rooms this entry point belongs to (two for a doorway)
float64 width                       # [m] doorway width measured on the map
