//! `tacood`: the command line. It only parses arguments and calls into `sim` and `perception`;
//! each subcommand lives in `src/commands/<name>.rs`.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Time-aligned cooperative object detection (TA-COOD) in a closed simulation loop:
/// SUMO traffic, ray-cast rotating LiDARs, StreamLTS perception, scoring.
///
/// Exit codes: 0 success, 1 runtime failure, 2 bad input (scenario, arguments, files).
#[derive(Parser)]
#[command(name = "tacood", version, about, long_about)]
struct Cli {
    /// Log level filter (error, warn, info, debug, trace), as RUST_LOG would take it.
    #[arg(long, global = true, default_value = "info")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Run(commands::run::Args),
    Bench(commands::bench::Args),
    Check(commands::check::Args),
    Detect(commands::detect::Args),
    Eval(commands::eval::Args),
    Generate(commands::generate::Args),
    Render(commands::render::Args),
    Sweep(commands::sweep::Args),
    Test(commands::test::Args),
    Train(commands::train::Args),
}

fn main() -> ExitCode {
    // Before any thread starts: a signal removes the temporaries, then ends the process.
    if let Err(e) = sim::cleanup::on_signals() {
        eprintln!("warning: temporaries may be left behind on a signal: {e}");
    }
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(&cli.log))
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    let result = match cli.command {
        Command::Run(a) => commands::run::main(a),
        Command::Bench(a) => commands::bench::main(a),
        Command::Check(a) => commands::check::main(a),
        Command::Detect(a) => commands::detect::main(a),
        Command::Eval(a) => commands::eval::main(a),
        Command::Generate(a) => commands::generate::main(a),
        Command::Render(a) => commands::render::main(a),
        Command::Sweep(a) => commands::sweep::main(a),
        Command::Test(a) => commands::test::main(a),
        Command::Train(a) => commands::train::main(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(commands::exit_code(&e))
        }
    }
}
