//! `islc completions bash|zsh|fish|elvish|powershell` (clap_complete) and
//! `islc man [--dir DIR]` (clap_mangen): generated from the same clap definition as the parser,
//! so they never fall behind the options.

use super::{Cli, EXIT_OK, EXIT_USAGE};
use clap::CommandFactory;
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CompletionsArgs {
    /// The shell to print a completion script for
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(clap::Args, Debug)]
pub struct ManArgs {
    /// Write `islc.1` and one page per subcommand (`islc-check.1`, ...) into this directory
    /// instead of printing `islc.1` to stdout
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

/// The completion script for `shell`.
pub fn completion_script(shell: clap_complete::Shell) -> Vec<u8> {
    let mut cmd = Cli::command();
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut cmd, "islc", &mut out);
    out
}

/// The roff source of the `islc(1)` page.
pub fn man_page() -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    clap_mangen::Man::new(Cli::command()).render(&mut out)?;
    Ok(out)
}

pub fn run_completions(a: &CompletionsArgs) -> i32 {
    match std::io::stdout().lock().write_all(&completion_script(a.shell)) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("islc: error: cannot write the completion script: {e}");
            EXIT_USAGE
        }
    }
}

pub fn run_man(a: &ManArgs) -> i32 {
    let result = match &a.dir {
        Some(dir) => {
            std::fs::create_dir_all(dir).and_then(|()| clap_mangen::generate_to(Cli::command(), dir))
        }
        None => man_page().and_then(|page| std::io::stdout().lock().write_all(&page)),
    };
    match result {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("islc: error: cannot write the manual page: {e}");
            EXIT_USAGE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap_complete::Shell;

    fn script(shell: Shell) -> String {
        String::from_utf8(completion_script(shell)).unwrap_or_default()
    }

    #[test]
    fn completion_scripts_name_every_subcommand_and_check_formats() {
        let subcommands: Vec<String> =
            Cli::command().get_subcommands().map(|c| c.get_name().to_string()).collect();
        assert!(subcommands.iter().any(|s| s == "completions") && subcommands.iter().any(|s| s == "man"));
        for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
            let s = script(shell);
            for sub in &subcommands {
                assert!(s.contains(sub.as_str()), "{shell:?} completion lacks `{sub}`");
            }
            // Values of `check --format` are completed.
            assert!(s.contains("sarif") && s.contains("github"), "{shell:?} lacks --format values");
        }
        assert!(script(Shell::Bash).contains("complete -F _islc"));
        assert!(script(Shell::Zsh).starts_with("#compdef islc"));
        assert!(script(Shell::Fish).contains("complete -c islc"));
    }

    #[test]
    fn man_page_has_the_sections_and_subcommands() {
        let page = String::from_utf8(man_page().unwrap_or_default()).unwrap_or_default();
        assert!(page.contains(".TH islc 1"));
        for section in ["NAME", "SYNOPSIS", "DESCRIPTION", "SUBCOMMANDS"] {
            assert!(page.contains(&format!(".SH {section}")), "man page lacks {section}");
        }
        assert!(page.contains("islc\\-check") || page.contains("islc-check"));
    }

    #[test]
    fn man_dir_writes_one_page_per_subcommand() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert_eq!(run_man(&ManArgs { dir: Some(dir.path().to_path_buf()) }), EXIT_OK);
        for page in ["islc.1", "islc-check.1", "islc-verify.1", "islc-completions.1"] {
            let text = std::fs::read_to_string(dir.path().join(page)).unwrap_or_default();
            assert!(text.contains(".TH"), "{page} missing or empty");
        }
    }
}
