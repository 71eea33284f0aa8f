use clap::Parser;
use surfcast::cli::{Cli, Command};

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => surfcast::commands::render(a),
        Command::Info(a) => surfcast::commands::info(a),
        Command::Bench(a) => surfcast::bench::run(a),
        Command::View(_) => Err(anyhow::anyhow!("the viewer is not built yet")),
    };
    if let Err(e) = result {
        eprintln!("surfcast: error: {e:#}");
        std::process::exit(1);
    }
}
