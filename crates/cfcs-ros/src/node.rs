//! What both nodes share at their edges: the DDS context (honouring `ROS_DOMAIN_ID` and
//! localhost-only discovery, which ros2-client ignores by itself), QoS profiles, names,
//! logging to `tracing` and `/rosout`, throttled warnings, shutdown signals and atomic files.

use std::collections::HashMap;
use std::io::Write;
use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder, Topic, GUID};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel;
use ros2_client::{
    Context, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Server, ServiceMapping,
    Subscription,
};

use crate::args::RosArgs;
use crate::msg::{RosService, RosType};
use crate::params::{Params, Spec};

/// The domain id from `ROS_DOMAIN_ID` (default 0; 0..=232 as ROS 2 allows).
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => {
            let d: u16 = s
                .trim()
                .parse()
                .with_context(|| format!("ROS_DOMAIN_ID={s:?} is not a number"))?;
            if d > 232 {
                bail!("ROS_DOMAIN_ID={d} is out of range 0..=232");
            }
            Ok(d)
        }
        _ => Ok(0),
    }
}

/// Whether discovery is limited to this host (`ROS_LOCALHOST_ONLY=1` or
/// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, as rclpy reads them).
pub fn localhost_only() -> bool {
    std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v.trim() == "1")
        || std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .is_ok_and(|v| v.trim().eq_ignore_ascii_case("LOCALHOST"))
}

/// A DDS context on the environment's domain, loopback-only when asked.
pub fn context() -> Result<Context> {
    let d = domain_id()?;
    let mut b = DomainParticipantBuilder::new(d);
    if localhost_only() {
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let dp = b.build().context("creating the DDS participant")?;
    Context::from_domain_participant(dp).context("creating the ROS context")
}

/// Creates the node named by `args`, declaring `params` (visible to `ros2 param` and rclpy),
/// refusing run-time changes that fail their checks.
pub fn create_node(ctx: &Context, args: &RosArgs, params: &Params) -> Result<Node> {
    let mut opts = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true);
    for (name, value) in params.declarations() {
        opts = opts.declare_parameter(&name, value);
    }
    let (pv, pa) = (params.clone(), params.clone());
    opts = opts
        .parameter_validator(Box::new(move |n, v| pv.validate(n, v)))
        .parameter_set_action(Box::new(move |n, v| pa.apply(n, v)));
    ctx.new_node(node_name(args)?, opts)
        .context("creating the node")
}

/// The ros2-client name of the node `args` name.
fn node_name(args: &RosArgs) -> Result<NodeName> {
    NodeName::new(&args.namespace, &args.node)
        .map_err(|e| anyhow::anyhow!("node name {}: {e:?}", args.fully_qualified_node()))
}

/// A ros2-client `Name` for a resolved absolute name.
pub fn name(resolved: &str) -> Result<Name> {
    Name::parse(resolved).map_err(|e| anyhow::anyhow!("topic or service name {resolved:?}: {e:?}"))
}

/// Reliable, volatile, keep-last `depth`: rclpy's `qos=depth`. A full history waits at most
/// 100 ms (never `Block`: a SIGKILLed reader would stall the writer until its lease expires).
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Best-effort, volatile, keep-last `depth`: rclpy's `qos_profile_sensor_data`.
pub fn best_effort(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// A timer ticking every `secs` seconds; `secs == 0` means never (its first tick aside, which
/// callers gate with `secs > 0`).
pub fn period_timer(secs: f64) -> tokio::time::Interval {
    tokio::time::interval(Duration::from_secs_f64(if secs > 0.0 {
        secs
    } else {
        3600.0
    }))
}

/// Logs to `tracing` and, through the node, to `/rosout`.
pub fn log(node: &Node, level: LogLevel, msg: &str) {
    match level {
        LogLevel::Fatal | LogLevel::Error => tracing::error!("{msg}"),
        LogLevel::Warn => tracing::warn!("{msg}"),
        LogLevel::Info => tracing::info!("{msg}"),
        LogLevel::Debug => tracing::debug!("{msg}"),
    }
    ros2_client::rosout!(*node, level, "{}", msg);
}

/// Per-reason counters with log lines throttled to one per `period` per reason.
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    last: HashMap<&'static str, Instant>,
    /// Count per reason since start.
    pub counts: HashMap<&'static str, u64>,
}

