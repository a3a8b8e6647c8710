//! `khepera_sim`: the simulated Khepera as a ROS 2 node. Publishes eight `sensor_msgs/Range`
//! (`ir0`..`ir7`), `camera/image_raw` (rgb8), `odom` (ground truth), `/clock` and
//! `episode_status`; takes `cmd_vel` (`geometry_msgs/Twist`, and in lock-step the brain's
//! `cmd_vel_repeat`); serves `reset_episode`.
//! Run with `--ros-args` as any ROS 2 node; parameters are listed by `--help`. The logic is
//! `cfcs_ros::sim::SimNode`, the endpoints `cfcs_ros::sim::endpoints`; this file runs the loop.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use cfcs_ros::args::RosArgs;
use cfcs_ros::dds::domain_id;
use cfcs_ros::params::{NodeParams, ParamTable};
use cfcs_ros::run::{node_main, period_timer, shutdown_signal};
use cfcs_ros::shell::Shell;
use cfcs_ros::sim::endpoints::{command, participant, SimInputs, SimPublishers, CMD_DEPTH};
use cfcs_ros::sim::params::SimNodeParams;
use cfcs_ros::sim::{world_of, SimEvent, SimNode};
use futures::future::LocalBoxFuture;
use futures::stream::FuturesOrdered;
use futures::{FutureExt, StreamExt};
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel::{Info, Warn};

async fn run(args: RosArgs) -> Result<()> {
    let table = ParamTable::new(SimNodeParams::specs(), &args.params)?;
    let p = SimNodeParams::read(&table)?;
    let (world, sim_params, world_name) = world_of(&p)?;
    let (_ctx, mut sh, mut changes) = Shell::new(args, &table)?;
    let fq = sh.args.fully_qualified_node();
    let node_params = SimNodeParams {
        brain_node: match p.brain_node.as_str() {
            "" => String::new(),
            b => sh.args.qualify(b),
        },
        ..p.clone()
    };
    let mut core = SimNode::new(world, sim_params, node_params, &fq);
    let mut pubs = SimPublishers::new(&mut sh, p.clock_rate)?;
    let inputs = SimInputs::new(&mut sh, p.cmd_vel_reliable)?;
    sh.spin()?;
    sh.log(Info, &core.up_line(&world_name, domain_id()?));
    pubs.execute(&sh, core.start(Instant::now()));
    let mut ticker = period_timer(core.tick_period().as_secs_f64());
    let mut diag = period_timer(p.diagnostics_period);
    let mut cmds = Box::pin(inputs.cmd.async_stream());
    let mut repeats = Box::pin(inputs.repeat.async_stream());
    let reset = &inputs.reset;
    let mut resets = reset.requests();
    // Resets wait here, in their order, until their clients can hear the reply (a lost reply
    // makes the client retry); the loop goes on meanwhile.
    let sh_ = &sh;
    let mut heard: FuturesOrdered<LocalBoxFuture<'_, (RmwRequestId, SimEvent)>> =
        FuturesOrdered::new();
    // ros_discovery_info updates: which participant hosts the brain node.
    let mut graph = Box::pin(
        sh.node
            .status_receiver()
            .ok_or_else(|| anyhow::anyhow!("no spinner: no discovery events"))?,
    );
    let stop = shutdown_signal();
    let dds_ended = sh.event_loop_ended();
    tokio::pin!(stop, dds_ended);
    loop {
        let mut asked = None;
        let event = tokio::select! {
            sig = &mut stop => { sh.log(Info, &format!("{sig}: shutting down")); break; }
            Some(m) = cmds.next() => command(m, false),
            Some(m) = repeats.next() => command(m, true),
            Some(r) = resets.next() => match r {
                Ok((id, request)) => {
                    let client = *id.writer_gid.as_bytes();
                    heard.push_back(async move { (sh_.heard(reset, id).await, SimEvent::Reset { client, request }) }.boxed_local());
                    continue;
                }
                Err(e) => { sh.log(Warn, &format!("reset_episode request unreadable: {e:?}")); continue; }
            },
            Some((id, ev)) = heard.next(), if !heard.is_empty() => { asked = Some(id); ev }
            Some(ev) = graph.next() => match participant(ev) { Some(e) => e, None => continue },
            Some((name, value)) = changes.recv() => SimEvent::Parameter(name, value),
            _ = ticker.tick() => SimEvent::Tick,
            _ = diag.tick(), if p.diagnostics_period > 0.0 => SimEvent::Diagnostics,
            e = &mut dds_ended => return Err(e.into()),
        };
        if let SimEvent::Repeat(..) = event {
            // A command its writer sent before the repeat came in first: it is taken first,
            // so that the repeat finds the world stepped and is ignored. At most what the
            // reader holds, so that a flood of commands cannot hold the repeat back.
            for _ in 0..CMD_DEPTH {
                let Some(Some(m)) = cmds.next().now_or_never() else {
                    break;
                };
                let out = core.handle(command(m, false), Instant::now());
                pubs.execute(&sh, out);
            }
        }
        let mut out = core.handle(event, Instant::now());
        let reply = out.reply.take();
        pubs.execute(&sh, out);
        inputs.answer(&sh, asked, reply);
    }
    drop(heard);
    sh.shutdown().await;
    Ok(())
}

fn main() -> ExitCode {
    node_main(
        "khepera_sim",
        "the simulated Khepera robot as a ROS 2 node",
        &SimNodeParams::specs(),
        run,
    )
}
