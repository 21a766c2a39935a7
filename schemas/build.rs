//! Compiles `proto/` with protox (pure Rust: no system `protoc`) and generates prost code from the
//! resulting descriptor set, which is also embedded so any message's schema can go into an MCAP file.
use std::path::PathBuf;

use prost::Message;

const FILES: &[&str] = &[
    "gait/v1/header.proto",
    "gait/v1/imu.proto",
    "gait/v1/calibration.proto",
    "gait/v1/orientation.proto",
    "gait/v1/gait.proto",
    "gait/v1/status.proto",
    "foxglove/Vector3.proto",
    "foxglove/Quaternion.proto",
    "foxglove/FrameTransform.proto",
    "foxglove/Log.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    let fds = protox::Compiler::new(["proto"])?
        .include_imports(true)
        .include_source_info(false)
        .open_files(FILES)?
        .file_descriptor_set();
    std::fs::write(out_dir.join("descriptor_set.bin"), fds.encode_to_vec())?;
    prost_build::Config::new()
        .enable_type_names()
        .compile_fds(fds)?;
    Ok(())
}
