//! `gait`: the user's entry point to the gait lab.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use gait_runtime::NodeCommand;

mod info;

#[derive(Parser)]
#[command(
    name = "gait",
    version,
    about = "Lumbar-IMU gait analysis on a Zenoh dataflow",
    long_about = "Lumbar-IMU gait analysis on a Zenoh dataflow.\n\nNodes exchange gait.v1 protobuf messages over Zenoh (keys gait/<device>/<stream>) and everything is recorded to MCAP, which Foxglove opens directly."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start a graph of nodes from a launch file (embedded router, supervision, ordered stop)
    Launch(gait_launcher::LaunchArgs),
    /// Record the bus (gait/** by default) to an MCAP file
    Record(gait_recorder::RecordArgs),
    /// Publish a recording back onto the bus with its original timing
    Replay(gait_replay::ReplayArgs),
    /// Convert an IMU CSV to a recording, or publish it live
    Import(gait_import::ImportArgs),
    /// The serial-bridge node: a sensor unit on a serial port or TCP -> gait/<device>/imu/raw
    Bridge(gait_serial_bridge::node::BridgeArgs),
    /// A simulated sensor unit on a pseudo-terminal or TCP (firmware protocol, known truth, link faults)
    Sim(gait_sensor_sim::SimArgs),
    /// Allan deviation of a unit at rest: noise terms per axis, plot, and the filter's noise model
    Noise(gait_analysis::noise::NoiseArgs),
    /// The calibrator node: gait/<device>/imu/raw -> imu/calibrated (calibration file, axis mapping)
    Calibrator(NodeCommand<gait_calibrator::CalibratorArgs>),
    /// In-field calibration from a move-and-hold session: accelerometer and gyroscope fits, verdict, calibration file
    Calibrate(gait_analysis::calibrate::CalibrateArgs),
    /// The orientation-filter node: gait/<device>/imu/calibrated -> orientation, tf (pelvis in Foxglove's 3D panel)
    OrientationFilter(NodeCommand<gait_orientation_filter::OrientationFilterArgs>),
    /// The event-detector node: gait/<device>/orientation -> events (initial/final contacts, side) and turns
    EventDetector(NodeCommand<gait_event_detector::EventDetectorArgs>),
    /// The parameter-estimator node: orientation + events -> steps, strides, walking bouts
    ParameterEstimator(NodeCommand<gait_parameter_estimator::ParameterEstimatorArgs>),
    /// The Foxglove bridge: every gait/** stream over the Foxglove WebSocket protocol (127.0.0.1:8765)
    FoxgloveBridge(gait_foxglove_bridge::FoxgloveBridgeArgs),
    /// Per-sample orientation of a recording or IMU CSV (t_s,q_w,q_x,q_y,q_z) with the node's filter
    Orientation(gait_analysis::orientation::OrientationArgs),
    /// Orientation errors against an optical reference (BROAD metrics) for every filter
    OrientationEval(gait_analysis::orientation::EvalArgs),
    /// Gait analysis of a recording or IMU CSV: events, steps, strides, walking bouts, pelvis angles over the gait cycle
    Analyze(gait_analysis::analyze::AnalyzeArgs),
    /// One self-contained HTML report of a session (a recording, an IMU CSV or an analysis JSON)
    Report(gait_analysis::report::ReportArgs),
    /// `gait analyze` against reference systems (mobgap-lab format: INDIP and Stereophoto)
    AnalyzeEval(gait_analysis::eval::EvalArgs),
    /// The session catalogue: list and filter the recordings of a folder (an SQLite index rebuilt from the files)
    Sessions(gait_catalogue::SessionsArgs),
    /// Rewrite a killed recorder's .mcap.part (or a damaged file) into a complete recording
    Recover {
        /// The unfinished file (e.g. recordings/20260101-100000_lb01.mcap.part)
        input: PathBuf,
        /// Output [default: the input without .part, or INPUT.recovered.mcap]
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Replace the output if it exists
        #[arg(long)]
        overwrite: bool,
    },
    /// Show what a recording holds: topics, schemas, message counts, time span, metadata
    Info(info::InfoArgs),
    /// Write the self-contained FileDescriptorSet (with all imports) of a message, or list them
    Schema {
        /// Fully qualified message name, e.g. gait.v1.ImuRaw (omit to list all)
        name: Option<String>,
        /// Output file [default: NAME.fds.bin]
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

async fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Launch(args) => gait_launcher::run(args).await,
        Command::Record(args) => {
            let outcome = gait_recorder::run(args).await?;
            gait_recorder::print_outcome(&outcome);
            Ok(())
        }
        Command::Replay(args) => {
            let outcome = gait_replay::run(args).await?;
            eprintln!("replayed {} messages", outcome.messages);
            Ok(())
        }
        Command::Import(args) => {
            let summary = gait_import::run(args).await?;
            eprintln!("imported {summary}");
            Ok(())
        }
        Command::Recover {
            input,
            output,
            overwrite,
        } => {
            let output = output.unwrap_or_else(|| default_recovered(&input));
            let r = gait_io::recover(&input, &output, overwrite)?;
            eprintln!(
                "recovered {} messages and {} metadata records into {}",
                r.messages,
                r.metadata_records,
                output.display(),
            );
            if let Some(first) = &r.stopped_at {
                eprintln!(
                    "lost: {} damaged chunks, {} bytes passed over, {} intact messages of a channel declared only in a lost chunk (first damage: {first})",
                    r.damaged_chunks, r.skipped_bytes, r.undeclared_messages
                );
            }
            if let Some(lost) = r.lost_messages.filter(|&n| n > 0) {
                eprintln!(
                    "lost: {lost} of the messages the file's summary counts are not in {} (in the damaged chunks)",
                    output.display()
                );
            }
            if r.missing_messages > 0 {
                eprintln!(
                    "missing: {} messages numbered by their publishers between recovered ones are not in {} (lost with the damage, or before they were recorded)",
                    r.missing_messages,
                    output.display()
                );
            }
            Ok(())
        }
        Command::Info(args) => info::run(&args),
        Command::Noise(args) => {
            let terms =
                tokio::task::spawn_blocking(move || gait_analysis::noise::run(&args)).await??;
            for (axis, t) in terms {
                let f = |v: Option<f64>| v.map_or("—".to_owned(), |v| format!("{v:.3e}"));
                eprintln!(
                    "{axis:<12} random walk {:>10}  bias instability {:>10}  rate random walk {:>10}",
                    f(t.random_walk),
                    f(t.bias_instability),
                    f(t.rate_random_walk)
                );
            }
            Ok(())
        }
        Command::Calibrator(args) => {
            gait_runtime::runner::run::<gait_calibrator::CalibratorNode>(args).await
        }
        Command::Calibrate(args) => {
            let file =
                tokio::task::spawn_blocking(move || gait_analysis::calibrate::run(&args)).await??;
            eprintln!(
                "calibration ok: {} poses (spread {:.2}); accelerometer residual {:.4} m/s², gyroscope residual {:.4}",
                file.poses,
                file.pose_spread,
                file.accelerometer.residual_rms,
                file.gyroscope.residual_rms
            );
            for w in &file.warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
        Command::OrientationFilter(args) => {
            gait_runtime::runner::run::<gait_orientation_filter::OrientationFilterNode>(args).await
        }
        Command::EventDetector(args) => {
            gait_runtime::runner::run::<gait_event_detector::EventDetectorNode>(args).await
        }
        Command::ParameterEstimator(args) => {
            gait_runtime::runner::run::<gait_parameter_estimator::ParameterEstimatorNode>(args)
                .await
        }
        Command::FoxgloveBridge(args) => gait_foxglove_bridge::run(args).await,
        Command::Orientation(args) => {
            let summary =
                tokio::task::spawn_blocking(move || gait_analysis::orientation::run(&args))
                    .await??;
            eprintln!("{summary}");
            Ok(())
        }
        Command::OrientationEval(args) => {
            let results =
                tokio::task::spawn_blocking(move || gait_analysis::orientation::evaluate(&args))
                    .await??;
            gait_io::print(&gait_analysis::orientation::format_table(&results))
        }
        Command::Analyze(args) => {
            // With the JSON on standard output, the table goes to standard error.
            let json_on_stdout = args.json.as_deref().is_some_and(gait_io::is_stdio);
            let table =
                tokio::task::spawn_blocking(move || gait_analysis::analyze::run(&args)).await??;
            if json_on_stdout {
                eprint!("{table}");
            } else {
                gait_io::print(&table)?;
            }
            Ok(())
        }
        Command::Sessions(args) => {
            let listing = tokio::task::spawn_blocking(move || gait_catalogue::run(&args)).await??;
            gait_io::print(&listing.table)?;
            for w in &listing.warnings {
                eprintln!("{w}");
            }
            Ok(())
        }
        Command::Report(args) => {
            let summary =
                tokio::task::spawn_blocking(move || gait_analysis::report::run(&args)).await??;
            eprintln!("{summary}");
            Ok(())
        }
        Command::AnalyzeEval(args) => {
            let results =
                tokio::task::spawn_blocking(move || gait_analysis::eval::evaluate(&args)).await??;
            gait_io::print(&gait_analysis::eval::format_table(&results))
        }
        Command::Bridge(args) => gait_serial_bridge::node::run(args).await,
        Command::Sim(args) => {
            tokio::task::spawn_blocking(move || gait_sensor_sim::run(&args).map(|_| ())).await?
        }
        Command::Schema { name, output } => schema(name, output),
    }
}

