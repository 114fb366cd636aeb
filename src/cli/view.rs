//! `islc view DIR [--listen ADDR] [--export FILE] [--color auto|always|never]`: the viewer of
//! an `islc verify` results directory (`docs/src/commands/view.md`). Serves the page on
//! loopback (port 0: a free one) and prints `islc view: http://ADDR/` on stdout, until killed;
//! with `--export`, writes one self-contained HTML file instead and ends.
//!
//! Exit codes: 0 served until stopped, or the file written; 1 the results directory cannot be
//! read; 2 usage or I/O errors (the address cannot be bound, the file cannot be written).

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crate::diagnostic::render;
use crate::hj::memory::human_bytes;
use crate::serve::http::{Limits, Server};
use crate::source::SourceMap;
use crate::view::ResultsView;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// A results directory of `islc verify`
    pub dir: PathBuf,
    /// Address to listen on (port 0: a free port)
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: String,
    /// Write one self-contained HTML file (opens offline) instead of serving
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

pub fn run(a: &ViewArgs) -> i32 {
    let started = std::time::Instant::now();
    let view = match ResultsView::open(&a.dir) {
        Ok(v) => v,
        Err(d) => {
            eprint!("{}", render::human(&SourceMap::new(), &[*d], a.color.enabled()));
            return EXIT_ERRORS;
        }
    };
    if let Some(out) = &a.export {
        let written = crate::view::export(&view).and_then(|html| {
            super::fmt::write_atomic(out, &html)?;
            Ok(html.len())
        });
        return match written {
            Ok(n) => {
                println!("islc view: wrote {} ({})", out.display(), human_bytes(n as u64));
                EXIT_OK
            }
            Err(e) => {
                eprintln!("islc: error: cannot write `{}`: {e}", out.display());
                EXIT_USAGE
            }
        };
    }
    let app = crate::view::http::router(Arc::new(view));
    let server = match Server::start_app(&a.listen, 2, Limits::default(), app) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("islc: error: {e}");
            return EXIT_USAGE;
        }
    };
    println!("islc view: http://{}/", server.addr());
    eprintln!(
        "islc view: {} read in {:.2} s; Ctrl-C stops",
        a.dir.display(),
        started.elapsed().as_secs_f64()
    );
    let _ = std::io::stdout().flush();
    server.stop_on_signals("islc view: stopping");
    server.wait();
    EXIT_OK
}
