# An IMU CSV published live onto the bus (as a device would) and recorded.
#   target/debug/gait launch launch/import.yaml
name: import-lab-walk
device: lb01
nodes:
  - id: recorder
    bin: gait-recorder
    params:
      output: recordings/out
  - id: orientation-filter
    bin: gait-orientation-filter
  - id: import
    bin: gait
    args: [import, recordings/lab-walk.imu.csv, --publish]
    params:
      axes: x=up,y=right,z=forward
      rate: 1
    outputs: [imu/calibrated]
    wait_ready: true
    on_exit: shutdown
