# All rooms of one segmentation of the map.
std_msgs/Header header              # frame_id "map"; stamp of the map the segmentation used
Room[] rooms
