//! The inference worker: one thread, named `duet-inference`, owns the model. The editor sends it
//! requests (the scene at one revision) over a bounded channel and gets the motion back in
//! chunks over another, as each chunk is made.
//!
//! - A new request supersedes the running one: after every chunk the worker looks for newer
//!   commands, and when a request has arrived it drops the running one and starts the latest.
//! - A request that fails (an error, a non-finite output, a panic of the network code) ends in
//!   [`Event::Failed`] carrying the whole request in-betweened by the interpolation baseline, so
//!   the editor always has motion to show; the worker goes on with the next request.
//! - A worker thread that died is noticed by [`Worker::poll`] and [`Worker::wait_event`], which
//!   start a new one with the model that was in use ([`Event::Restarted`]).
//! - Opening a checkpoint that does not load (another file, another skeleton, a truncated or
//!   half-written file) reports [`Event::ModelFailed`] and keeps the model in use.

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use duet_data::JointMap;
use duet_motion::Skeleton;
use duet_motion::baselines::interpolate_features;
use duet_motion::features::Frame;
use duet_motion::separation::Contact;
use duet_nn::checkpoint;
use duet_nn::infer::{Inbetweener, Noise, ReachOptions};

use crate::scene::SceneDoc;

/// The worker thread's name.
pub const THREAD_NAME: &str = "duet-inference";
/// Commands waiting for the worker at most; more are kept on the editor's side, coalesced.
pub const COMMAND_CAPACITY: usize = 16;
/// Events waiting for the editor at most; the worker waits when the editor falls behind.
pub const EVENT_CAPACITY: usize = 256;

/// Where a model comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelSource {
    /// The model compiled into the program ([`crate::defaults::EMBEDDED_MODEL`]).
    Embedded,
    /// A checkpoint file (also one that training is writing: it is replaced by a rename, so a
    /// read sees one whole version).
    File(PathBuf),
    /// A model made by code rather than read from a file (a test's network that must fail in a
    /// way no checkpoint loader lets through).
    Built(BuiltModel),
}

/// Makes a model in memory, once at every (re)start of the worker.
#[derive(Clone)]
pub struct BuiltModel {
    label: String,
    make: Arc<dyn Fn() -> Result<Inbetweener, checkpoint::CheckpointError> + Send + Sync>,
}

impl BuiltModel {
    pub fn new(
        label: impl Into<String>,
        make: impl Fn() -> Result<Inbetweener, checkpoint::CheckpointError> + Send + Sync + 'static,
    ) -> Self {
        Self {
            label: label.into(),
            make: Arc::new(make),
        }
    }
}

/// Two built models are the same when they are one maker.
impl PartialEq for BuiltModel {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.make, &other.make)
    }
}

impl Eq for BuiltModel {}

impl std::fmt::Debug for BuiltModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BuiltModel")
            .field("label", &self.label)
            .finish_non_exhaustive()
    }
}

impl ModelSource {
    /// How the model is named in messages.
    pub fn label(&self) -> String {
        match self {
            ModelSource::Embedded => "embedded sparring model".into(),
            ModelSource::File(path) => path.display().to_string(),
            ModelSource::Built(built) => built.label.clone(),
        }
    }

    fn load(&self) -> Result<Inbetweener, checkpoint::CheckpointError> {
        match self {
            ModelSource::Embedded => Inbetweener::from_bytes(
                crate::defaults::EMBEDDED_MODEL,
                Path::new("<embedded sparring model>"),
            ),
            ModelSource::File(path) => Inbetweener::load(path),
            ModelSource::Built(built) => (built.make)(),
        }
    }
}

/// What to in-between: the scene at one revision.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub revision: u64,
    pub history: [Vec<Frame>; 2],
    /// Each keypose for both characters, and the frames since the previous one (or the
    /// history), as [`Inbetweener::inbetween`] takes them.
    pub keys: Vec<([Frame; 2], usize)>,
    pub use_refiner: bool,
    /// Some: sample the interaction latent from this seed (diversity); None: its mean.
    pub noise_seed: Option<u64>,
    /// Some: a blended model's share of its linear prior, 0 (the network alone) to 1 (the
    /// prior alone); None, or a model that is not a blend: the checkpoint's own.
    pub prior_share: Option<f32>,
    /// Take the overlap between the two bodies out of the generated frames.
    pub separate: bool,
    /// Contacts held over their frames (the scene's).
    pub contacts: Vec<Contact>,
}

