use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = dexmap::cli::Cli::parse();
    match dexmap::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dexmap: error: {e:#}");
            ExitCode::from(dexmap::cli::exit_code(&e))
        }
    }
}
