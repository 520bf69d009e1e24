# Defaults of bag_recorder (the bag of a run; times are receive times, sim time with
# use_sim_time).
/**/bag_recorder:
  ros__parameters:
    output: bag
    storage: mcap
    exclude: [/rosout, /parameter_events]
    discovery_period: 0.25
    flush_period: 1.0
    queue_depth: 100
    # Topics that must be recorded before ~/ready is published ('' : none).
    expect: ['']
    metadata: ''
