//! `aureole`: the one command-line front end of AUREOLE-R. Library crates return typed errors;
//! this binary turns them into messages (anyhow) and a non-zero exit status.
// The commands' doc comments are their `--help` text (clap), written for a terminal: `<method>`
// and `[schedule]` there are placeholders and a TOML table, not HTML or intra-doc links.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

use clap::{Parser, Subcommand};

mod cmd;
mod embedded;
mod figures;
mod records;
mod report;

/// AUREOLE-R: certified innovation rendering.
///
/// Generate labelled ray datasets from exact physical oracles, look at scenes, train visibility
/// priors and the future-teacher and counterfactual heads with burn, evaluate them, and run the
/// paper's studies (E1-E11), where the networks serve only as fallible controls behind the
/// fixed correction boundary and exact certificates delete terms. Every subcommand has its own
/// --help.
#[derive(Parser)]
#[command(name = "aureole", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    // Each subcommand's help is the doc comment of its Args struct.
    Demo(cmd::demo::Args),
    Datagen(cmd::datagen::Args),
    Scene(cmd::scene::Args),
    Render(cmd::render::Args),
    Train(cmd::train::Args),
    Eval(cmd::eval::Args),
    /// Run one of the paper's studies (E7, …): raw records, summary, table and figures.
    #[command(subcommand)]
    Study(cmd::study::Study),
    Reproduce(cmd::reproduce::Args),
    Report(cmd::report::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Datagen(a) => cmd::datagen::run(a),
        Command::Scene(a) => cmd::scene::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Study(s) => cmd::study::run(s),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Report(a) => cmd::report::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", describe(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// An error and its causes on one line, each cause only once: the library errors already name
/// their source in their own message (`{path}: {source}`), which `{:#}` would print again.
fn describe(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1).map(|c| c.to_string()) {
        if !out.contains(&cause) {
            out = format!("{out}: {cause}");
        }
    }
    out
}
