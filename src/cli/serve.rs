//! `islc serve FILE [--listen ADDR] [--db PATH] [--cache DIR | --no-cache]
//! [--grid AXIS=N,... | --grid-scale F] [--accuracy ...] [--http-threads N] [--max-connections N] [--idle-timeout S] [--suggest-within S]
//! [--max-memory SIZE] [--no-fast-path] [--no-sub-windows] [--inline-solves] [--token-file FILE]`
//!
//! The intersection manager (`docs/src/commands/serve.md`): checks the file, listens, loads or
//! computes every route's offline tube (`/health` says `loading` with progress meanwhile),
//! restores the database, says ready and admits requests until killed. Prints
//! `islc serve: listening on http://ADDR` and `islc serve: ready` on stdout.
//!
//! Exit codes: 1 errors in the file, the database or the tubes; 2 usage or I/O errors (the file
//! cannot be read, the address cannot be bound, a bad flag).

use super::verify::AccuracyArg;
use super::{ColorChoice, EXIT_ERRORS, EXIT_USAGE};
use crate::check::hir::Hir;
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic, render};
use crate::driver::{CacheChoice, Scenario};
use crate::serve::admit::Routes;
use crate::serve::db::Db;
use crate::serve::engine::Manager;
use crate::serve::http::{Limits, Server};
use std::io::Write;
use std::path::PathBuf;

