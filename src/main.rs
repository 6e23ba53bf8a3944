//! The `vtol-sitl` command line: wiring only.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use sitl::airframe::{PAPER_VEHICLE_PATH, Vehicle};
use sitl::report::VehicleReport;

#[derive(Parser)]
#[command(
    name = "vtol-sitl",
    version,
    about = "SITL autopilot for a payload-releasing VTOL UAV"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Mass properties, inertia and hover rotor speeds of a vehicle in every payload
    /// configuration (all attached, each single release, all released).
    Vehicle {
        /// Vehicle file; default: sitl/vehicles/paper.toml (the built-in copy when the file is
        /// not there).
        file: Option<PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn load_vehicle(file: Option<PathBuf>) -> anyhow::Result<Vehicle> {
    Ok(match file {
        Some(path) => Vehicle::load(&path)?,
        None if std::path::Path::new(PAPER_VEHICLE_PATH).exists() => {
            Vehicle::load(PAPER_VEHICLE_PATH)?
        }
        None => Vehicle::paper(),
    })
}

/// Writes to stdout; a closed pipe (`| head`) is not an error.
fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Vehicle { file, json } => {
            let vehicle = load_vehicle(file)?;
            let report = VehicleReport::new(&vehicle);
            let text = if json {
                serde_json::to_string_pretty(&report).context("writing the report")? + "\n"
            } else {
                report.to_string()
            };
            write_stdout(&text)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vtol-sitl: {e:#}");
            ExitCode::FAILURE
        }
    }
}
