//! Compiles `proto/smqt/telemetry.proto` (and `robust.proto`) with protox (a protobuf compiler in Rust: no system
//! `protoc`) into Rust types (prost-build) and writes its FileDescriptorSet, without source
//! info, for the logs to embed as the telemetry channels' schema.

use std::path::PathBuf;

use prost::Message as _;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "proto/smqt/telemetry.proto";
    // the all-double messages of earlier logs: Rust types for the reader, not in the schema
    let old = "proto/smqt/telemetry_f64.proto";
    // the robust layer's channel, in its own file: the six channels' schema stays as it was
    let robust = "proto/smqt/robust.proto";
    println!("cargo:rerun-if-changed={proto}");
    println!("cargo:rerun-if-changed={old}");
    println!("cargo:rerun-if-changed={robust}");
    let fds = protox::compile([proto], ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let mut embedded = fds.clone();
    for f in &mut embedded.file {
        f.source_code_info = None;
    }
    std::fs::write(
        out.join("telemetry_descriptor.bin"),
        embedded.encode_to_vec(),
    )?;
    let mut robust_fds = protox::compile([robust], ["proto"])?;
    for f in &mut robust_fds.file {
        f.source_code_info = None;
    }
    std::fs::write(
        out.join("robust_descriptor.bin"),
        robust_fds.encode_to_vec(),
    )?;
    prost_build::Config::new().compile_fds(protox::compile([proto, old, robust], ["proto"])?)?;
    Ok(())
}
