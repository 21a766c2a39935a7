# The demo graph (launch/demo.yaml) in a secured lab: the router asks every connection for a user
# and password (launch/zenoh/lab.json5) and lets the graph's nodes read only the streams they work
# on; only the recorder, logged in as `recorder`, reads everything. Change the passwords first.
# Listen on the lab's network only when a second machine must connect:
#   target/debug/gait launch launch/lab.yaml [--listen tcp/192.168.1.10:7447]
name: lab
device: lb01
router:
  # Every connection logs in; only the recorder reads every stream (launch/zenoh/lab.json5).
  config: launch/zenoh/lab.json5
nodes:
  - id: recorder
    bin: gait-recorder
    zenoh_config: launch/zenoh/recorder.json5   # logs in as `recorder`, not as the graph
    params:
      output: recordings/out
      meta: protocol=simulated-walk
  - id: foxglove-bridge
    bin: gait-foxglove-bridge
  - id: parameter-estimator
    bin: gait-parameter-estimator
  - id: event-detector
    bin: gait-event-detector
  - id: orientation-filter
    bin: gait-orientation-filter
  - id: calibrator
    bin: gait-calibrator
    params:
      axes: x=forward,y=left,z=up
  - id: serial-bridge
    bin: gait-serial-bridge
    params:
      port: recordings/out/sim-tty
      max-retry-s: 0.2
    outputs: [imu/raw, device]
  - id: sim
    bin: gait
    args: [sim]
    params:
      pty: recordings/out/sim-tty
      source: walk
      duration: 30
      corrupt: 0.0005
      truth: recordings/out/sim-truth.json
    outputs: []                 # it speaks to the bridge over the pseudo-terminal, not the bus
    wait_ready: false
    on_exit: shutdown
