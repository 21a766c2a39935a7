# The bundled lab walk, replayed through the orientation filter and recorded again.
#   cargo build --bins && target/debug/gait launch launch/replay.yaml
# Nodes start in this order (each waits for the previous one's first status message) and stop
# in reverse order, so the recorder finishes its file last.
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
  - id: orientation-filter
    bin: gait-orientation-filter
    params:
      algorithm: basic-vqf
  - id: replay
    bin: gait-replay
    args: [recordings/lab-walk.mcap]
    params:
      rate: 1
    on_exit: shutdown
