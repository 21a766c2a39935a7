//! `gait-replay`: the replay node as its own executable (same as `gait replay`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-replay",
    version,
    about = "Publishes an MCAP recording back onto the bus"
)]
struct Cli {
    #[command(flatten)]
    args: gait_replay::ReplayArgs,
}

fn main() -> std::process::ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::block_on_main(async {
        let outcome = gait_replay::run(cli.args).await?;
        eprintln!("replayed {} messages", outcome.messages);
        Ok(())
    })
}
