use clap::Parser;
use surfcast::cli::{Cli, Command};

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => surfcast::commands::render(a),
        Command::Info(a) => surfcast::commands::info(a),
        Command::Bench(a) => surfcast::bench::run(a),
        Command::View(a) => surfcast::viewer::run(a, a.frames),
    };
    if let Err(e) = result {
        eprintln!("surfcast: error: {e:#}");
        std::process::exit(1);
    }
}
