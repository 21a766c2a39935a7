//! `gait-calibrator`: the calibrator node as its own executable (same as `gait calibrator`).
fn main() -> std::process::ExitCode {
    gait_runtime::node_main::<gait_calibrator::CalibratorNode>("gait-calibrator")
}
