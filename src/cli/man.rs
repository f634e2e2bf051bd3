//! `dexmap completions` and `dexmap man`: a shell's completion script and the manual page, both
//! generated from the schema in `args.rs`.

use super::args::Cli;
use super::output_error;
use anyhow::Result;
use clap::CommandFactory;

pub(super) fn completions(shell: clap_complete::Shell) -> Result<()> {
    let mut text = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "dexmap", &mut text);
    out!("{}", String::from_utf8_lossy(&text));
    Ok(())
}

pub(super) fn man() -> Result<()> {
    let mut text = Vec::new();
    clap_mangen::Man::new(Cli::command())
        .render(&mut text)
        .map_err(output_error)?;
    out!("{}", String::from_utf8_lossy(&text));
    Ok(())
}