impl Request {
    /// The request for a scene: its history and its keyposes as shown
    /// ([`SceneDoc::keypose_world`]), with the checkpoint's own prior share.
    pub fn from_scene(
        scene: &SceneDoc,
        revision: u64,
        use_refiner: bool,
        noise_seed: Option<u64>,
    ) -> Self {
        Self {
            revision,
            history: scene.history_frames(),
            keys: scene.keys(),
            use_refiner,
            noise_seed,
            prior_share: None,
            separate: true,
            contacts: scene.held_contacts(),
        }
    }

    /// Frames the request asks for at least (up to the last keypose).
    pub fn frames(&self) -> usize {
        self.keys.iter().map(|k| k.1).sum()
    }
}

/// What the worker reports.
// ModelReady is large and rare (once per model); the frequent chunk events are not.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Event {
    /// A model is loaded and used from now on.
    ModelReady {
        label: String,
        joint_map: JointMap,
        skeleton: Skeleton,
        /// Draw the arms and legs onto the frames' own hand and foot positions (the model's
        /// choice, `ModelConfig::reach_limbs`).
        reach_limbs: bool,
        /// A blended model's own share of its linear prior (`ModelConfig::prior_blend`); `None`
        /// for a model that is not a blend.
        prior_share: Option<f32>,
    },
    /// A model did not load; the previous model stays in use.
    ModelFailed { source: String, message: String },
    /// The next frames of a request. `start`: the index of the chunk's first frame after the
    /// history.
    Chunk {
        revision: u64,
        start: usize,
        frames: [Vec<Frame>; 2],
    },
    /// A keypose's segment is done: the generated frame count there, and each character's
    /// mean joint distance to the keypose (m).
    Reached {
        revision: u64,
        keypose: usize,
        frame: usize,
        distances: [f32; 2],
    },
    /// Keyposes whose two characters overlap by more than [`KEYPOSE_OVERLAP_M`]: separation
    /// leaves keyposes as they are, so these are the user's to fix. Sent, when there are any,
    /// before a request's first chunk: (keypose index, deepest overlap in m).
    Overlapping {
        revision: u64,
        keyposes: Vec<(usize, f32)>,
    },
    /// The request ran to its end.
    Finished { revision: u64 },
    /// The request failed; `fallback` is the whole request in-betweened by interpolation.
    Failed {
        revision: u64,
        message: String,
        fallback: [Vec<Frame>; 2],
    },
    /// The worker thread had stopped and was started again.
    Restarted { message: String },
}

/// A keypose's two characters overlapping deeper than this (m) is reported.
pub const KEYPOSE_OVERLAP_M: f32 = 0.01;

/// How the worker runs.
#[derive(Clone, Debug, Default)]
pub struct WorkerConfig {
    /// Threads for the network's maths (None: candle's default, all cores).
    pub threads: Option<usize>,
    pub reach: ReachOptions,
    /// Called on the inference thread after every event it sends: a window's repaint, so that
    /// a chunk is drawn as soon as it exists instead of at the next frame the window happened
    /// to draw.
    pub waker: Option<Waker>,
}

/// Wakes whoever reads the worker's events.
#[derive(Clone)]
pub struct Waker(Arc<dyn Fn() + Send + Sync>);

impl Waker {
    pub fn new(wake: impl Fn() + Send + Sync + 'static) -> Self {
        Self(Arc::new(wake))
    }

    fn wake(&self) {
        (self.0)();
    }
}

impl std::fmt::Debug for Waker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Waker")
    }
}

/// The sending side of the event channel: every send wakes the reader.
struct Events {
    tx: SyncSender<Event>,
    waker: Option<Waker>,
}

