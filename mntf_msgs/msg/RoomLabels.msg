# The room label of every map cell (0 = no room), on the map's grid.
std_msgs/Header header              # frame_id "map"; stamp of the map segmented
nav_msgs/MapMetaData info           # [m] resolution, size and origin: the OccupancyGrid's
uint16[] data                       # row-major, row 0 at info.origin (like OccupancyGrid.data)
