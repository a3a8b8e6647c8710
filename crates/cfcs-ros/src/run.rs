//! A node process's edges: tracing, `--help` (every declared parameter), argument errors (exit
//! 2), a current-thread tokio runtime, shutdown signals, timers, and the error that ends the
//! node (exit 1).

use std::process::ExitCode;
use std::time::Duration;

use crate::args::RosArgs;
use crate::params::Spec;

/// Sets up `tracing` to stderr (`RUST_LOG` filter, default info; colour only on a terminal;
/// RustDDS's per-datagram warnings are filtered, and so are the two known upstream ERROR lines
/// of [`KnownUpstream`], which also thins one known upstream WARN).
pub fn init_tracing() {
    // Colour only on a terminal, and never under NO_COLOR (https://no-color.org): node logs
    // written to files carry no escape codes.
    let colour = std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    let _ = tracing_subscriber::fmt()
        .with_ansi(colour)
        .with_writer(|| KnownUpstream(std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rustdds=warn,rustdds::network=error,ros2_client=warn,ros2_client::distributions=error")),
        )
        .try_init();
}

/// Stderr without two ERROR lines of our dependencies that say nothing is wrong with the node,
/// both written up in `docs/UPSTREAM.md`: RustDDS's "Inconsistent topic update" about `/clock`
/// (ros2-client's spinner reads it typed `builtin_interfaces/Time`, we publish
/// `rosgraph_msgs/Clock`), and "leave_multicast_group" when a loopback-only participant closes
/// (RustDDS leaves the group on the unspecified interface, not the one it joined on). Any other
/// inconsistent topic, and every other line, gets through. (The log lines come from the `log`
/// crate through tracing-log, which bypasses tracing's per-event filters; tracing's formatter
/// writes each line with one call, so the line is filtered here.)
///
/// A third known line is thinned rather than dropped: RustDDS's WARN "send_message_to_readers:
/// No locators for RtpsReaderProxy" about a same-host reader that advertises only loopback
/// locators (also in `docs/UPSTREAM.md`), about 30 lines of 1.5 kB a second for as long as an
/// rclpy participant is in the graph: the first, then one in [`NO_LOCATORS_EVERY`], gets
/// through.
pub struct KnownUpstream<W>(pub W);

/// One in this many "No locators" lines of a loopback-only reader is written.
pub const NO_LOCATORS_EVERY: u64 = 1000;

static NO_LOCATORS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl<W> KnownUpstream<W> {
    /// Whether a formatted log line is RustDDS's "No locators" warning about a reader whose
    /// only locators are loopback ones.
    pub fn is_no_locators(line: &str) -> bool {
        line.contains("send_message_to_readers: No locators for RtpsReaderProxy")
            && line.contains("unicast_locator_list: [], multicast_locator_list: []")
            && line.contains("loopback_unicast_locators: [UdpV4(127.")
    }

    /// Whether a formatted log line is one of the two.
    pub fn is_known(line: &str) -> bool {
        (line.contains("rustdds::discovery")
            && line.contains("Inconsistent topic update")
            && line.contains("rosgraph_msgs::msg::dds_::Clock_")
            && line.contains("builtin_interfaces::msg::dds_::Time_"))
            || (line.contains("rustdds::network::udp_listener")
                && line.contains("leave_multicast_group")
                && line.contains("AddrNotAvailable"))
    }
}

impl<W: std::io::Write> std::io::Write for KnownUpstream<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let line = String::from_utf8_lossy(buf);
        if Self::is_known(&line) {
            return Ok(buf.len());
        }
        if Self::is_no_locators(&line)
            && !NO_LOCATORS
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
                .is_multiple_of(NO_LOCATORS_EVERY)
        {
            return Ok(buf.len());
        }
        self.0.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// The `--help` text of a node: its usage line and every declared parameter.
pub fn usage(name: &str, about: &str, specs: &[Spec]) -> String {
    let mut s = format!(
        "{name}: {about}\n\nUSAGE: {name} [--ros-args [-r FROM:=TO]... [-p NAME:=VALUE]... [--params-file FILE]]\n\nPARAMETERS:\n"
    );
    for p in specs {
        let domain = p.domain.describe();
        s.push_str(&format!(
            "  {} (default {:?}{}{}): {}\n",
            p.name,
            p.default,
            if p.dynamic {
                ", may change at run time"
            } else {
                ""
            },
            if domain.is_empty() {
                String::new()
            } else {
                format!(", {domain}")
            },
            p.description
        ));
    }
    s
}

/// Resolves when SIGINT or SIGTERM arrives, with the signal's name.
pub async fn shutdown_signal() -> &'static str {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).expect("SIGTERM handler");
    let mut int = signal(SignalKind::interrupt()).expect("SIGINT handler");
    tokio::select! {
        _ = term.recv() => "SIGTERM",
        _ = int.recv() => "SIGINT",
    }
}