impl Throttle {
    /// One log line per reason per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            last: HashMap::new(),
            counts: HashMap::new(),
        }
    }

    /// Counts an event of `reason`; true when a log line is due (first, or `period` passed).
    pub fn hit(&mut self, reason: &'static str) -> bool {
        *self.counts.entry(reason).or_default() += 1;
        let now = Instant::now();
        match self.last.get(reason) {
            Some(t) if now.duration_since(*t) < self.period => false,
            _ => {
                self.last.insert(reason, now);
                true
            }
        }
    }

    /// Total events of all reasons.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

/// Resolves when SIGINT or SIGTERM arrives.
pub async fn shutdown_signal() -> &'static str {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).expect("SIGTERM handler");
    let mut int = signal(SignalKind::interrupt()).expect("SIGINT handler");
    tokio::select! {
        _ = term.recv() => "SIGTERM",
        _ = int.recv() => "SIGINT",
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, flushed to
/// disk, then renamed over `path`, so a reader (or a crash mid-write) never sees a partial file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = path
        .file_name()
        .context("checkpoint path has no file name")?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        file.to_string_lossy(),
        std::process::id()
    ));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming onto {}", path.display()))?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Sets up `tracing` to stderr (`RUST_LOG` filter, default info).
pub fn init_tracing() {
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rustdds=warn,rustdds::network=error,ros2_client=warn,ros2_client::distributions=error")),
        )
        .try_init();
}

/// How long a service waits for the asking client's reply reader before replying anyway.
pub const REPLY_WAIT: Duration = Duration::from_secs(5);

/// A service server that replies only once it can be heard.
///
/// A client may send its request as soon as it has matched the server, while RustDDS has not
/// yet matched the client's reply reader: a reply written then reaches nobody (volatile), and
/// the client waits in vain. rmw_fastrtps waits for that match before replying; so does this,
/// by the participant's discovery of a reply reader in the requesting client's participant.
pub struct Service<S: RosService> {
    server: Server<S::Request, S::Response>,
    name: String,
    reply_topic: String,
    participant: DomainParticipant,
}

impl<S: RosService> Service<S>
where
    S::Request: serde::de::DeserializeOwned,
    S::Response: serde::Serialize,
{
    /// The requests, as they arrive.
    pub fn requests(
        &self,
    ) -> impl futures::stream::FusedStream<
        Item = ros2_client::error::ReadResult<(RmwRequestId, S::Request)>,
    > + '_ {
        self.server.receive_request_stream()
    }

    /// Whether the client of request `id` has a reply reader known here.
    fn client_heard(&self, id: &RmwRequestId) -> bool {
        let prefix = GUID::from(id.writer_gid).prefix;
        self.participant.discovered_readers().iter().any(|r| {
            r.reader_proxy.remote_reader_guid.prefix == prefix
                && r.subscription_topic_data.topic_name == self.reply_topic
        })
    }

    /// Waits until the client of request `id` can hear the reply, at most `REPLY_WAIT`; if it
    /// still cannot, returns the warning to log (the reply is sent anyway).
    pub async fn await_client(&self, id: &RmwRequestId) -> Option<String> {
        if self.client_heard(id) {
            return None;
        }
        let t0 = Instant::now();
        while t0.elapsed() < REPLY_WAIT {
            tokio::time::sleep(Duration::from_millis(5)).await;
            if self.client_heard(id) {
                // Discovery records the reader just before the writer matches it.
                tokio::time::sleep(Duration::from_millis(20)).await;
                return None;
            }
        }
        Some(format!(
            "{}: the client's reply reader is still unknown after {} s; replying anyway",
            self.name,
            REPLY_WAIT.as_secs()
        ))
    }

    /// Sends the reply to request `id`.
    pub fn reply(&self, id: RmwRequestId, response: S::Response) -> Result<()> {
        self.server
            .send_response(id, response)
            .map_err(|e| anyhow::anyhow!("{e:?}"))
    }
}

/// A running node and the arguments that named it: creates its endpoints with resolved names.
pub struct Shell {
    /// The ros2-client node.
    pub node: Node,
    /// Its ROS arguments.
    pub args: RosArgs,
    participant: DomainParticipant,
}

