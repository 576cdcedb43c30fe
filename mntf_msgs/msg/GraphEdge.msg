# An undirected edge of the navigation graph (travel time is symmetric, T(a, b) = T(b, a)).
uint8 COST_PREDICTED = 0            # travel time predicted by the room's neural time field
uint8 COST_ESTIMATED = 1            # grid or Euclidean estimate, until the network is trained
uint8 COST_SHARED_DOOR = 2          # zero-cost identity between the two rooms of one doorway

uint32 from_id                      # GraphNode id
uint32 to_id                        # GraphNode id
uint32 room_id                      # room whose interior the edge crosses (0 for shared doors)
int32 subnetwork_id                 # subnetwork whose field predicts travel_time; -1 if none
float64 travel_time                 # [s] at the planner's nominal speed; 0 for shared doors
float64 length                      # [m] path length along the room's field, or the estimate
uint8 cost_source                   # one of COST_*
