//! `gait-orientation-filter`: the orientation-filter node as its own executable (same as `gait orientation-filter`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-orientation-filter",
    version,
    about = "gait/<device>/imu/calibrated -> gait/<device>/orientation and gait/<device>/tf"
)]
struct Cli {
    #[command(flatten)]
    args: gait_orientation_filter::node::OrientationFilterArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::exit_code(gait_orientation_filter::node::run(cli.args).await)
}
