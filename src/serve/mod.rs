//! `islc serve`: the intersection manager. Offline tubes of every route are computed (or read
//! from the cache) before the manager says ready; then each request is admitted or refused
//! against the reservations still active, one at a time in arrival order, at the lowest
//! priority (`docs/src/commands/serve.md`).
//!
//! - [`engine`]: routes, frames and time shifts, the [`engine::Manager`] state machine, the
//!   situation cache and the search for a later departure, written against the
//!   [`engine::Admission`] (decide one newcomer) and [`engine::Store`] (record an answer) traits;
//! - [`db`]: the SQLite store (WAL, every answer committed before it is sent, restored on start);
//! - [`http`]: the HTTP + JSON API (hyper and axum on tokio), one admission worker behind a FIFO queue;
//! - [`metrics`]: Prometheus counters and the latency histogram;
//! - [`auth`]: the bearer token of the mutating endpoints.

pub mod admit;
pub mod auth;
pub mod db;
pub mod engine;
pub mod http;
pub mod metrics;
pub mod traffic;

#[cfg(test)]
mod tests;
