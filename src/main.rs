use clap::Parser;
use std::process::ExitCode;
use wheelopt::api::cli::{self, Cli, Command};

fn main() -> ExitCode {
    let args = Cli::parse();
    let result = match args.command.unwrap_or(Command::Serve) {
        Command::Openapi => {
            print!("{}", wheelopt::api::openapi::document());
            Ok(())
        }
        Command::Solve { file, overrides } => {
            cli::solve_file(&file, &overrides).map(|out| println!("{out}"))
        }
        Command::Sweep { file } => cli::sweep_file(&file).map(|out| println!("{out}")),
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
        command @ (Command::Serve | Command::Healthcheck) => {
            let runtime = match tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    eprintln!("wheelopt: cannot start the runtime: {e}");
                    return ExitCode::FAILURE;
                }
            };
            if matches!(command, Command::Healthcheck) {
                let mut addr = args.config.addr;
                if addr.ip().is_unspecified() {
                    addr.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
                }
                return if runtime.block_on(cli::probe(addr)) {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::FAILURE
                };
            }
            runtime.block_on(cli::serve(args.config))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wheelopt: {e}");
            ExitCode::from(2)
        }
    }
}
