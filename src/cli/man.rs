//! `dexmap completions` and `dexmap man`: a shell's completion script and the manual page, both
//! generated from the schema in `args.rs`.

use super::args::Cli;
use super::{output_error, InputError};
use anyhow::Result;
use clap::CommandFactory;

pub(super) fn completions(shell: clap_complete::Shell) -> Result<()> {
    let mut text = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "dexmap", &mut text);
    out!("{}", String::from_utf8_lossy(&text));
    Ok(())
}

/// dexmap(1), or with `command` that command's page, dexmap-<command>(1), which the first page's
/// list of commands names (seen: it named pages nothing wrote, so no option of any command was
/// in the manual).
pub(super) fn man(command: Option<&str>) -> Result<()> {
    let mut cmd = Cli::command().disable_help_subcommand(true);
    // Built, each command has its page's name: "dexmap-eval".
    cmd.build();
    let page = match command {
        None => cmd,
        Some(name) => match cmd.find_subcommand(name) {
            Some(sub) => sub.clone(),
            None => {
                let names: Vec<&str> = cmd.get_subcommands().map(|c| c.get_name()).collect();
                return Err(InputError(format!(
                    "man {name}: no such command; give one of {}, or none for dexmap's own page",
                    names.join(", ")
                ))
                .into());
            }
        },
    };
    let mut text = Vec::new();
    clap_mangen::Man::new(page)
        .render(&mut text)
        .map_err(output_error)?;
    out!("{}", String::from_utf8_lossy(&text));
    Ok(())
}
