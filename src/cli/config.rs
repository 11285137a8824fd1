//! `tactool config show`: the effective controller configuration, as the
//! TOML `--config` reads.
use super::episode::ControllerArgs;

#[derive(Debug, clap::Subcommand)]
pub enum ConfigCommand {
    /// Print the effective configuration (preset, file and flags applied) as TOML.
    Show(ControllerArgs),
}

pub fn run(c: &ConfigCommand) -> anyhow::Result<i32> {
    match c {
        ConfigCommand::Show(a) => {
            print!("{}", a.resolve()?.to_toml());
            Ok(0)
        }
    }
}
