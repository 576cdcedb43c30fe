std_msgs/Header header              # frame_id "map"
SubnetworkStatus[] subnetworks
