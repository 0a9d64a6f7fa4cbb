//! # dom-dashboard — a live, read-only web view of a dom rig
//!
//! `dom serve dashboard --http 127.0.0.1:8090` (or `dom run --dashboard`) serves one
//! page that shows a run as it happens — obstacles, valid passages, the pivot path and the
//! path set, the object's contour, the feedback points and their targets, the end-effectors,
//! d(O, E) and d(r, E); the phase and the constraint activation vector; time plots of the
//! tracking error, the target error, the object–obstacle and end-effector–obstacle distances
//! and the local path width; and the live services from their liveliness tokens. A replayed
//! recording (`dom replay`) looks the same, since it travels on the same keys.
//!
//! * [`state`] — what the page shows, versioned so a client gets only what changed;
//! * [`server`] — Zenoh subscribers and the axum server (`/`, `/app.js`, `/style.css`,
//!   `/state`, `/events` as Server-Sent Events).
//!
//! The page is plain HTML, JavaScript and CSS in `assets/`, compiled into the binary; it
//! exposes what it drew as `window.domState` (counts of drawn items and plot samples) so a
//! headless browser can check it.

pub mod server;
pub mod state;

pub use server::{bind, serve, DashboardOptions};
