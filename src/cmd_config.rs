//! `stereopilot config`: the config file of `run --config`, printed or checked.

use std::path::PathBuf;

use anyhow::Result;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Print a commented config file with every key and its default.
    Example,
    /// Check a config file and print the settings it gives `run` (JSON), with where each
    /// value comes from.
    Check {
        /// The TOML file.
        file: PathBuf,
    },
}

pub fn run(a: Args, cli: &clap::Command) -> Result<()> {
    match a.action {
        Action::Example => crate::out!("{}", crate::config::example(cli))?,
        Action::Check { file } => {
            let settings = crate::config::check(cli, &file)?;
            crate::outln!(
                "{}",
                serde_json::to_string_pretty(&settings).expect("JSON of plain values")
            )?;
        }
    }
    Ok(())
}
