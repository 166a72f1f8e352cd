//! `jampipe completions SHELL`: the shell's completion script, on stdout.

use clap::CommandFactory;

/// Print a completion script for SHELL (subcommands, options, file arguments).
///
/// bash: `jampipe completions bash > ~/.local/share/bash-completion/completions/jampipe`;
/// zsh: write `_jampipe` into a directory of $fpath; fish:
/// `jampipe completions fish > ~/.config/fish/completions/jampipe.fish`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The shell.
    shell: clap_complete::Shell,
}

pub fn run(args: Args) -> crate::Result<()> {
    let mut cmd = super::Cli::command();
    let mut out = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, "jampipe", &mut out);
    use std::io::Write;
    std::io::stdout().write_all(&out).map_err(|e| crate::Error::Io {
        path: "stdout".into(),
        source: e,
    })
}