/// A timer ticking every `secs` seconds; `secs == 0` means never (its first tick aside, which
/// callers gate with `secs > 0`).
pub fn period_timer(secs: f64) -> tokio::time::Interval {
    let mut t = tokio::time::interval(Duration::from_secs_f64(if secs > 0.0 {
        secs
    } else {
        3600.0
    }));
    t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    t
}

/// A node's `main`: tracing, `--help`, argument errors (exit 2), a current-thread tokio
/// runtime for `run`, and its error (exit 1) printed with its causes.
pub fn node_main<F, Fut>(name: &str, about: &str, specs: &[Spec], run: F) -> ExitCode
where
    F: FnOnce(RosArgs) -> Fut,
    Fut: std::future::Future<Output = anyhow::Result<()>>,
{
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
    use std::io::Write;

    #[test]
    fn only_the_two_known_upstream_lines_are_dropped() {
        let clock = "ERROR rustdds::discovery::discovery_db: Inconsistent topic update from GUID {01}: type was: \"rosgraph_msgs::msg::dds_::Clock_\" new type: \"builtin_interfaces::msg::dds_::Time_\"\n";
        let other = "ERROR rustdds::discovery::discovery_db: Inconsistent topic update from GUID {01}: type was: \"sensor_msgs::msg::dds_::Range_\" new type: \"std_msgs::msg::dds_::Float64_\"\n";
        let leave = "ERROR rustdds::network::udp_listener: leave_multicast_group: Os { code: 99, kind: AddrNotAvailable, message: \"Cannot assign requested address\" }\n";
        let mut w = KnownUpstream(Vec::new());
        for line in [clock, other, leave, "INFO khepera_sim up\n"] {
            w.write_all(line.as_bytes()).unwrap();
        }
        assert_eq!(
            String::from_utf8(w.0).unwrap(),
            format!("{other}INFO khepera_sim up\n")
        );
    }

    #[test]
    fn loopback_only_no_locators_lines_are_thinned() {
        let no_loc = "WARN rustdds::rtps::writer: send_message_to_readers: No locators for RtpsReaderProxy { remote_reader_guid: GUID {0112}, unicast_locator_list: [], multicast_locator_list: [], loopback_unicast_locators: [UdpV4(127.0.0.1:26660)], is_active: true }\n";
        let real = "WARN rustdds::rtps::writer: send_message_to_readers: No locators for RtpsReaderProxy { remote_reader_guid: GUID {0112}, unicast_locator_list: [], multicast_locator_list: [], loopback_unicast_locators: [], is_active: true }\n";
        let mut w = KnownUpstream(Vec::new());
        for _ in 0..2 * NO_LOCATORS_EVERY {
            w.write_all(no_loc.as_bytes()).unwrap();
        }
        w.write_all(real.as_bytes()).unwrap();
        let out = String::from_utf8(w.0).unwrap();
        assert_eq!(
            out.matches(no_loc).count(),
            2,
            "two in 2 x NO_LOCATORS_EVERY"
        );
        assert!(
            out.ends_with(real),
            "a reader with no locator at all is always written"
        );
    }
}
