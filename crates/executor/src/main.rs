//! `facegear`: the binary. Glue only — it parses arguments and wires the planner, the core and
//! the executor's own modules (sweep runner, dataset, plots) together, and maps failures to
//! exit codes: 0 success, 2 bad input (naming the field), 1 anything else, 130 interrupted.

mod basins;
mod bifurcation_pass;
mod bifurcations;
mod branch_plot;
mod chain;
mod cli;
mod continuation_report;
mod continue_cmd;
mod dataset;
mod estimate;
mod export;
mod failure;
mod handover;
mod html;
mod job;
mod manifest;
mod merge_cmd;
mod multistart;
mod output;
mod plot;
mod plot_cmd;
mod report;
mod response_cmd;
mod signals;
mod slurm;
mod stability;
mod stability_report;
mod sweep;
mod two_parameter;
mod unit;
mod view;

use std::process::ExitCode;

use clap::Parser;

use crate::failure::exit_code;

fn main() -> ExitCode {
    signals::die_quietly_on_sigpipe();
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints usage errors (exit 2) and --help/--version (exit 0) itself.
            let code = e.exit_code();
            let _ = e.print();
            return ExitCode::from(code as u8);
        }
    };
    let result = match cli.command {
        cli::Command::Response(args) => response_cmd::run(&args),
        cli::Command::Sweep(args) => sweep::run(&args),
        cli::Command::Continue(args) => continue_cmd::run(&args),
        cli::Command::Stability(args) => stability::run(&args),
        cli::Command::Plot(args) => plot_cmd::run(&args),
        cli::Command::Report(args) => report::run(&args),
        cli::Command::Merge(args) => merge_cmd::merge(&args),
        cli::Command::Slurm(args) => slurm::run(&args),
        cli::Command::Export(args) => export::run(&args),
        cli::Command::Bifurcations(args) => bifurcations::run(&args),
        cli::Command::Basins(args) => basins::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("facegear: error: {err:#}");
            ExitCode::from(exit_code(&err))
        }
    }
}
