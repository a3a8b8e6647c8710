//! `cfcs_brain`: the coevolutionary fuzzy classifier system as a ROS 2 node. Subscribes to the
//! eight IR ranges (`ir0`..`ir7`; the six front ones are perceived) and `camera/image_raw`,
//! assembles one perception per step, decides, publishes `cmd_vel`, `/cfcs/rules` and
//! `/diagnostics`. Episodes end through the `cfcs/end_episode` service (with the reward);
//! per-step rewards may arrive on `cfcs/reward`. State: `cfcs/save_state`, `cfcs/load_state`,
//! periodic atomic checkpoints. The logic is `cfcs_ros::brain::BrainNode`, the endpoints
//! `cfcs_ros::brain::endpoints`; this file runs the loop.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use cfcs_ros::args::RosArgs;
use cfcs_ros::brain::endpoints::{Asked, BrainEndpoints};
use cfcs_ros::brain::params::BrainParams;
use cfcs_ros::brain::{make_learner, resumes_checkpoint, BrainEvent, BrainNode};
use cfcs_ros::dds::{domain_id, SENSOR_DEPTH};
use cfcs_ros::msg::Range;
use cfcs_ros::params::{NodeParams, ParamTable};
use cfcs_ros::run::{node_main, period_timer, shutdown_signal};
use cfcs_ros::shell::{indexed, Read, Shell};
use futures::future::LocalBoxFuture;
use futures::stream::FuturesOrdered;
use futures::{FutureExt, StreamExt};
use ros2_client::ros2::LogLevel::Info;

fn undecodable(topic: &'static str, e: impl std::fmt::Debug) -> BrainEvent {
    BrainEvent::Undecodable {
        topic,
        error: format!("{e:?}"),
    }
}

/// IR sensor `i`'s message as an event.
fn range_event(i: usize, m: Read<Range>) -> BrainEvent {
    m.map_or_else(|e| undecodable("ir", e), |(r, _)| BrainEvent::Range(i, r))
}

async fn run(args: RosArgs) -> Result<()> {
    let table = ParamTable::new(BrainParams::specs(), &args.params)?;
    let p = BrainParams::read(&table)?;
    let resumed = resumes_checkpoint(&p);
    let (learner, origin) = make_learner(&p)?;
    let (_ctx, mut sh, mut changes) = Shell::new(args, &table)?;
    let fq = sh.args.fully_qualified_node();
    let mut brain = BrainNode::new(p.clone(), learner, &fq);
    let resume_note = resumed.then(|| brain.resumed());
    let ep = BrainEndpoints::new(&mut sh, &p.profile)?;
    sh.spin()?;
    for line in [&origin, &resume_note].into_iter().flatten() {
        sh.log(Info, line);
    }
    sh.log(Info, &brain.up_line(domain_id()?));
    let (sh_, ep_) = (&sh, &ep);
    let mut range_stream = indexed(&ep.ranges);
    let mut images = Box::pin(ep.image.async_stream());
    let mut rewards = Box::pin(ep.reward.async_stream());
    let (mut ends, mut saves, mut loads) =
        (ep.end.requests(), ep.save.requests(), ep.load.requests());
    // Requests wait here, in their order, until their clients can hear the reply; the loop
    // goes on meanwhile.
    let mut heard: FuturesOrdered<LocalBoxFuture<'_, (Asked, BrainEvent)>> = FuturesOrdered::new();
    let mut diag_tick = period_timer(p.diagnostics_period);
    let mut watchdog = period_timer((p.sensor_timeout.as_secs_f64() / 4.0).min(0.25));
    let stop = shutdown_signal();
    let dds_ended = sh.event_loop_ended();
    tokio::pin!(stop, dds_ended);
    loop {
        // The ranges already in their readers, taken without a wake-up of their own: our
        // simulator publishes a step's ranges before its image, so in lock-step the node
        // wakes once a step, for the image, instead of some four times (each wake-up costs
        // this thread and RustDDS's). At most what the readers hold, so that a flood of
        // ranges cannot starve the other inputs.
        for _ in 0..ep.ranges.len() * SENSOR_DEPTH {
            let Some(Some((i, m))) = range_stream.next().now_or_never() else {
                break;
            };
            ep.execute(
                &sh,
                brain.handle(range_event(i, m), Instant::now(), sh.now()),
                None,
            );
        }
        let wake_for_ranges = brain.awaits_ranges();
        let mut asked = None;
        let event = tokio::select! {
            sig = &mut stop => { sh.log(Info, &format!("{sig}: shutting down")); break; }
            Some((i, m)) = range_stream.next(), if wake_for_ranges => range_event(i, m),
            Some(m) = images.next() => m.map_or_else(|e| undecodable("image", e), |(img, _)| BrainEvent::Image(img)),
            Some(m) = rewards.next() => m.map_or_else(|e| undecodable("reward", e), |(r, _)| BrainEvent::Reward(r.data)),
            Some(Ok((id, req))) = ends.next() => { heard.push_back(async move { (Asked::End(sh_.heard(&ep_.end, id).await), BrainEvent::EndEpisode(req)) }.boxed_local()); continue; }
            Some(Ok((id, req))) = saves.next() => { heard.push_back(async move { (Asked::Save(sh_.heard(&ep_.save, id).await), BrainEvent::SaveState(req)) }.boxed_local()); continue; }
            Some(Ok((id, req))) = loads.next() => { heard.push_back(async move { (Asked::Load(sh_.heard(&ep_.load, id).await), BrainEvent::LoadState(req)) }.boxed_local()); continue; }
            Some((a, ev)) = heard.next(), if !heard.is_empty() => { asked = Some(a); ev }
            Some((name, value)) = changes.recv() => BrainEvent::Parameter(name, value),
            _ = watchdog.tick() => BrainEvent::Watchdog,
            _ = diag_tick.tick(), if p.diagnostics_period > 0.0 => BrainEvent::Diagnostics,
            e = &mut dds_ended => return Err(e.into()),
        };
        ep.execute(&sh, brain.handle(event, Instant::now(), sh.now()), asked);
    }
    drop(heard);
    sh.shutdown().await;
    Ok(())
}

fn main() -> ExitCode {
    node_main(
        "cfcs_brain",
        "the CFCS learner as a ROS 2 node",
        &BrainParams::specs(),
        run,
    )
}
