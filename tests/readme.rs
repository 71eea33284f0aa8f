//! The README stays true to the command line: every `surfcast` command it
//! shows (in its shell blocks and in its text) parses, and every option it
//! names is an option of surfcast's (or of the few other tools it quotes).
//! The commands are parsed, not run: most read `../shared/data` or files of
//! the reader's own.

use clap::{CommandFactory, Parser};
use surfcast::cli::Cli;

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).expect("README.md is readable")
}

/// The commands of the README's shell blocks (continuation lines joined,
/// comments cut) and of its inline code, with `cargo run --release --`
/// read as `surfcast`.
fn commands(readme: &str) -> Vec<String> {
    let (mut found, mut prose) = (Vec::new(), String::new());
    let mut in_block = false;
    let mut block = String::new();
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            if in_block {
                found.extend(block.replace("\\\n", " ").lines().map(str::to_string));
                block.clear();
            }
            in_block = !in_block;
            continue;
        }
        let text = if in_block { &mut block } else { &mut prose };
        text.push_str(line);
        text.push('\n');
    }
    // Inline code may wrap onto the next line.
    found.extend(prose.split('`').skip(1).step_by(2).map(|c| c.replace('\n', " ")));
    found
        .into_iter()
        .map(|c| {
            let c = c.trim();
            // A comment starts at " #" (not in `#SBATCH` or a colour).
            let c = c.find(" #").map_or(c, |i| &c[..i]).trim();
            c.strip_prefix("cargo run --release -- ").map(|rest| format!("surfcast {rest}")).unwrap_or(c.to_string())
        })
        .filter(|c| c.starts_with("surfcast "))
        .collect()
}

/// Whether a command is a synopsis, an elision or a name, not one to type:
/// `INPUT`, `[--frames N]`, `...`, a pipe or redirection, or a
/// subcommand's name alone.
fn is_synopsis(c: &str) -> bool {
    c.split_whitespace().count() <= 2 || c.contains('[') || c.contains("...") || c.contains('|') || c.contains('>') || {
        c.split_whitespace().any(|w| w.len() > 1 && w.chars().all(|ch| ch.is_ascii_uppercase() || ch == '_'))
    }
}

#[test]
fn every_command_the_readme_shows_parses() {
    let readme = readme();
    let all = commands(&readme);
    let typed: Vec<&String> = all.iter().filter(|c| !is_synopsis(c)).collect();
    // The README's set-up, sample and test lines, its figures, formats and
    // benchmarks: if fewer are found, the extraction broke.
    assert!(typed.len() >= 30, "only {} commands found: {typed:?}", typed.len());
    assert!(typed.iter().any(|c| c.starts_with("surfcast render assets/headsq_ct.scn")), "the sample render");
    let mut failures = Vec::new();
    for c in &typed {
        // Shell variables stand for numbers where the README uses them.
        let words = shlex::split(&c.replace("$SLURM_ARRAY_TASK_ID", "1").replace("$SLURM_ARRAY_TASK_COUNT", "4"))
            .unwrap_or_else(|| panic!("unbalanced quotes in {c:?}"));
        let asks_for_help = |e: &clap::Error| {
            matches!(e.kind(), clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion)
        };
        if let Err(e) =
            Cli::try_parse_from(&words).map(|_| ()).or_else(|e| if asks_for_help(&e) { Ok(()) } else { Err(e) })
        {
            failures.push(format!("{c}\n    {}", e.render().to_string().lines().next().unwrap_or("")));
        }
    }
    assert!(failures.is_empty(), "README commands that do not parse:\n{}", failures.join("\n"));
}

#[test]
fn every_option_the_readme_names_exists() {
    let cli = Cli::command();
    let mut known: Vec<String> = cli
        .get_subcommands()
        .flat_map(|s| s.get_arguments().filter_map(|a| a.get_long()).map(|l| format!("--{l}")).collect::<Vec<_>>())
        .collect();
    known.extend(["--help", "--version"].map(String::from));
    // Other tools' options that the README quotes: cargo's, Slurm's and
    // GDCM's.
    let others = ["--release", "--gres", "--cpus-per-task", "--time", "--array", "--raw", "--all-targets"];
    let readme = readme();
    let mut unknown: Vec<String> = Vec::new();
    for (i, _) in readme.match_indices("--") {
        let rest = &readme[i..];
        let end = 2 + rest[2..].find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '-')).unwrap_or(rest.len() - 2);
        let flag = rest[..end].trim_end_matches('-');
        let follows_word = readme[..i].chars().last().is_some_and(|ch| ch.is_ascii_alphanumeric() || ch == '-');
        if flag.len() > 2
            && !follows_word
            && flag.as_bytes()[2].is_ascii_lowercase()
            && !known.iter().any(|k| k == flag)
            && !others.contains(&flag)
        {
            unknown.push(flag.to_string());
        }
    }
    unknown.sort();
    unknown.dedup();
    assert!(unknown.is_empty(), "options the README names that surfcast lacks: {unknown:?}");
    // And each synopsis names its own subcommand's options.
    for c in commands(&readme).iter().filter(|c| is_synopsis(c)) {
        let Some(sub) = c.split_whitespace().nth(1).and_then(|name| cli.find_subcommand(name)) else { continue };
        for word in c.split(|ch: char| ch.is_whitespace() || "[]|,".contains(ch)) {
            let flag = word.split('=').next().unwrap_or("");
            if let Some(long) = flag.strip_prefix("--").filter(|l| !l.is_empty()) {
                assert!(
                    sub.get_arguments().any(|a| a.get_long() == Some(long)),
                    "{flag} is not an option of `surfcast {}`, in {c:?}",
                    sub.get_name()
                );
            }
        }
    }
}
