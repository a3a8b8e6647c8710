//! The DDS side both nodes share: the context on the environment's domain (honouring
//! `ROS_DOMAIN_ID` and localhost-only discovery, which ros2-client ignores by itself), the QoS
//! profiles, names, and ROS time as our messages carry it.

use std::net::{IpAddr, Ipv4Addr};
use std::time::Duration;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, QosProfile, ROSTime, ServiceTypeName};

use crate::error::NodeError;
use crate::msg::{RosService, RosType, Time};

/// The ros2-client name of message type `M`.
pub fn type_name<M: RosType>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// The ros2-client name of service type `S`.
pub fn service_type_name<S: RosService>() -> ServiceTypeName {
    ServiceTypeName::new(S::PACKAGE, S::NAME)
}

/// The domain id from `ROS_DOMAIN_ID` (default 0; 0..=232 as ROS 2 allows).
pub fn domain_id() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(NodeError::DomainId(s)),
        },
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

/// A DDS context on the environment's domain, loopback-only when asked: discovery on the
/// loopback interface, and (RustDDS binding `0.0.0.0` regardless) every UDP socket filtered
/// to datagrams from 127.0.0.0/8 ([`crate::loopback`]), so that no other host reaches the node.
pub fn context() -> Result<Context, NodeError> {
    let mut b = DomainParticipantBuilder::new(domain_id()?);
    let local = localhost_only();
    if local {
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let dp = b
        .build()
        .map_err(|e| NodeError::dds("the DDS participant", e))?;
    if local {
        let n = crate::loopback::restrict_udp_to_loopback()
            .map_err(|e| NodeError::Setup(format!("filtering the DDS sockets to loopback: {e}")))?;
        tracing::info!("localhost-only: {n} UDP sockets take datagrams from 127.0.0.0/8 only");
    }
    Context::from_domain_participant(dp).map_err(|e| NodeError::dds("the ROS context", e))
}

/// RustDDS's participant event loops, watched from outside: the participant's own and its
/// discovery thread's. RustDDS 0.15.1 ends either for good when its poll fails, and Linux fails
/// it with EINTR when the process is stopped and continued (SIGSTOP/SIGCONT: Ctrl-Z and `fg`,
/// `kill -STOP`, a debugger attaching), whichever thread was waiting in its poll at the time.
/// Without the first the node runs on deaf and mute; without the second it no longer announces
/// itself or learns of new or restarted peers (`docs/UPSTREAM.md`). A node that checks the
/// watch exits instead ([`NodeError::EventLoopStopped`]), so that a supervisor restarts it
/// (`sim_py/cfcs_launch.py` restarts the graph, the brain from its checkpoint). Linux only
/// (`/proc/self/task`); where no such thread is found, it watches nothing.
#[derive(Clone, Debug)]
pub struct EventLoopWatch {
    threads: Vec<std::path::PathBuf>,
}

/// The names RustDDS gives its participant's event loop thread and its discovery thread, as
/// Linux keeps them (15 bytes of "RustDDS Participant N event loop" and of "RustDDS discovery
/// thread").
const EVENT_LOOP_THREADS: [&str; 2] = ["RustDDS Partici", "RustDDS discove"];

/// Whether the thread at `/proc/self/task/<tid>` is alive and an event loop.
fn is_event_loop(task: &std::path::Path) -> bool {
    std::fs::read_to_string(task.join("comm"))
        .is_ok_and(|c| EVENT_LOOP_THREADS.contains(&c.trim_end()))
}

impl EventLoopWatch {
    /// Watches the event loops running in this process now (create it after the context): two
    /// per participant.
    pub fn of_this_process() -> Self {
        let threads = std::fs::read_dir("/proc/self/task")
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|t| is_event_loop(t))
            .collect();
        Self { threads }
    }

    /// How many event loops are watched.
    pub fn watched(&self) -> usize {
        self.threads.len()
    }

    /// `Err` once a watched event loop has ended.
    fn check(&self) -> Result<(), NodeError> {
        match self.threads.iter().all(|t| is_event_loop(t)) {
            true => Ok(()),
            false => Err(NodeError::EventLoopStopped),
        }
    }

    /// Resolves once a watched event loop has ended, checking every [`EVENT_LOOP_CHECK`]; a
    /// node selects on it beside its inputs and exits with the error.
    pub async fn ended(self) -> NodeError {
        let mut tick = tokio::time::interval(EVENT_LOOP_CHECK);
        loop {
            tick.tick().await;
            if let Err(e) = self.check() {
                return e;
            }
        }
    }
}

/// How often [`EventLoopWatch::ended`] checks.
pub const EVENT_LOOP_CHECK: Duration = Duration::from_millis(500);

/// A ros2-client `Name` for a resolved absolute name.
pub fn name(resolved: &str) -> Result<Name, NodeError> {
    Name::parse(resolved).map_err(|e| NodeError::Name {
        name: resolved.to_string(),
        reason: format!("{e:?}"),
    })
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

/// The brain's sensor subscriptions: best effort, keep-last 5, as REP 2003 asks of sensor data
/// consumers (rclpy's `qos_profile_sensor_data`); it matches reliable and best-effort
/// publishers alike. With only best-effort readers, RustDDS bounds a reliable writer's history
/// by its depth on every write; one reliable reader makes it keep every sample for up to 6 s
/// (`docs/UPSTREAM.md`), which for the simulator's 14.4 kB images at 2,000 steps/s is 170 MB.
/// In lock-step a lost sample costs one resend (the simulator's `resend_period`).
pub fn sensor_data() -> QosProfile {
    best_effort(SENSOR_DEPTH)
}

/// The history depth of the brain's sensor readers.
pub const SENSOR_DEPTH: usize = 5;

/// ros2-client's time (`Node::time_now`: the latest `/clock` under `use_sim_time`, else the
/// wall clock) as a message stamp.
pub fn stamp(t: ROSTime) -> Time {
    Time::from_nanos(t.to_nanos().max(0) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watch_sees_an_event_loop_end() {
        let dp = DomainParticipantBuilder::new(231)
            .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
            .build()
            .expect("a participant");
        let watch = EventLoopWatch::of_this_process();
        for name in EVENT_LOOP_THREADS {
            let seen = watch.threads.iter().any(|t| {
                std::fs::read_to_string(t.join("comm")).is_ok_and(|c| c.trim_end() == name)
            });
            assert!(seen, "a thread {name:?} is watched");
        }
        assert!(watch.check().is_ok());
        drop(dp);
        let t0 = std::time::Instant::now();
        while watch.check().is_ok() && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(matches!(watch.check(), Err(NodeError::EventLoopStopped)));
    }

    #[test]
    fn stamps_keep_every_nanosecond() {
        let t = stamp(ROSTime::from_nanos(12_000_000_345));
        assert_eq!((t.sec, t.nanosec), (12, 345));
        assert_eq!(stamp(ROSTime::from_nanos(-5)), Time::default());
    }
}
