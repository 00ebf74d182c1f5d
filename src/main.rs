//! The `swayfit` command line: simulate, measures, fit, serve, openapi.

use clap::Parser;
use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::in_flag_words(&format!("{e:#}")));
            ExitCode::from(2)
        }
    }
}