impl Events {
    /// Sends `event` and wakes the reader; `Gone` when the reader has dropped its end.
    fn send(&self, event: Event) -> Result<(), Gone> {
        self.tx.send(event).map_err(|_| Gone)?;
        if let Some(waker) = &self.waker {
            waker.wake();
        }
        Ok(())
    }
}

enum Command {
    Run(Request),
    Open {
        source: ModelSource,
        joints: Option<Vec<String>>,
    },
    /// Panics inside the request's guard, as a fault in the network code would.
    #[cfg(test)]
    PanicDuring(Request),
    /// Panics outside any guard: the thread dies.
    #[cfg(test)]
    Die,
}

/// The editor's handle on the inference thread.
#[derive(Debug)]
pub struct Worker {
    commands: SyncSender<Command>,
    events: Receiver<Event>,
    handle: Option<JoinHandle<()>>,
    config: WorkerConfig,
    /// The source of the model in use, kept by the thread, for a restart.
    source: Arc<Mutex<ModelSource>>,
    /// Commands the channel had no room for, oldest first; at most one request.
    overflow: Mutex<VecDeque<Command>>,
    /// The last request submitted and not yet finished or failed.
    running: Mutex<Option<Request>>,
    ready: VecDeque<Event>,
}

impl std::fmt::Debug for Command {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Command::Run(r) => write!(f, "Run(revision {})", r.revision),
            Command::Open { source, .. } => write!(f, "Open({})", source.label()),
            #[cfg(test)]
            Command::PanicDuring(_) => write!(f, "PanicDuring"),
            #[cfg(test)]
            Command::Die => write!(f, "Die"),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

impl Worker {
    /// Starts the worker thread, which loads the model and reports [`Event::ModelReady`] or
    /// [`Event::ModelFailed`].
    pub fn spawn(source: ModelSource) -> Self {
        Self::spawn_with(source, WorkerConfig::default())
    }

    pub fn spawn_with(source: ModelSource, config: WorkerConfig) -> Self {
        let shared = Arc::new(Mutex::new(source.clone()));
        let (commands, events, handle) = start(source, &shared, &config);
        Self {
            commands,
            events,
            handle,
            config,
            source: shared,
            overflow: Mutex::new(VecDeque::new()),
            running: Mutex::new(None),
            ready: VecDeque::new(),
        }
    }

    fn send(&self, command: Command) {
        let mut overflow = lock(&self.overflow);
        // Keep the order: nothing goes ahead of what is already waiting.
        while let Some(first) = overflow.pop_front() {
            match self.commands.try_send(first) {
                Ok(()) => {}
                Err(TrySendError::Full(c) | TrySendError::Disconnected(c)) => {
                    overflow.push_front(c);
                    break;
                }
            }
        }
        let command = if overflow.is_empty() {
            match self.commands.try_send(command) {
                Ok(()) => return,
                Err(TrySendError::Full(c) | TrySendError::Disconnected(c)) => c,
            }
        } else {
            command
        };
        if matches!(command, Command::Run(_)) {
            // Only the newest request matters.
            overflow.retain(|c| !matches!(c, Command::Run(_)));
        }
        overflow.push_back(command);
    }

    /// Asks for the motion of a scene revision. Never blocks; the running request, if any, is
    /// dropped after its current chunk.
    pub fn submit(&self, request: Request) {
        *lock(&self.running) = Some(request.clone());
        self.send(Command::Run(request));
    }

    /// Loads another model; the joints must be those of the model in use (the scene's).
    pub fn open_checkpoint(&self, source: ModelSource) {
        self.send(Command::Open {
            source,
            joints: None,
        });
    }

    /// Loads another model, which must have exactly these joints (the scene's).
    pub fn open_checkpoint_for(&self, source: ModelSource, joints: Vec<String>) {
        self.send(Command::Open {
            source,
            joints: Some(joints),
        });
    }

    #[cfg(test)]
    fn send_test(&self, command: Command) {
        if let Command::PanicDuring(r) = &command {
            *lock(&self.running) = Some(r.clone());
        }
        self.send(command);
    }