fn schema(name: Option<String>, output: Option<PathBuf>) -> anyhow::Result<()> {
    let Some(name) = name else {
        let pool = gait_schemas::pool()?;
        let names: String = pool
            .all_messages()
            .map(|m| format!("{}\n", m.full_name()))
            .collect();
        return gait_io::print(&names);
    };
    let bytes = gait_schemas::schema_for(&name)?;
    let output = output.unwrap_or_else(|| PathBuf::from(format!("{name}.fds.bin")));
    std::fs::write(&output, &bytes)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", output.display()))?;
    eprintln!("wrote {} ({} bytes)", output.display(), bytes.len());
    Ok(())
}

fn default_recovered(input: &std::path::Path) -> PathBuf {
    let text = input.to_string_lossy();
    match text.strip_suffix(".part") {
        Some(base) if !std::path::Path::new(base).exists() => PathBuf::from(base),
        _ => {
            let stem = text.trim_end_matches(".part").trim_end_matches(".mcap");
            PathBuf::from(format!("{stem}.recovered.mcap"))
        }
    }
}

fn main() -> ExitCode {
    gait_runtime::init_logging();
    let cli = Cli::parse();
    // The recorder's memory stays flat over a day with one arena (as gait-recorder).
    if matches!(cli.command, Command::Record(_)) {
        gait_runtime::one_malloc_arena();
    }
    // A reader that quits early (`gait info FILE | head`) is not a failure.
    gait_runtime::block_on_main(async {
        match run(cli).await {
            Err(e) if gait_io::is_stdout_closed(&e) => Ok(()),
            result => result,
        }
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_command_line_is_well_formed() {
        // clap checks duplicate names and conflicting options only when a command is built.
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
