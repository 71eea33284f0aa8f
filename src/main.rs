use clap::Parser;
use surfcast::cli::{Cli, Command};

fn main() {
    // Rust ignores SIGPIPE, so a closed stdout (`surfcast info | head`)
    // would make the next print panic; like other command-line tools,
    // surfcast ends quietly instead (status 141 in the shell).
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => surfcast::commands::render(a),
        Command::Info(a) => surfcast::commands::info(a),
        Command::Bench(a) => surfcast::bench::run(a),
        Command::View(a) => surfcast::viewer::run(a, a.frames),
        Command::Completions(a) => surfcast::commands::completions(a),
        Command::Man(a) => surfcast::commands::man(a),
        Command::Turntable(a) => surfcast::figures::turntable::run(a),
        Command::Batch(a) => match surfcast::figures::batch::run(a) {
            Ok(0) => Ok(()),
            Ok(failed) => {
                eprintln!("surfcast: {failed} volume(s) failed (see above)");
                std::process::exit(1);
            }
            Err(e) => Err(e),
        },
    };
    if let Err(e) = result {
        eprintln!("surfcast: error: {e:#}");
        std::process::exit(1);
    }
}