    /// Notes what an event means for the running request.
    fn note(&self, event: &Event) {
        if let Event::Finished { revision } | Event::Failed { revision, .. } = event {
            let mut running = lock(&self.running);
            if running.as_ref().is_some_and(|r| r.revision == *revision) {
                *running = None;
            }
        }
    }

    /// Starts a new thread when the old one has died, and says so.
    fn check_alive(&mut self) {
        if !self.handle.as_ref().is_none_or(JoinHandle::is_finished) {
            // Retry anything that did not fit while the thread was busy.
            let overflow = std::mem::take(&mut *lock(&self.overflow));
            for c in overflow {
                self.send(c);
            }
            return;
        }
        // Events it sent before dying come first.
        while let Ok(event) = self.events.try_recv() {
            self.note(&event);
            self.ready.push_back(event);
        }
        let why = match self.handle.take().map(JoinHandle::join) {
            Some(Err(payload)) => {
                format!("the inference worker stopped: {}", panic_message(&*payload))
            }
            Some(Ok(())) => "the inference worker stopped".into(),
            None => "the inference worker could not be started".into(),
        };
        let source = lock(&self.source).clone();
        let (commands, events, handle) = start(source, &self.source, &self.config);
        self.commands = commands;
        self.events = events;
        self.handle = handle;
        self.ready.push_back(Event::Restarted {
            message: why.clone(),
        });
        if let Some(request) = lock(&self.running).take() {
            self.ready.push_back(Event::Failed {
                revision: request.revision,
                message: why,
                fallback: fallback(&request),
            });
        }
        // Waiting commands go to the new thread (after the failed request: it is not retried).
        let overflow = std::mem::take(&mut *lock(&self.overflow));
        for c in overflow {
            if let Command::Run(r) = &c {
                *lock(&self.running) = Some(r.clone());
            }
            self.send(c);
        }
    }

    /// Every event that has arrived. Never blocks; restarts a dead worker.
    pub fn poll(&mut self) -> Vec<Event> {
        let mut out: Vec<Event> = self.ready.drain(..).collect();
        while let Ok(event) = self.events.try_recv() {
            self.note(&event);
            out.push(event);
        }
        self.check_alive();
        out.extend(self.ready.drain(..));
        out
    }

    /// The next event, waiting at most `timeout` (for tests and benchmarks).
    pub fn wait_event(&mut self, timeout: Duration) -> Option<Event> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(event) = self.ready.pop_front() {
                return Some(event);
            }
            self.check_alive();
            if let Some(event) = self.ready.pop_front() {
                return Some(event);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self
                .events
                .recv_timeout(left.min(Duration::from_millis(50)))
            {
                Ok(event) => {
                    self.note(&event);
                    return Some(event);
                }
                Err(RecvTimeoutError::Timeout) => {}
                // The thread is gone; give the join a moment to see it.
                Err(RecvTimeoutError::Disconnected) => std::thread::sleep(Duration::from_millis(1)),
            }
            if Instant::now() >= deadline {
                return None;
            }
        }
    }

    /// Whether a request is submitted and not yet finished or failed.
    pub fn is_busy(&self) -> bool {
        lock(&self.running).is_some()
    }

    #[cfg(test)]
    fn kill_for_test(&self) {
        self.send(Command::Die);
    }
}

type Started = (SyncSender<Command>, Receiver<Event>, Option<JoinHandle<()>>);

fn start(source: ModelSource, shared: &Arc<Mutex<ModelSource>>, config: &WorkerConfig) -> Started {
    let (commands, command_rx) = std::sync::mpsc::sync_channel(COMMAND_CAPACITY);
    let (event_tx, events) = std::sync::mpsc::sync_channel(EVENT_CAPACITY);
    let shared = Arc::clone(shared);
    let config = config.clone();
    let handle = std::thread::Builder::new()
        .name(THREAD_NAME.into())
        .spawn(move || {
            let mut state = State {
                model: None,
                refiner_default: true,
                commands: command_rx,
                events: Events {
                    tx: event_tx,
                    waker: config.waker.clone(),
                },
                source: shared,
                reach: config.reach.clone(),
            };
            let pool = config.threads.and_then(|n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n.max(1))
                    .thread_name(|i| format!("duet-inference-{i}"))
                    .build()
                    .ok()
            });
            match pool {
                Some(pool) => pool.install(|| state.run(source)),
                None => state.run(source),
            }
        })
        .ok();
    (commands, events, handle)
}

