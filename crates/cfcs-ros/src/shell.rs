//! A running node as its binary sees it: the ros2-client node with its parameters declared
//! (ros2-client's store holds them; [`ParamTable::check`] decides every change, and accepted
//! changes come back as events), endpoints created under resolved and remapped names, service
//! servers that reply only once they can be heard, and logging to `tracing` and `/rosout`. Each
//! node's own endpoints are its module's (`sim::endpoints`, `brain::endpoints`).

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{DomainParticipant, Topic, GUID};
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel;
use ros2_client::{
    Context, Message, Node, NodeName, NodeOptions, Publisher, QosProfile, Server, ServiceMapping,
    Subscription,
};
use tokio::sync::mpsc::{unbounded_channel, UnboundedReceiver};

use crate::args::{RosArgs, Value};
use crate::dds::{self, reliable};
use crate::error::NodeError;
use crate::msg::{RosService, RosType, Time};
use crate::params::ParamTable;

/// A message as a subscription's stream yields it.
pub type Read<M> = ros2_client::error::ReadResult<(M, ros2_client::MessageInfo)>;

/// A parameter change ros2-client accepted and stored: name and new value.
pub type ParamChange = (String, Value);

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

/// The ros2-client name of the node `args` name.
fn node_name(args: &RosArgs) -> Result<NodeName, NodeError> {
    NodeName::new(&args.namespace, &args.node).map_err(|e| NodeError::Name {
        name: args.fully_qualified_node(),
        reason: format!("{e:?}"),
    })
}

/// How long a service waits for the asking client's reply reader before replying anyway.
pub const REPLY_WAIT: Duration = Duration::from_secs(5);

/// A service whose request and response ros2-client can carry (every [`RosService`] of
/// `cfcs-wire`, whose `ros2-client` feature implements `Message` for them).
pub trait DdsService: RosService<Request: Message, Response: Message> {}

impl<S> DdsService for S
where
    S: RosService,
    S::Request: Message,
    S::Response: Message,
{
}

/// A service server that replies only once it can be heard.
///
/// A client may send its request as soon as it has matched the server, while RustDDS has not
/// yet matched the client's reply reader: a reply written then reaches nobody (volatile), and
/// the client waits in vain. rmw_fastrtps waits for that match before replying; so does this,
/// by the participant's discovery of a reply reader in the requesting client's participant.
pub struct Service<S: DdsService> {
    server: Server<S::Request, S::Response>,
    name: String,
    reply_topic: String,
    participant: DomainParticipant,
}

impl<S: DdsService> Service<S>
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

    /// Waits until the client of request `id` can hear the reply, at most [`REPLY_WAIT`]; if
    /// it still cannot, returns the warning to log (the reply is sent anyway).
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
    pub fn reply(&self, id: RmwRequestId, response: S::Response) -> Result<(), NodeError> {
        self.server
            .send_response(id, response)
            .map_err(|e| NodeError::dds(format!("the response of {}", self.name), e))
    }
}

/// The messages of several subscriptions as one stream, each with its subscription's index.
pub fn indexed<'a, M: RosType + serde::de::DeserializeOwned>(
    subs: &'a [Subscription<M>],
) -> impl futures::Stream<
    Item = (
        usize,
        ros2_client::error::ReadResult<(M, ros2_client::MessageInfo)>,
    ),
> + Unpin
       + 'a {
    use futures::StreamExt;
    futures::stream::select_all(
        subs.iter()
            .enumerate()
            .map(|(i, s)| Box::pin(s.async_stream().map(move |m| (i, m)))),
    )
}

/// A running node and the arguments that named it.
pub struct Shell {
    /// The ros2-client node.
    pub node: Node,
    /// Its ROS arguments.
    pub args: RosArgs,
    participant: DomainParticipant,
    spinner: Option<tokio::task::JoinHandle<()>>,
    event_loop: dds::EventLoopWatch,
}

impl Shell {
    /// Context, node and parameter services for `args`; the node declares `table`'s
    /// parameters with their start values and refuses changes that fail [`ParamTable::check`].
    /// The receiver yields the changes of dynamic parameters ros2-client accepted at run time.
    /// Overrides that named no parameter are logged as warnings.
    pub fn new(
        args: RosArgs,
        table: &ParamTable,
    ) -> Result<(Context, Self, UnboundedReceiver<ParamChange>), NodeError> {
        let ctx = dds::context()?;
        let mut opts = NodeOptions::new()
            .enable_rosout(true)
            .start_parameter_services(true);
        for (name, value) in table.declarations() {
            opts = opts.declare_parameter(&name, value);
        }
        let (tx, rx) = unbounded_channel();
        let (check, apply) = (table.clone(), table.clone());
        opts = opts
            .parameter_validator(Box::new(move |n, v| {
                check.check(n, v).map(|_| ()).map_err(|e| e.to_string())
            }))
            .parameter_set_action(Box::new(move |n, v| {
                let v = apply.check(n, v).map_err(|e| e.to_string())?;
                // ros2-client also applies the declarations: only changes of dynamic
                // parameters are news. The channel closes only when the node goes away.
                if apply.is_dynamic(n) {
                    let _ = tx.send((n.to_string(), v));
                }
                Ok(())
            }));
        let node = ctx
            .new_node(node_name(&args)?, opts)
            .map_err(|e| NodeError::dds("the node", e))?;
        let participant = ctx.domain_participant();
        let event_loop = dds::EventLoopWatch::of_this_process();
        if event_loop.watched() == 0 {
            tracing::debug!("no RustDDS event loop thread found: its end cannot be noticed");
        }
        let sh = Self {
            node,
            args,
            participant,
            spinner: None,
            event_loop,
        };
        for w in table.warnings() {
            sh.log(LogLevel::Warn, w);
        }
        Ok((ctx, sh, rx))
    }

