/**/room_segmenter:
  ros__parameters:
    erosion_levels: [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]   # [m]
    max_room_area: 40.0        # [m^2]
    max_grown_area: 60.0       # [m^2]
    min_seed_area: 0.3         # [m^2]
    min_room_area: 1.0         # [m^2]
    min_component_area: 8.0    # [m^2]
    max_open_gap: 0.5          # [m] sensor holes on a room's boundary
    max_room_length: 20.0      # [m] corridors longer than this are cut into pieces
    min_unknown_width: 0.4     # [m] thinner unknown space near walls (wall insides, wall holes) keeps no room open
    max_door_width: 1.5        # [m] gaps between collinear walls up to this wide are doorways (0: off)
    max_bay_width: 4.0         # [m] parallel walls ending level this close close the bay between them (0: off)
    min_wall_run: 0.3          # [m] shortest wall stretch beside a doorway
    min_closed_room_area: 4.0  # [m^2] smaller rooms behind a doorway (closets) join the room in front
    single_room: false         # true: one room, one network over the whole map (ANTFields baseline)
    estimate: grid
    nominal_speed: 1.0         # [m/s]
    min_overlap: 0.5
    max_size: 12.0             # [m]
    period: 1.0                # [s]
    max_busy: 0.5              # [1] share of wall time
    map_frame: map
