//! `gait-event-detector`: the event-detector node as its own executable (same as `gait event-detector`).
fn main() -> std::process::ExitCode {
    gait_runtime::node_main::<gait_event_detector::EventDetectorNode>("gait-event-detector")
}
