//! `gait-orientation-filter`: the orientation-filter node as its own executable (same as `gait orientation-filter`).
fn main() -> std::process::ExitCode {
    gait_runtime::node_main::<gait_orientation_filter::OrientationFilterNode>(
        "gait-orientation-filter",
    )
}
