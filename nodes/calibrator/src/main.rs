//! `gait-calibrator`: the calibrator node as its own executable (same as `gait calibrator`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-calibrator",
    version,
    about = "gait/<device>/imu/raw -> gait/<device>/imu/calibrated"
)]
struct Cli {
    #[command(flatten)]
    args: gait_calibrator::node::CalibratorArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::exit_code(gait_calibrator::node::run(cli.args).await)
}
