//! `gait-foxglove-bridge`: the Foxglove bridge node as its own executable (same as `gait foxglove-bridge`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-foxglove-bridge",
    version,
    about = "The bus over the Foxglove WebSocket protocol (127.0.0.1:8765 by default)"
)]
struct Cli {
    #[command(flatten)]
    args: gait_foxglove_bridge::FoxgloveBridgeArgs,
}

fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::block_on_main(gait_foxglove_bridge::run(cli.args))
}
