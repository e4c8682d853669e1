//! The engine of the duet editor, everything but the window:
//!
//! - [`scene`]: the scene document (two characters' start histories and keyposes, the user's
//!   root edits), plain data saved as JSON, with validation;
//! - [`document`]: the open scene with undo and redo, a revision that changes on every change,
//!   and the unsaved-changes flag;
//! - [`storage`]: atomic saves (temporary file, flush, rename), loading with clear errors,
//!   autosave and recovery;
//! - [`worker`]: the inference thread, which streams the in-between of both characters chunk
//!   by chunk, drops a request as soon as a newer one arrives, and falls back to interpolation
//!   when the network fails;
//! - [`track`]: the motion of the current revision, built from the worker's events;
//! - [`defaults`]: the compiled-in sparring model and default scene;
//! - [`bench`](mod@bench): the edit-to-first-chunk latency, also printed by
//!   `cargo run -p duet-engine --example edit_latency -- [EDITS] [--json]`.
//!
//! A typical frame of the editor: apply the user's edits to the [`Document`]; when its
//! revision changed, [`Worker::submit`] a [`Request::from_scene`] and start a new [`Track`]
//! for it (keeping the old one on show past where the new one has reached); then
//! [`Worker::poll`] and [`Track::apply`] each event.

pub mod bench;
pub mod defaults;
pub mod document;
pub mod partner;
pub mod posing;
pub mod scene;
pub mod storage;
pub mod track;
pub mod worker;

pub use document::Document;
pub use scene::{Keypose, RootEdit, SceneDoc, SceneEdit, SceneError, Who};
pub use storage::{Autosave, StorageError};
pub use track::Track;
pub use worker::{BuiltModel, Event, ModelSource, Request, Worker};