impl Shell {
    /// Context, node and parameter services for `args` and `params`.
    pub fn new(args: RosArgs, params: &Params) -> Result<(Context, Self)> {
        let ctx = context()?;
        let node = create_node(&ctx, &args, params)?;
        let participant = ctx.domain_participant();
        Ok((
            ctx,
            Self {
                node,
                args,
                participant,
            },
        ))
    }

    fn topic<M: RosType>(&mut self, topic: &str, qos: &QosProfile) -> Result<(String, Topic)> {
        let resolved = self.args.resolve(topic);
        let t = self
            .node
            .create_topic(&name(&resolved)?, M::type_name(), qos)
            .with_context(|| format!("topic {resolved}"))?;
        Ok((resolved, t))
    }

    /// A publisher on `topic` (resolved and remapped).
    pub fn publisher<M: RosType + serde::Serialize>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>> {
        let (resolved, t) = self.topic::<M>(topic, &qos)?;
        self.node
            .create_publisher(&t, Some(qos))
            .with_context(|| format!("publisher on {resolved}"))
    }

    /// A subscription to `topic` (resolved and remapped).
    pub fn subscription<M: RosType + serde::de::DeserializeOwned>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>> {
        let (resolved, t) = self.topic::<M>(topic, &qos)?;
        self.node
            .create_subscription(&t, Some(qos))
            .with_context(|| format!("subscription to {resolved}"))
    }

    /// A service server on `service` (resolved and remapped), with the mapping rclpy speaks.
    pub fn server<S: RosService>(&mut self, service: &str) -> Result<Service<S>>
    where
        S::Request: serde::de::DeserializeOwned,
        S::Response: serde::Serialize,
    {
        let resolved = self.args.resolve(service);
        let service_name = name(&resolved)?;
        let node_name = node_name(&self.args)?;
        let qos = reliable(10);
        let server = self
            .node
            .create_server::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &service_name,
                &S::type_name(),
                qos.clone(),
                qos,
            )
            .with_context(|| format!("service {resolved}"))?;
        Ok(Service {
            server,
            name: resolved,
            reply_topic: service_name.to_dds_name("rr", &node_name, "Reply"),
            participant: self.participant.clone(),
        })
    }

    /// Logs to `tracing` and `/rosout`.
    pub fn log(&self, level: LogLevel, msg: &str) {
        log(&self.node, level, msg)
    }
}

/// The `--help` text of a node: its usage line and every declared parameter.
pub fn usage(name: &str, about: &str, specs: &[Spec]) -> String {
    let mut s = format!(
        "{name}: {about}\n\nUSAGE: {name} [--ros-args [-r FROM:=TO]... [-p NAME:=VALUE]... [--params-file FILE]]\n\nPARAMETERS:\n"
    );
    for p in specs {
        s.push_str(&format!(
            "  {} (default {:?}): {}\n",
            p.name, p.default, p.description
        ));
    }
    s
}

/// A node's `main`: tracing, `--help`, argument errors (exit 2), a current-thread tokio
/// runtime for `run`, and its error (exit 1) printed with its causes.
pub fn node_main<F, Fut>(name: &str, about: &str, specs: &[Spec], run: F) -> std::process::ExitCode
where
    F: FnOnce(RosArgs) -> Fut,
    Fut: std::future::Future<Output = Result<()>>,
{
    use std::process::ExitCode;
    init_tracing();
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv
        .iter()
        .take_while(|a| *a != "--ros-args")
        .any(|a| a == "--help" || a == "-h")
    {
        print!("{}", usage(name, about, specs));
        return ExitCode::SUCCESS;
    }
    let args = match RosArgs::parse(name, argv) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{name}: {e}\n\n{}", usage(name, about, specs));
            return ExitCode::from(2);
        }
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    match rt.block_on(run(args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("sub/state.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let leftovers: Vec<_> = std::fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "no temporary file left behind");
    }

    #[test]
    fn throttle_counts_every_hit_logs_first() {
        let mut t = Throttle::new(Duration::from_secs(60));
        assert!(t.hit("nan"));
        assert!(!t.hit("nan"));
        assert!(t.hit("size"));
        assert_eq!(t.total(), 3);
        assert_eq!(t.counts["nan"], 2);
    }
}
