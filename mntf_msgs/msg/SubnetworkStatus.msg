# State of one subnetwork (one neural time field covering one or more rooms, paper Sec. IV.B).
uint8 STATE_WAITING = 0             # created, waiting for training data
uint8 STATE_TRAINING = 1            # training (online slices while a room is unconfirmed)
uint8 STATE_TRAINED = 2             # all rooms confirmed and training finished
uint8 STATE_FAILED = 3              # training diverged or the domain is unusable; see message

uint32 id                           # subnetwork id
geometry_msgs/Point bbox_min        # [m] bounding box of the network's domain, frame map
geometry_msgs/Point bbox_max        # [m]
uint32[] room_ids                   # rooms assigned to this subnetwork
uint64 iterations                   # optimiser steps done so far
float64 loss                        # [1] latest training loss (dimensionless)
float64 train_time                  # [s] wall-clock time spent training so far
uint8 state                         # one of STATE_*
string checkpoint                   # path of the latest checkpoint on the trainer's machine, empty if none written
string weights_sha256               # hex SHA-256 of the latest weights, served by the trainer's get_weights; empty if none
string message                      # human-readable detail (error cause, device, ...)
