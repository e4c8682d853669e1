//! The engine of the duet editor, everything but the window: the scene document with undo and
//! redo, its storage (atomic saves, autosave, recovery), the inference worker that streams the
//! in-between of both characters chunk by chunk, the track that collects it, the compiled-in
//! default model and scene, and the edit-to-motion latency benchmark.

pub mod bench;
pub mod defaults;
pub mod document;
pub mod scene;
pub mod storage;
pub mod track;
pub mod worker;

pub use document::Document;
pub use scene::{Keypose, RootEdit, SceneDoc, SceneEdit, SceneError, Who};
pub use storage::{Autosave, StorageError};
pub use track::Track;
pub use worker::{Event, ModelSource, Request, Worker};
