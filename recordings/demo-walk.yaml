# How recordings/demo-walk.mcap was made: the demo graph (simulated unit -> serial bridge ->
# calibrator -> orientation filter -> event detector -> parameter estimator -> recorder) for 12 s,
# so that one bundled recording carries every stream of launch/foxglove-layout.json.
#   cargo build --bins && target/debug/gait launch recordings/demo-walk.yaml
#   mv recordings/out/*_lb01.mcap recordings/demo-walk.mcap
name: demo-walk
device: lb01
router:
  listen: [tcp/127.0.0.1:17991]   # apart from a running lab graph
nodes:
  - id: recorder
    bin: gait-recorder
    params:
      output: recordings/out
      meta: protocol=simulated-walk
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
      duration: 12
      corrupt: 0.0005
      truth: recordings/out/sim-truth.json
    outputs: []                 # it speaks to the bridge over the pseudo-terminal, not the bus
    wait_ready: false
    on_exit: shutdown
