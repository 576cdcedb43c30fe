/**/recorder:
  ros__parameters:
    output: ""
    topics: [""]
    all_topics: false
    flush_period: 1.0       # [s]
    compress: false
    discovery_period: 0.5   # [s]
