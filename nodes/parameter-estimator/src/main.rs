//! `gait-parameter-estimator`: the parameter-estimator node as its own executable (same as `gait parameter-estimator`).
fn main() -> std::process::ExitCode {
    gait_runtime::node_main::<gait_parameter_estimator::ParameterEstimatorNode>(
        "gait-parameter-estimator",
    )
}