    /// Resolves once RustDDS's event loop has ended ([`dds::EventLoopWatch::ended`]): the node
    /// must exit, it can no longer send or receive.
    pub fn event_loop_ended(&self) -> impl std::future::Future<Output = NodeError> {
        self.event_loop.clone().ended()
    }

    /// ros2-client's time now (`/clock` under `use_sim_time`) as a message stamp.
    pub fn now(&self) -> Time {
        dds::stamp(self.node.time_now())
    }

    fn topic<M: RosType>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<(String, Topic), NodeError> {
        let resolved = self.args.resolve(topic);
        let t = self
            .node
            .create_topic(&dds::name(&resolved)?, dds::type_name::<M>(), qos)
            .map_err(|e| NodeError::dds(format!("topic {resolved}"), e))?;
        Ok((resolved, t))
    }

    /// A publisher on `topic` (resolved and remapped).
    pub fn publisher<M: RosType + serde::Serialize>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, NodeError> {
        let (resolved, t) = self.topic::<M>(topic, &qos)?;
        self.node
            .create_publisher(&t, Some(qos))
            .map_err(|e| NodeError::dds(format!("publisher on {resolved}"), e))
    }

    /// A subscription to `topic` (resolved and remapped).
    pub fn subscription<M: RosType + serde::de::DeserializeOwned>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, NodeError> {
        let (resolved, t) = self.topic::<M>(topic, &qos)?;
        self.node
            .create_subscription(&t, Some(qos))
            .map_err(|e| NodeError::dds(format!("subscription to {resolved}"), e))
    }

    /// A service server on `service` (resolved and remapped), with the mapping rclpy speaks.
    pub fn server<S: DdsService>(&mut self, service: &str) -> Result<Service<S>, NodeError>
    where
        S::Request: serde::de::DeserializeOwned,
        S::Response: serde::Serialize,
    {
        let resolved = self.args.resolve(service);
        let service_name = dds::name(&resolved)?;
        let node_name = node_name(&self.args)?;
        let qos = reliable(10);
        let server = self
            .node
            .create_server::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &service_name,
                &dds::service_type_name::<S>(),
                qos.clone(),
                qos,
            )
            .map_err(|e| NodeError::dds(format!("service {resolved}"), e))?;
        Ok(Service {
            server,
            name: resolved,
            reply_topic: service_name.to_dds_name("rr", &node_name, "Reply"),
            participant: self.participant.clone(),
        })
    }

    /// Starts ros2-client's spinner (discovery, parameter services, `/clock`) on the runtime.
    pub fn spin(&mut self) -> Result<(), NodeError> {
        let spinner = self
            .node
            .spinner()
            .map_err(|e| NodeError::dds("the spinner", e))?;
        self.spinner = Some(tokio::spawn(async move {
            let _ = spinner.spin().await;
        }));
        Ok(())
    }

    /// A clean stop: the node goes away (which tells its spinner to stop) and the spinner is
    /// awaited (at most a second) while the caller still holds the context. Without this the
    /// runtime drops the spinner after the DDS participant, and RustDDS logs an ERROR ("Cannot
    /// remove Reader/Writer ... Disconnected") for each of its parameter services' endpoints.
    pub async fn shutdown(self) {
        let Shell { node, spinner, .. } = self;
        drop(node);
        if let Some(h) = spinner {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(1), h).await;
        }
    }

    /// Logs to `tracing` and `/rosout`.
    pub fn log(&self, level: LogLevel, msg: &str) {
        log(&self.node, level, msg)
    }

    /// Logs each line.
    pub fn log_all(&self, lines: &[(LogLevel, String)]) {
        for (level, line) in lines {
            self.log(*level, line);
        }
    }

    /// Waits until `service` can answer request `id` ([`Service::await_client`]), logging a
    /// warning if it gave up waiting; returns `id`.
    pub async fn heard<S: DdsService>(&self, service: &Service<S>, id: RmwRequestId) -> RmwRequestId
    where
        S::Request: serde::de::DeserializeOwned,
        S::Response: serde::Serialize,
    {
        if let Some(w) = service.await_client(&id).await {
            self.log(LogLevel::Warn, &w);
        }
        id
    }
}
