# A simulated sensor unit walking, over a pseudo-terminal, through the serial bridge, the
# calibrator (SI units; the simulated unit is mounted in body axes), the orientation filter, the
# event detector and the parameter estimator (steps printed live, the table at the end), recorded,
# and served live to Foxglove on ws://127.0.0.1:8765 (layout: launch/foxglove-layout.json).
#   cargo build --bins && target/debug/gait launch launch/demo.yaml
# The simulator streams 30 s of walking at 238 Hz over a Bluetooth-like link (bursts, a few
# corrupted bytes) and then ends the launch; the recording is in recordings/out/.
name: demo
device: lb01
nodes:
  - id: recorder
    bin: gait-recorder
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