/// The interpolation baseline for a whole request: from the last history frame to each
/// keypose in turn. Non-finite poses are skipped (the previous pose is held instead), so the
/// fallback is always finite.
pub fn fallback(request: &Request) -> [Vec<Frame>; 2] {
    [0, 1].map(|c| {
        let finite = |f: &Frame| !f.is_empty() && f.iter().all(|j| j.is_finite());
        let mut last: Option<Frame> = request.history[c]
            .iter()
            .rev()
            .find(|f| finite(f))
            .cloned()
            .or_else(|| {
                request
                    .keys
                    .iter()
                    .map(|k| &k.0[c])
                    .find(|f| finite(f))
                    .cloned()
            });
        let mut out = Vec::with_capacity(request.frames());
        for (key, frames) in &request.keys {
            let Some(from) = last.clone() else {
                break;
            };
            let target = if finite(&key[c]) && key[c].len() == from.len() {
                key[c].clone()
            } else {
                from.clone()
            };
            if *frames > 0 {
                out.extend(interpolate_features(&from, &target, frames - 1));
                out.push(target.clone());
            }
            last = Some(target);
        }
        out
    })
}

struct State {
    model: Option<Inbetweener>,
    refiner_default: bool,
    commands: Receiver<Command>,
    events: Events,
    source: Arc<Mutex<ModelSource>>,
    reach: ReachOptions,
}

/// The editor is gone: stop.
struct Gone;

impl State {
    fn emit(&self, event: Event) -> Result<(), Gone> {
        self.events.send(event)
    }

    fn run(&mut self, source: ModelSource) {
        if self.open(source, None).is_err() {
            return;
        }
        let mut queue: VecDeque<Command> = VecDeque::new();
        loop {
            if queue.is_empty() {
                match self.commands.recv() {
                    Ok(c) => queue.push_back(c),
                    Err(_) => return,
                }
            }
            while let Ok(c) = self.commands.try_recv() {
                queue.push_back(c);
            }
            // Models open in order; of the requests only the newest runs.
            let mut latest = None;
            for command in queue.drain(..) {
                let done = match command {
                    Command::Run(r) => {
                        latest = Some(r);
                        Ok(())
                    }
                    Command::Open { source, joints } => self.open(source, joints),
                    #[cfg(test)]
                    Command::PanicDuring(r) => {
                        latest = None;
                        self.guarded(r, true, &mut VecDeque::new())
                    }
                    #[cfg(test)]
                    Command::Die => panic!("the worker was told to die"),
                };
                if done.is_err() {
                    return;
                }
            }
            if let Some(request) = latest
                && self.guarded(request, false, &mut queue).is_err()
            {
                return;
            }
        }
    }

    fn open(&mut self, source: ModelSource, joints: Option<Vec<String>>) -> Result<(), Gone> {
        let label = source.label();
        let joints = joints.or_else(|| self.model.as_ref().map(|m| m.joint_map().names.clone()));
        let loaded = catch_unwind(AssertUnwindSafe(|| source.load()))
            .map_err(|p| format!("loading panicked: {}", panic_message(&*p)))
            .and_then(|r| r.map_err(|e| e.to_string()))
            .and_then(|model| match &joints {
                Some(names) => {
                    checkpoint::check_skeleton(Path::new(&label), model.meta(), names)
                        .map_err(|e| e.to_string())?;
                    Ok(model)
                }
                None => Ok(model),
            });
        match loaded {
            Ok(model) => {
                let event = Event::ModelReady {
                    label,
                    joint_map: model.joint_map().clone(),
                    skeleton: model.meta().skeleton.clone(),
                    reach_limbs: model.meta().config.reach_limbs,
                    prior_share: model.prior_share(),
                };
                self.refiner_default = model.use_refiner;
                self.model = Some(model);
                *lock(&self.source) = source;
                self.emit(event)
            }
            Err(message) => self.emit(Event::ModelFailed {
                source: label,
                message,
            }),
        }
    }

