//! Logging as a ROS 2 node does it: every event goes to stderr and, while a node with rosout on exists in
//! the process, to `/rosout` as `rcl_interfaces/msg/Log`; `--ros-args --log-level [NAME:=]LEVEL` sets the
//! filter (NAME is a Rust module path such as `aeris_world` or `rustdds`, LEVEL one of ROS 2's severities).

use crate::args::{ArgsError, LogLevel};
use ros2_client::builtin_interfaces::Time;
use ros2_client::{Log, Publisher};
use std::cell::Cell;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex, OnceLock};
use tracing::field::{Field, Visit};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{reload, EnvFilter, Layer, Registry};

/// Without `RUST_LOG`: our crates at info, RustDDS and ros2-client at warnings, and off for the modules whose
/// only messages in normal runs are harmless: the teardown lines ("Cannot remove Reader/Writer", "Cannot
/// notify spin task to stop") and the discovery database's "Inconsistent topic update" for `/clock`
/// (ros2-client's spinner reads `/clock` as `builtin_interfaces/Time`, while ROS 2 and the world node publish
/// `rosgraph_msgs/Clock` there, so the two never match and RustDDS complains).
const DEFAULT_FILTER: &str = "info,rustdds=warn,ros2_client=warn,ros2_client::distributions=error,\
    rustdds::dds::pubsub=off,rustdds::discovery::discovery_db=off,ros2_client::node=off";

static FILTER: OnceLock<reload::Handle<EnvFilter, Registry>> = OnceLock::new();

/// The `/rosout` writer of this process's node and its logger name (`uav0.actor`, as rcl names it).
type RosoutSink = (Arc<Option<Publisher<Log>>>, String);
static ROSOUT: Mutex<Option<RosoutSink>> = Mutex::new(None);

thread_local! {
    /// Set while an event is being published on `/rosout`, so what the DDS stack logs meanwhile is not
    /// published again.
    static PUBLISHING: Cell<bool> = const { Cell::new(false) };
}

fn base_filter() -> EnvFilter {
    EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER))
}

/// Logging to stderr (filtered by `RUST_LOG`, or the default above) and to `/rosout`.
pub fn init_logging() {
    let (filter, handle) = reload::Layer::new(base_filter());
    let stderr = tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_ansi(false);
    if tracing_subscriber::registry().with(filter).with(stderr).with(RosoutLayer).try_init().is_ok() {
        let _ = FILTER.set(handle);
    }
}

/// Applies `--log-level` arguments over the base filter (a later one for the same logger wins).
pub fn apply_log_levels(levels: &[LogLevel]) -> Result<(), ArgsError> {
    if levels.is_empty() {
        return Ok(());
    }
    let mut filter = base_filter();
    for directive in levels.iter().filter_map(LogLevel::directive) {
        let parsed = directive.parse().map_err(|_| ArgsError::BadLogLevel(directive.clone()))?;
        filter = filter.add_directive(parsed);
    }
    if let Some(handle) = FILTER.get() {
        let _ = handle.reload(filter);
    }
    Ok(())
}

/// Makes `/rosout` the destination of this process's log events (from a node created with rosout on).
pub(crate) fn publish_rosout(writer: Arc<Option<Publisher<Log>>>, logger: String) {
    if let Ok(mut sink) = ROSOUT.lock() {
        *sink = Some((writer, logger));
    }
}

/// Stops publishing log events (the node is going away, and with it the participant).
pub(crate) fn stop_rosout() {
    if let Ok(mut sink) = ROSOUT.lock() {
        *sink = None;
    }
}

struct RosoutLayer;

impl<S: tracing::Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: Context<'_, S>) {
        let meta = event.metadata();
        // The DDS stack's own messages stay on stderr: publishing them could log again.
        if meta.target().starts_with("rustdds") || meta.target().starts_with("ros2_client") || PUBLISHING.get() {
            return;
        }
        let Ok(sink) = ROSOUT.try_lock() else { return };
        let Some((writer, logger)) = sink.as_ref() else { return };
        let Some(publisher) = writer.as_ref() else { return };
        let mut text = MessageText::default();
        event.record(&mut text);
        let level = match *meta.level() {
            tracing::Level::ERROR => Log::ERROR,
            tracing::Level::WARN => Log::WARN,
            tracing::Level::INFO => Log::INFO,
            _ => Log::DEBUG,
        };
        let log = Log {
            stamp: Time::now(),
            level,
            name: logger.clone(),
            msg: text.0,
            file: meta.file().unwrap_or_default().to_string(),
            function: meta.target().to_string(),
            line: meta.line().unwrap_or(0),
        };
        PUBLISHING.set(true);
        let _ = publisher.publish(log);
        PUBLISHING.set(false);
    }
}

/// The event's message, then its other fields as `name=value`.
#[derive(Default)]
struct MessageText(String);

impl Visit for MessageText {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        let sep = if self.0.is_empty() { "" } else { " " };
        if field.name() == "message" {
            let _ = write!(self.0, "{sep}{value:?}");
        } else {
            let _ = write!(self.0, "{sep}{}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        let sep = if self.0.is_empty() { "" } else { " " };
        if field.name() == "message" {
            let _ = write!(self.0, "{sep}{value}");
        } else {
            let _ = write!(self.0, "{sep}{}={value}", field.name());
        }
    }
}
