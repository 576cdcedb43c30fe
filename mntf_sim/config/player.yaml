/**/player:
  ros__parameters:
    bag: ""
    rate: 1.0
    loop: false
    start_offset: 0.0       # [s]
    remap: [""]
    topics: [""]
    publish_clock: true
    clock_rate: 100.0       # [Hz]
    wait_for_subscribers: 0.5  # [s]
    ack_timeout: 5.0           # [s]