    /// Runs a request with panics caught; commands that arrive meanwhile go to `queue`.
    fn guarded(
        &mut self,
        request: Request,
        #[allow(unused_variables)] panic: bool,
        queue: &mut VecDeque<Command>,
    ) -> Result<(), Gone> {
        let revision = request.revision;
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            #[cfg(test)]
            if panic {
                panic!("a fault injected into the network code");
            }
            self.execute(&request, queue)
        }));
        let message = match outcome {
            Ok(Ok(Outcome::Done)) => return self.emit(Event::Finished { revision }),
            Ok(Ok(Outcome::Superseded)) => return Ok(()),
            Ok(Ok(Outcome::Gone)) => return Err(Gone),
            Ok(Err(message)) => message,
            Err(payload) => format!("the network code panicked: {}", panic_message(&*payload)),
        };
        self.emit(Event::Failed {
            revision,
            message,
            fallback: fallback(&request),
        })
    }

    fn execute(
        &mut self,
        request: &Request,
        queue: &mut VecDeque<Command>,
    ) -> Result<Outcome, String> {
        let refiner_default = self.refiner_default;
        let Some(model) = self.model.as_mut() else {
            return Err("no model is loaded".into());
        };
        model.use_refiner = request.use_refiner && refiner_default;
        // A request without a share gets the checkpoint's own back.
        let own = model.model().config.prior_blend;
        model.set_prior_share(request.prior_share.unwrap_or(own));
        let model = &*model;
        let (commands, events) = (&self.commands, &self.events);
        let mut outcome = Outcome::Done;
        let revision = request.revision;
        let overlapping: Vec<(usize, f32)> = model
            .keypose_overlaps(&request.keys)
            .into_iter()
            .enumerate()
            .filter(|(_, depth)| *depth > KEYPOSE_OVERLAP_M)
            .collect();
        if !overlapping.is_empty()
            && events
                .send(Event::Overlapping {
                    revision,
                    keyposes: overlapping,
                })
                .is_err()
        {
            return Ok(Outcome::Gone);
        }
        let reach = ReachOptions {
            separate: request.separate,
            contacts: request.contacts.clone(),
            ..self.reach.clone()
        };
        let result = model.stream(
            request.history.clone(),
            &request.keys,
            &reach,
            Noise::from_seed(request.noise_seed),
            |chunk| {
                let mut sent = events.send(Event::Chunk {
                    revision,
                    start: chunk.start,
                    frames: chunk.frames.map(<[Frame]>::to_vec),
                });
                if let (Ok(()), Some((frame, distances))) = (&sent, chunk.reached) {
                    sent = events.send(Event::Reached {
                        revision,
                        keypose: chunk.keypose,
                        frame,
                        distances,
                    });
                }
                if sent.is_err() {
                    outcome = Outcome::Gone;
                    return ControlFlow::Break(());
                }
                // A newer request supersedes this one.
                loop {
                    match commands.try_recv() {
                        Ok(c) => {
                            let newer = matches!(c, Command::Run(_));
                            queue.push_back(c);
                            if newer {
                                outcome = Outcome::Superseded;
                            }
                        }
                        Err(TryRecvError::Empty) => break,
                        // The editor dropped its handle: finish nothing more.
                        Err(TryRecvError::Disconnected) => {
                            outcome = Outcome::Gone;
                            break;
                        }
                    }
                }
                if matches!(outcome, Outcome::Done) {
                    ControlFlow::Continue(())
                } else {
                    ControlFlow::Break(())
                }
            },
        );
        result.map_err(|e| e.to_string())?;
        Ok(outcome)
    }
}

enum Outcome {
    Done,
    Superseded,
    Gone,
}

