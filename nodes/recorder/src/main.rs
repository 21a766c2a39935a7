//! `gait-recorder`: the recorder node as its own executable (same as `gait record`).
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "gait-recorder",
    version,
    about = "Records gait/** from the bus to MCAP"
)]
struct Cli {
    #[command(flatten)]
    args: gait_recorder::RecordArgs,
}

fn main() -> std::process::ExitCode {
    gait_runtime::one_malloc_arena();
    gait_runtime::init_logging();
    let cli = Cli::parse();
    gait_runtime::block_on_main(async {
        let outcome = gait_recorder::run(cli.args).await?;
        gait_recorder::print_outcome(&outcome);
        Ok(())
    })
}
