//! The manager's database: SQLite (bundled) in WAL mode, `synchronous = FULL`.
//!
//! Every answer is written, with the reservation it made, in one transaction that commits
//! before the answer is sent ([`Db::record`]); a restarted manager (after a crash or SIGKILL
//! included) reads back the active reservations with their corridor cells, every answer (a
//! retried id gets its answer again) and the latest time answered ([`Db::restore`]).
//!
//! **One owner.** [`Db::open`] first takes an exclusive lock on `<db>.lock` (an advisory
//! `flock`, released by the kernel when the holder exits, SIGKILL included) and writes its pid
//! there: a second manager on the same database is refused at start, naming the holder, before
//! it could interleave its answers with the first's. A database that cannot be written
//! (a read-only file or directory) is refused at start too, not after it said ready, and the
//! restored metadata is validated (`latest` a finite time, at least every answered one).
//!
//! Tables:
//! - `meta(key, value)`: `scenario` (a hash of the served routes, grid and sampling: a database
//!   written for another scenario is refused) and `latest` (the latest time answered);
//! - `answers(seq, id, route, earliest, answer)`: every answer, as its JSON;
//! - `reservations(id, seq, route, origin, dep_lo, dep_hi, arr_lo, arr_hi, samples, nx, ny,
//!   cells, hash, active, ended)`: every admitted reservation with its corridor cells in its own
//!   frame (little-endian f32), `active = 0` once it expired (`ended = 'expired'`) or was
//!   cancelled (`ended = 'cancelled'`).

use super::engine::{Answer, Reservation, Restored, Store, cells_hash};
use ndarray::Array3;
use rusqlite::{Connection, OpenFlags, OptionalExtension, params};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Bumped when the schema changes.
pub const SCHEMA_VERSION: i64 = 1;

pub struct Db {
    conn: Connection,
    /// The lock file, locked for as long as this manager runs.
    _lock: std::fs::File,
}

#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("{0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error(
        "the database was written for another scenario (routes, grid or sampling differ): serve it with the file it was made for, or give another --db"
    )]
    OtherScenario,
    #[error("the database has schema version {0}, this islc reads version {SCHEMA_VERSION}")]
    Schema(i64),
    #[error("the database is damaged: {0}")]
    Damaged(String),
    #[error(
        "the database is in use by another manager ({}, lock file `{}`): stop it, or give this one another --db",
        .holder.map_or("pid unknown".to_string(), |p| format!("pid {p}")),
        .lock.display()
    )]
    InUse { holder: Option<u32>, lock: PathBuf },
    #[error("its lock file `{}` cannot be created or locked: {source}", .lock.display())]
    Lock { lock: PathBuf, source: std::io::Error },
    #[error(
        "the database cannot be written (a read-only file, directory or file system): the manager records every answer before it sends it"
    )]
    ReadOnly,
}

/// The lock file of the database at `path`: `<path>.lock`.
pub fn lock_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".lock");
    path.with_file_name(name)
}

/// Take the exclusive lock of the database at `path` and write this process's pid into it.
fn lock(path: &Path) -> Result<std::fs::File, DbError> {
    let lock = lock_path(path);
    let err = |source| DbError::Lock { lock: lock.clone(), source };
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&lock)
        .map_err(err)?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = f.read_to_string(&mut text);
            return Err(DbError::InUse { holder: text.trim().parse().ok(), lock });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(err(e)),
    }
    f.set_len(0).map_err(err)?;
    f.rewind().map_err(err)?;
    writeln!(f, "{}", std::process::id()).map_err(err)?;
    f.sync_all().map_err(err)?;
    Ok(f)
}

impl Db {
    /// Open (or create) the database for the scenario named `scenario`.
    pub fn open(path: &Path, scenario: &str) -> Result<Db, DbError> {
        Db::open_with(path, scenario, OpenFlags::default())
    }

