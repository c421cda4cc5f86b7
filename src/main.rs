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
            eprintln!("error: {}", error_chain(&e));
            ExitCode::from(commands::exit_code(&e))
        }
    }
}

/// `e` and its causes joined by ": ", leaving out a cause whose text a message before it
/// already holds (an error that prints its source, and also returns it as its source).
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if msg.contains(&s) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&s);
    }
    msg
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read f.yaml: {source}")]
    struct Read {
        source: std::io::Error,
    }

    /// A cause the message already prints is not printed again; context and new causes are.
    #[test]
    fn error_chain_prints_each_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(Read { source: io }).context("loading the bench model");
        assert_eq!(error_chain(&e), "loading the bench model: cannot read f.yaml: no such file");
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_chain(&e), "outer: inner");
    }
}
