//! `cfcs_record`: records the run's topics over DDS into an MCAP file (`cfcs_ros::recorder`): the
//! eight ranges, the camera image, `cmd_vel`, `odom`, `/clock`, `/cfcs/rules` and
//! `episode_status`, each message re-serialised exactly as our writers serialise it, logged at
//! simulated time (its header stamp; `/clock` its value; `cmd_vel`, which has no header, the
//! latest clock). SIGINT or SIGTERM ends the file. `sim_py/cfcs_launch.py --record FILE` runs it.

use std::process::ExitCode;

use anyhow::Result;
use cfcs_ros::args::RosArgs;
use cfcs_ros::params::{NodeParams, ParamTable};
use cfcs_ros::record::Recorder;
use cfcs_ros::recorder::{RecordParams, Recorded};
use cfcs_ros::run::{node_main, shutdown_signal};
use cfcs_ros::shell::Shell;
use futures::StreamExt;
use ros2_client::ros2::LogLevel::{Info, Warn};

async fn run(args: RosArgs) -> Result<()> {
    let table = ParamTable::new(RecordParams::specs(), &args.params)?;
    let p = RecordParams::read(&table)?;
    let mut rec = Recorder::create(std::path::Path::new(&p.path))?;
    let (_ctx, mut sh, _changes) = Shell::new(args, &table)?;
    let recorded = Recorded::new(&mut sh)?;
    sh.spin()?;
    let mut arrivals = recorded.arrivals();
    sh.log(
        Info,
        &format!(
            "{} up: recording to {}",
            sh.args.fully_qualified_node(),
            p.path
        ),
    );
    let stop = shutdown_signal();
    let dds_ended = sh.event_loop_ended();
    tokio::pin!(stop, dds_ended);
    let mut now = 0u64;
    let mut unreadable = 0u64;
    let mut stopped = None;
    loop {
        let a = tokio::select! {
            sig = &mut stop => { sh.log(Info, &format!("{sig}: ending the file")); break; }
            Some(a) = arrivals.next() => a,
            // Nothing more can arrive: the file is ended, then the node exits.
            e = &mut dds_ended => { stopped = Some(e); break; }
        };
        let written = recorded.write(&mut rec, a, &mut now).map(|u| {
            if let Some((topic, e)) = u {
                unreadable += 1;
                if unreadable == 1 {
                    sh.log(
                        Warn,
                        &format!("{topic}: unreadable message, not recorded: {e}"),
                    );
                }
            }
        });
        if let Err(e) = written {
            sh.log(Warn, &format!("recording failed: {e}"));
            break;
        }
    }
    drop(arrivals);
    let (counts, bytes) = rec.finish()?;
    sh.log(
        Info,
        &format!(
            "wrote {} messages ({:.1} MB before compression, {unreadable} unreadable not recorded) to {}: {counts:?}",
            counts.values().sum::<u64>(),
            bytes as f64 / 1e6,
            p.path
        ),
    );
    sh.shutdown().await;
    match stopped {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

fn main() -> ExitCode {
    node_main(
        "cfcs_record",
        "records the run's topics into an MCAP file",
        &RecordParams::specs(),
        run,
    )
}
