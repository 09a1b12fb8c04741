use clap::Parser;
use std::process::ExitCode;
use wheelopt::api::cli::{self, Cli, Command};

/// The async runtime that `serve` and `healthcheck` run on.
fn runtime() -> Option<tokio::runtime::Runtime> {
    match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => Some(rt),
        Err(e) => {
            eprintln!("wheelopt: cannot start the runtime: {e}");
            None
        }
    }
}

fn main() -> ExitCode {
    let args = Cli::parse();
    let command = args.command.unwrap_or(Command::Serve {
        config: args.config,
    });
    if !matches!(command, Command::Serve { .. }) {
        cli::log_from_env();
    }
    let result = match command {
        Command::Openapi => {
            print!("{}", wheelopt::api::openapi::document());
            Ok(())
        }
        Command::Solve { file, overrides } => {
            cli::solve_file(&file, &overrides).map(|out| println!("{out}"))
        }
        Command::Sweep { file } => cli::sweep_file(&file).map(|out| println!("{out}")),
        Command::Fleet { file } => cli::fleet_file(&file).map(|out| println!("{out}")),
        Command::Plot { file, output } => cli::plot_file(&file).and_then(|svg| match output {
            Some(path) => {
                std::fs::write(&path, svg).map_err(|e| cli::CliError::Write(path.clone(), e))
            }
            None => {
                print!("{svg}");
                Ok(())
            }
        }),
        Command::Bench {
            repeat,
            json,
            starts,
            discretization,
        } => cli::bench(repeat, json, starts, discretization).map(|out| print!("{out}")),
        Command::Healthcheck { mut addr } => {
            if addr.ip().is_unspecified() {
                addr.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
            }
            let healthy = runtime().is_some_and(|rt| rt.block_on(cli::probe(addr)));
            return if healthy {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            };
        }
        Command::Serve { config } => match runtime() {
            Some(rt) => rt.block_on(cli::serve(config)),
            None => return ExitCode::FAILURE,
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wheelopt: {e}");
            ExitCode::from(2)
        }
    }
}