/// The scenario a manager serves (or a traffic client replays): the file, its grid and scheme.
#[derive(clap::Args, Debug)]
pub struct ScenarioArgs {
    /// The `.isl` file whose vehicles are the routes
    pub file: PathBuf,
    /// Offline-tube cache directory [default: as `islc verify`]
    #[arg(long, conflicts_with = "no_cache")]
    pub cache: Option<PathBuf>,
    /// Do not read or write the tube cache
    #[arg(long)]
    pub no_cache: bool,
    /// Override grid node counts, e.g. `x=21,y=21`
    #[arg(long, conflicts_with = "grid_scale")]
    pub grid: Option<String>,
    /// Scale every axis' node count by F (rounded, at least 2; 0 < F <= 100)
    #[arg(long)]
    pub grid_scale: Option<f64>,
    /// Numerical scheme preset
    #[arg(long, value_enum, default_value = "high")]
    pub accuracy: AccuracyArg,
    /// Refuse to start when the tubes' memory estimate exceeds this size (e.g. `4G`)
    #[arg(long, value_parser = crate::hj::memory::parse_bytes)]
    pub max_memory: Option<u64>,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

impl ScenarioArgs {
    /// Check the file, apply the grid override, check the memory estimate, open the cache and
    /// plan every route; diagnostics go to stderr, and a failure is the exit code.
    pub fn routes(&self) -> Result<(Hir, Routes), i32> {
        let color = self.color.enabled();
        let grid = crate::driver::grid_override(self.grid.as_deref(), self.grid_scale).map_err(|msg| {
            eprintln!("islc: error: {msg}");
            EXIT_USAGE
        })?;
        let opts = crate::driver::LoadOptions { grid, max_memory: self.max_memory };
        let scenario =
            crate::driver::load(&self.file, &opts).map_err(|e| super::print_load_error(&e, color))?;
        let Scenario { map, hir, warnings, .. } = scenario;
        let print = |ds: &[Diagnostic]| {
            if !ds.is_empty() {
                eprint!("{}", render::human(&map, ds, color));
            }
        };
        print(&warnings);
        let cache = match CacheChoice::from_flags(self.no_cache, self.cache.as_deref()).open() {
            Ok((cache, warning)) => {
                print(warning.as_slice());
                cache
            }
            Err(d) => {
                print(&[*d]);
                return Err(EXIT_ERRORS);
            }
        };
        let accuracy: crate::hj::Accuracy = self.accuracy.into();
        if accuracy.for_corridors() != accuracy {
            print(&[crate::verify::error::accuracy_raised_warning(accuracy, &[])]);
        }
        match Routes::new(&hir, accuracy, cache) {
            Ok(r) => Ok((hir, r)),
            Err(ds) => {
                print(&ds);
                Err(EXIT_ERRORS)
            }
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Address to listen on (`127.0.0.1:0` picks a free port)
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub listen: String,
    /// The reservations database (SQLite) [default: `<file stem>.serve.db` in the current directory]
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// HTTP worker threads (admissions are decided by one worker whatever this is)
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub http_threads: u16,
    /// Connections served at once; one more is answered 503 `busy` [default: 8192, or what the
    /// open-files limit allows]
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_connections: Option<u32>,
    /// Seconds a connection may stay without sending a whole request head before it is closed
    #[arg(long, default_value_t = 30.0)]
    pub idle_timeout: f64,
    /// How far after a refused departure to search for one that would be admitted (seconds,
    /// whole samples; 0 turns the search off) [default: the horizon]
    #[arg(long)]
    pub suggest_within: Option<f64>,
    /// Decide every request by the solve (the online pass and corridor against the
    /// reservations), never by the fast path (a route's corridor without danger, admitted when
    /// it is clear of every reservation)
    #[arg(long)]
    pub no_fast_path: bool,
    /// The fast path tries only each route's whole departure window, not its sub-windows (a
    /// corridor per run of `min` samples, computed at start-up and cached)
    #[arg(long)]
    pub no_sub_windows: bool,
    /// Decide a request that needs a solve in turn, holding the queue until its solve ends
    /// (by default it waits for its solve on a thread of its own, behind a provisional hold,
    /// while the requests after it are answered)
    #[arg(long)]
    pub inline_solves: bool,
    /// File holding the token that `POST /requests` and `DELETE /reservations/{id}` need
    /// (`Authorization: Bearer <token>`; at least 16 characters); required to listen beyond
    /// loopback [default: the `ISLC_TOKEN` environment variable, else no token]
    #[arg(long)]
    pub token_file: Option<PathBuf>,
}

pub fn run(a: &ServeArgs) -> i32 {
    if let Some(s) = a.suggest_within
        && !(s.is_finite() && s >= 0.0)
    {
        eprintln!("islc: error: invalid --suggest-within {s}: give a number of seconds ≥ 0");
        return EXIT_USAGE;
    }
    let token = match crate::serve::auth::configured(a.token_file.as_deref()) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("islc: error[{}]: {msg}", Code::E0803);
            return EXIT_USAGE;
        }
    };
    // Refused before any work when the address is known to be beyond loopback (a host name is
    // checked again once bound).
    if token.is_none()
        && let Ok(addrs) = std::net::ToSocketAddrs::to_socket_addrs(a.listen.as_str())
        && addrs.into_iter().any(|x| !x.ip().is_loopback())
    {
        return refuse_open(&a.listen);
    }
    let (_, mut routes) = match a.scenario.routes() {
        Ok(r) => r,
        Err(code) => return code,
    };
    routes.fast_path = !a.no_fast_path;
    routes.sub_windows = !a.no_sub_windows;
    // Ready without them: they are computed in the background once loaded (below).
    routes.defer_sub_windows();
    // The database first (its lock, its scenario, whether it can be written): a manager that
    // cannot own it is refused before it listens or computes a tube.
    let file = &a.scenario.file;
    let db_path = a.db.clone().unwrap_or_else(|| {
        let stem =
            file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "islc".into());
        PathBuf::from(format!("{stem}.serve.db"))
    });
    let db_error = |e: &dyn std::fmt::Display| {
        eprintln!("islc: error[{}]: database `{}`: {e}", Code::E0802, db_path.display());
        EXIT_ERRORS
    };
    let db = match Db::open(&db_path, &routes.scenario_key()) {
        Ok(db) => db,
        Err(e) => return db_error(&e),
    };
    let infos = routes.infos();
    let restored = match db.restore(|n| infos.iter().position(|r| r.name == n)) {
        Ok(r) => r,
        Err(e) => return db_error(&e),
    };
    if !(a.idle_timeout.is_finite() && a.idle_timeout > 0.0 && a.idle_timeout <= 86_400.0) {
        eprintln!("islc: error: invalid --idle-timeout {}: give seconds in (0, 86400]", a.idle_timeout);
        return EXIT_USAGE;
    }
    let mut limits =
        Limits { idle_timeout: std::time::Duration::from_secs_f64(a.idle_timeout), ..Limits::default() };
    if let Some(n) = a.max_connections {
        limits.max_connections = n as usize;
        limits.explicit = true;
    }
    let secured = token.is_some();
    let server = match Server::start_secured(&a.listen, a.http_threads as usize, limits, token) {
        Ok(s) => s,
        Err(msg) => {
            eprintln!("islc: error: {msg}");
            return EXIT_USAGE;
        }
    };
    if !secured && !server.addr().ip().is_loopback() {
        return refuse_open(&server.addr().to_string());
    }
    println!("islc serve: listening on http://{}", server.addr());
    if !limits.explicit && server.limits().max_connections < limits.max_connections {
        eprintln!(
            "islc serve: note: at most {} connections at once (the open-files limit allows no more)",
            server.limits().max_connections
        );
    }
    if secured {
        eprintln!(
            "islc serve: requests and cancellations need the token (`Authorization: Bearer`); reads are open"
        );
    }
    server.stop_on_signals("islc serve: stopping: answering the requests already queued");
    let _ = std::io::stdout().flush();
    let shared = server.shared();
    shared.set_routes(routes.infos(), routes.frame(), routes.scenario_key());
    let loaded = routes.load(|done, total, current| {
        shared.set_progress(done, total, current);
        if !current.is_empty() {
            eprintln!("islc serve: route {current} ({}/{total})", done + 1);
        }
    });
    if let Err(e) = loaded.and_then(|()| routes.map().map(|m| shared.set_map(m))) {
        let d = e.into_diagnostic();
        eprintln!("islc: error[{}]: {}", d.code, d.message);
        return EXIT_ERRORS;
    }
    // The departure sub-windows' corridors (one corridor pass each) are computed on another
    // thread after the manager is ready; the fast path uses each route's once it is in the cache.
    if routes.fast_path && routes.sub_windows {
        let mut twin = routes.twin();
        let spawned = std::thread::Builder::new().name("islc-sub-windows".into()).spawn(move || {
            let done = twin.compute_sub_windows(|route, n| {
                eprintln!("islc serve: route {route}: {n} departure sub-window(s) for the fast path");
            });
            if let Err(e) = done {
                eprintln!("islc serve: warning: the departure sub-windows were not computed: {e}");
            }
        });
        if let Err(e) = spawned {
            eprintln!("islc serve: warning: the departure sub-windows were not computed: {e}");
        }
    }
    let frame = routes.frame();
    let suggest = match a.suggest_within {
        Some(s) => ((s / frame.step) + 1e-9).floor() as usize,
        None => frame.samples.saturating_sub(1),
    };
    eprintln!(
        "islc serve: {} route(s); database {} ({} active reservation(s), latest time {})",
        infos.len(),
        db_path.display(),
        restored.active.len(),
        restored.latest.map_or("none".into(), |t| format!("{t} s"))
    );
    let manager = Manager::new(routes, db, infos, frame, restored, suggest).solve_aside(!a.inline_solves);
    println!("islc serve: ready");
    let _ = std::io::stdout().flush();
    server.serve(manager);
    eprintln!("islc serve: stopped");
    super::EXIT_OK
}

/// Without a token any client that reaches the port could request and cancel reservations, so
/// the manager listens beyond loopback only with one.
fn refuse_open(listen: &str) -> i32 {
    eprintln!(
        "islc: error[{}]: --listen {listen} is beyond this machine, and the manager has no token: any client \
         that reaches it could request and cancel reservations\n  = help: give one with --token-file FILE \
         or {} (e.g. `openssl rand -base64 32 > token`), or listen on 127.0.0.1",
        Code::E0803,
        crate::serve::auth::ENV
    );
    EXIT_USAGE
}
