//! `gait-parameter-estimator`: the parameter-estimator node as its own executable (same as `gait parameter-estimator`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-parameter-estimator",
    version,
    about = "gait/<device>/orientation + events -> steps, strides, bouts"
)]
struct Cli {
    #[command(flatten)]
    args: gait_parameter_estimator::node::ParameterEstimatorArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::exit_code(gait_parameter_estimator::node::run(cli.args).await)
}
