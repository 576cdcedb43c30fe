# One room of the segmented occupancy map (paper Sec. IV.A.1, morphological segmentation).
# All geometry is in the frame of the enclosing RoomArray header (frame "map").

uint32 id                           # stable room id (>= 1); a confirmed room keeps its id forever
bool confirmed                      # true when no boundary cell of the room touches unknown space
geometry_msgs/Polygon polygon       # [m] outer outline in frame map, z = 0, counter-clockwise
geometry_msgs/Point bbox_min        # [m] lower-left corner of the axis-aligned bounding box, frame map
geometry_msgs/Point bbox_max        # [m] upper-right corner of the axis-aligned bounding box, frame map
float64 area                        # [m^2] free area of the room
uint32 cell_count                   # number of map cells labelled with this room
uint32[] entry_point_ids            # ids of the GraphNode entry points (doorway centres) of this room
int32 subnetwork_id                 # owning subnetwork id; -1 while the room is not assigned