#[cfg(test)]
mod tests {
    use super::*;

    const WAIT: Duration = Duration::from_secs(120);

    fn ready(worker: &mut Worker) {
        match worker.wait_event(WAIT) {
            Some(Event::ModelReady { .. }) => {}
            other => panic!("expected the model, got {other:?}"),
        }
    }

    fn request(revision: u64) -> Request {
        Request::from_scene(&crate::defaults::default_scene(), revision, true, None)
    }

    /// Waits for the end of a revision, skipping its chunks.
    fn outcome(worker: &mut Worker, revision: u64) -> Event {
        loop {
            match worker.wait_event(WAIT) {
                Some(e @ (Event::Finished { .. } | Event::Failed { .. })) if matches!(&e, Event::Finished { revision: r } | Event::Failed { revision: r, .. } if *r == revision) =>
                {
                    return e;
                }
                Some(_) => {}
                None => panic!("revision {revision} never ended"),
            }
        }
    }

    #[test]
    fn a_panic_in_the_network_code_falls_back_and_the_worker_goes_on() {
        let mut worker = Worker::spawn(ModelSource::Embedded);
        ready(&mut worker);
        let mut short = request(1);
        short.keys.truncate(1);
        worker.send_test(Command::PanicDuring(short.clone()));
        match outcome(&mut worker, 1) {
            Event::Failed {
                message, fallback, ..
            } => {
                assert!(message.contains("panicked"), "{message}");
                assert_eq!(fallback[0].len(), short.frames());
                assert!(fallback.iter().flatten().flatten().all(|j| j.is_finite()));
            }
            other => panic!("{other:?}"),
        }
        let mut next = short;
        next.revision = 2;
        worker.submit(next);
        assert!(matches!(
            outcome(&mut worker, 2),
            Event::Finished { revision: 2 }
        ));
    }

    #[test]
    fn a_dead_worker_is_restarted() {
        let mut worker = Worker::spawn(ModelSource::Embedded);
        ready(&mut worker);
        let mut r = request(3);
        r.keys.truncate(1);
        *lock(&worker.running) = Some(r.clone());
        worker.kill_for_test();
        let mut saw = (false, false);
        let deadline = Instant::now() + WAIT;
        while !(saw.0 && saw.1) && Instant::now() < deadline {
            for event in worker.poll() {
                match event {
                    Event::Restarted { message } => {
                        assert!(message.contains("told to die"), "{message}");
                        saw.0 = true;
                    }
                    Event::Failed {
                        revision: 3,
                        fallback,
                        ..
                    } => {
                        assert_eq!(fallback[1].len(), r.frames());
                        saw.1 = true;
                    }
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(saw.0 && saw.1, "{saw:?}");
        // The new thread loads the model again and serves requests.
        ready(&mut worker);
        r.revision = 4;
        worker.submit(r);
        assert!(matches!(
            outcome(&mut worker, 4),
            Event::Finished { revision: 4 }
        ));
    }

    #[test]
    fn the_fallback_is_the_interpolation_of_each_segment() {
        let scene = crate::scene::tests::scene();
        let mut r = Request::from_scene(&scene, 1, true, None);
        let f = fallback(&r);
        assert_eq!(f[0].len(), 60);
        // The keypose frames are the keyposes themselves.
        assert_eq!(f[0][29], r.keys[0].0[0]);
        assert_eq!(f[1][59], r.keys[1].0[1]);
        // Halfway to the first keypose: halfway between the positions.
        let (a, b) = (&r.history[0][19][0].position, &r.keys[0].0[0][0].position);
        assert!(f[0][14][0].position.distance(a.lerp(*b, 15.0 / 30.0)) < 1e-5);
        // Non-finite input still gives finite motion.
        r.history[0][19][0].position.x = f32::NAN;
        r.keys[1].0[0][2].up.y = f32::INFINITY;
        let f = fallback(&r);
        assert_eq!(f[0].len(), 60);
        assert!(f.iter().flatten().flatten().all(|j| j.is_finite()));
    }
}
