//! `gait-serial-bridge`: the serial-bridge node as its own executable (same as `gait bridge`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-serial-bridge",
    version,
    about = "Sensor unit (serial/Bluetooth/TCP) -> gait/<device>/imu/raw"
)]
struct Cli {
    #[command(flatten)]
    args: gait_serial_bridge::node::BridgeArgs,
}

fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::block_on_main(gait_serial_bridge::node::run(cli.args))
}
