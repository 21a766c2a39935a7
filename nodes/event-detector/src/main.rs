//! `gait-event-detector`: the event-detector node as its own executable (same as `gait event-detector`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-event-detector",
    version,
    about = "gait/<device>/orientation -> gait/<device>/events and gait/<device>/turns"
)]
struct Cli {
    #[command(flatten)]
    args: gait_event_detector::node::EventDetectorArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::exit_code(gait_event_detector::node::run(cli.args).await)
}
