# The bundled lab walk, replayed through the whole analysis graph and recorded again.
#   cargo build --bins && target/debug/gait launch launch/replay.yaml
# The processing nodes say what they read and write (`gait launch --check` checks the graph);
# the replay declares what it publishes.
# Consumers start first (each waits for the previous one's first status message) and the graph
# stops in reverse order: the replay's source first, then orientation, events, parameters, and the
# recorder last, so every node hands on what it still holds before the next one stops.
name: replay-lab-walk
device: lb01
router:
  listen: [tcp/127.0.0.1:7447]
nodes:
  - id: recorder
    bin: gait-recorder
    params:
      output: recordings/out
      meta: protocol=10m-walk
  - id: parameter-estimator
    bin: gait-parameter-estimator
    params:
      leg-length: 0.964
  - id: event-detector
    bin: gait-event-detector
  - id: orientation-filter
    bin: gait-orientation-filter
    params:
      algorithm: basic-vqf
  - id: replay
    bin: gait-replay
    args: [recordings/lab-walk.mcap]
    params:
      rate: 1
    outputs: [imu/calibrated]   # the recording's source stream (an imported CSV)
    on_exit: shutdown