    /// [`Db::open`] with SQLite's open flags (a test opens read-only as SQLite does by itself
    /// when the file cannot be written).
    pub(super) fn open_with(path: &Path, scenario: &str, flags: OpenFlags) -> Result<Db, DbError> {
        let lock = lock(path)?;
        let conn = Connection::open_with_flags(path, flags)?;
        // SQLite opens a file it cannot write read-only without a word: every answer would fail.
        if conn.is_readonly(rusqlite::MAIN_DB).unwrap_or(true) {
            return Err(DbError::ReadOnly);
        }
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        let mode: String = conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(DbError::Damaged(format!("journal mode {mode}, expected wal")));
        }
        conn.execute_batch(
            "PRAGMA synchronous = FULL;
             CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
             CREATE TABLE IF NOT EXISTS answers (
                 seq INTEGER PRIMARY KEY, id TEXT NOT NULL UNIQUE, route TEXT NOT NULL,
                 earliest REAL NOT NULL, answer TEXT NOT NULL);
             CREATE TABLE IF NOT EXISTS reservations (
                 id TEXT PRIMARY KEY, seq INTEGER NOT NULL, route TEXT NOT NULL, origin REAL NOT NULL,
                 dep_lo REAL NOT NULL, dep_hi REAL NOT NULL, arr_lo REAL NOT NULL, arr_hi REAL NOT NULL,
                 samples INTEGER NOT NULL, nx INTEGER NOT NULL, ny INTEGER NOT NULL,
                 cells BLOB NOT NULL, hash BLOB NOT NULL,
                 active INTEGER NOT NULL, ended TEXT);",
        )?;
        let get = |k: &str| -> Result<Option<String>, rusqlite::Error> {
            conn.query_row("SELECT value FROM meta WHERE key = ?1", [k], |r| r.get(0)).optional()
        };
        match get("schema")? {
            None => {
                conn.execute("INSERT INTO meta VALUES ('schema', ?1)", [SCHEMA_VERSION.to_string()])?;
            }
            Some(v) if v == SCHEMA_VERSION.to_string() => {}
            Some(v) => return Err(DbError::Schema(v.parse().unwrap_or(-1))),
        }
        match get("scenario")? {
            None => {
                conn.execute("INSERT INTO meta VALUES ('scenario', ?1)", [scenario])?;
            }
            Some(s) if s == scenario => {}
            Some(_) => return Err(DbError::OtherScenario),
        }
        // A write now, not at the first request: a database that cannot be written is refused
        // before the manager says ready.
        conn.execute("INSERT OR REPLACE INTO meta VALUES ('schema', ?1)", [SCHEMA_VERSION.to_string()])
            .map_err(|e| match e.sqlite_error_code() {
                Some(rusqlite::ErrorCode::ReadOnly) => DbError::ReadOnly,
                _ => DbError::Sqlite(e),
            })?;
        Ok(Db { conn, _lock: lock })
    }

    /// What a restarted manager starts from; `route_index` maps a stored route name to the
    /// route's index (`None`: the route is gone, which the scenario check rules out).
    pub fn restore(&self, route_index: impl Fn(&str) -> Option<usize>) -> Result<Restored, DbError> {
        let latest: Option<String> = self
            .conn
            .query_row("SELECT value FROM meta WHERE key = 'latest'", [], |r| r.get(0))
            .optional()?;
        // A time that is not finite (`NaN` compares false with everything) would turn the
        // time-goes-forward check off.
        let latest = match latest {
            None => None,
            Some(s) => Some(
                s.parse::<f64>()
                    .ok()
                    .filter(|t| t.is_finite())
                    .ok_or_else(|| DbError::Damaged(format!("latest time `{s}` is not a finite number")))?,
            ),
        };
        let mut answers: Vec<Answer> = Vec::new();
        let mut st = self.conn.prepare("SELECT answer FROM answers ORDER BY seq")?;
        for row in st.query_map([], |r| r.get::<_, String>(0))? {
            let text = row?;
            let a: Answer =
                serde_json::from_str(&text).map_err(|e| DbError::Damaged(format!("an answer: {e}")))?;
            answers.push(a);
        }
        if let Some(a) = answers.iter().max_by(|a, b| a.earliest_departure.total_cmp(&b.earliest_departure)) {
            let t = a.earliest_departure;
            if latest.is_none_or(|l| l < t) || !t.is_finite() {
                return Err(DbError::Damaged(format!(
                    "latest time {} is before answer `{}` at {t}",
                    latest.map_or("(none)".to_string(), |l| l.to_string()),
                    a.id
                )));
            }
        }
        let mut active = Vec::new();
        let mut st = self.conn.prepare(
            "SELECT id, seq, route, origin, dep_lo, dep_hi, arr_lo, arr_hi, samples, nx, ny, cells, hash
             FROM reservations WHERE active = 1 ORDER BY seq",
        )?;
        let rows = st.query_map([], |r| {
            Ok((
                r.get::<_, String>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, String>(2)?,
                [r.get::<_, f64>(3)?, r.get(4)?, r.get(5)?, r.get(6)?, r.get(7)?],
                [r.get::<_, i64>(8)?, r.get(9)?, r.get(10)?],
                r.get::<_, Vec<u8>>(11)?,
                r.get::<_, Vec<u8>>(12)?,
            ))
        })?;
        for row in rows {
            let (id, seq, route, t, dims, blob, hash) = row?;
            let route = route_index(&route)
                .ok_or_else(|| DbError::Damaged(format!("reservation {id}: route `{route}`")))?;
            let dims: Vec<usize> = dims.iter().map(|&d| usize::try_from(d).unwrap_or(0)).collect();
            let n: usize = dims.iter().product();
            if n == 0 || blob.len() != 4 * n {
                return Err(DbError::Damaged(format!(
                    "reservation {id}: {} bytes of cells for {dims:?}",
                    blob.len()
                )));
            }
            let values: Vec<f32> =
                blob.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            let cells = Array3::from_shape_vec((dims[0], dims[1], dims[2]), values)
                .map_err(|e| DbError::Damaged(format!("reservation {id}: {e}")))?;
            let h = cells_hash(&cells);
            if hash.as_slice() != h.as_slice() {
                return Err(DbError::Damaged(format!(
                    "reservation {id}: its corridor cells do not match their checksum"
                )));
            }
            active.push(Reservation {
                id,
                seq: u64::try_from(seq).unwrap_or(0),
                route,
                origin: t[0],
                departure: [t[1], t[2]],
                arrival: [t[3], t[4]],
                cells: Arc::new(cells),
                hash: h,
            });
        }
        Ok(Restored { latest, answers, active })
    }

    fn record_tx(
        &mut self,
        answer: &Answer,
        admitted: Option<&Reservation>,
        expired: &[String],
        latest: f64,
    ) -> Result<(), rusqlite::Error> {
        let tx = self.conn.transaction()?;
        let json = serde_json::to_string(answer).unwrap_or_default();
        tx.execute(
            "INSERT INTO answers (seq, id, route, earliest, answer) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![answer.seq as i64, answer.id, answer.route, answer.earliest_departure, json],
        )?;
        for id in expired {
            tx.execute("UPDATE reservations SET active = 0, ended = 'expired' WHERE id = ?1", [id])?;
        }
        if let Some(r) = admitted {
            let mut blob = Vec::with_capacity(4 * r.cells.len());
            for v in r.cells.iter() {
                blob.extend_from_slice(&v.to_le_bytes());
            }
            let (s, nx, ny) = r.cells.dim();
            tx.execute(
                "INSERT INTO reservations
                 (id, seq, route, origin, dep_lo, dep_hi, arr_lo, arr_hi, samples, nx, ny, cells, hash, active)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, 1)",
                params![
                    r.id,
                    r.seq as i64,
                    answer.route,
                    r.origin,
                    r.departure[0],
                    r.departure[1],
                    r.arrival[0],
                    r.arrival[1],
                    s as i64,
                    nx as i64,
                    ny as i64,
                    blob,
                    r.hash.to_vec()
                ],
            )?;
        }
        tx.execute("INSERT OR REPLACE INTO meta VALUES ('latest', ?1)", [format!("{latest:?}")])?;
        tx.commit()
    }
}

impl Store for Db {
    fn record(
        &mut self,
        answer: &Answer,
        admitted: Option<&Reservation>,
        expired: &[String],
        latest: f64,
    ) -> Result<(), String> {
        self.record_tx(answer, admitted, expired, latest).map_err(|e| e.to_string())
    }

    fn cancel(&mut self, id: &str) -> Result<(), String> {
        self.conn
            .execute(
                "UPDATE reservations SET active = 0, ended = 'cancelled' WHERE id = ?1 AND active = 1",
                [id],
            )
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
}
