//! `cfcs_brain`: the coevolutionary fuzzy classifier system as a ROS 2 node. Subscribes to the
//! eight IR ranges (`ir0`..`ir7`; the six front ones are perceived) and `camera/image_raw`,
//! assembles one perception per step, decides, publishes `cmd_vel`, `/cfcs/rules` and
//! `/diagnostics`. Episodes end through the `cfcs/end_episode` service (with the reward);
//! per-step rewards may arrive on `cfcs/reward`. State: `cfcs/save_state`, `cfcs/load_state`,
//! periodic atomic checkpoints. The logic is `cfcs_ros::brain::BrainNode`; this file wires it.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use cfcs_ros::args::RosArgs;
use cfcs_ros::brain::params::BrainParams;
use cfcs_ros::brain::{
    make_learner, resumes_checkpoint, BrainEvent, BrainNode, BrainOutputs, BrainPublish, BrainReply,
};
use cfcs_ros::dds::{best_effort, domain_id, reliable, sensor_data, SENSOR_DEPTH};
use cfcs_ros::msg::{
    DiagnosticArray, EndEpisode, Float64, Image, Range, RuleBase, StateFile, Twist,
};
use cfcs_ros::params::{NodeParams, ParamTable};
use cfcs_ros::run::{node_main, period_timer, shutdown_signal};
use cfcs_ros::shell::{indexed, CmdVel, Shell};
use futures::{FutureExt, StreamExt};
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel::{Info, Warn};

/// The service request an event answers.
enum Asked {
    End(RmwRequestId),
    Save(RmwRequestId),
    Load(RmwRequestId),
}

/// IR sensor `i`'s message as an event.
fn range_event(
    i: usize,
    m: ros2_client::error::ReadResult<(Range, ros2_client::MessageInfo)>,
) -> BrainEvent {
    m.map_or_else(|e| undecodable("ir", e), |(r, _)| BrainEvent::Range(i, r))
}

fn undecodable(topic: &'static str, e: impl std::fmt::Debug) -> BrainEvent {
    BrainEvent::Undecodable {
        topic,
        error: format!("{e:?}"),
    }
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
    let qos = sensor_data();
    let ranges = (0..8)
        .map(|i| sh.subscription::<Range>(&p.profile.ir_topics[i], qos.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let image = sh.subscription::<Image>(&p.profile.camera, qos)?;
    let reward = sh.subscription::<Float64>("cfcs/reward", reliable(10))?;
    let cmd = CmdVel::new(&mut sh, &p.profile.cmd_vel, p.profile.cmd_vel_type)?;
    // Best effort, as the simulator reads it: a lost repeat is made good by the next resend.
    let repeat = match &p.profile.cmd_vel_repeat {
        Some(t) => Some(sh.publisher::<Twist>(t, best_effort(5))?),
        None => None,
    };
    let rules = sh.publisher::<RuleBase>("cfcs/rules", reliable(5))?;
    let diag = sh.publisher::<DiagnosticArray>("/diagnostics", reliable(10))?;
    let end = sh.server::<EndEpisode>("cfcs/end_episode")?;
    let save = sh.server::<StateFile>("cfcs/save_state")?;
    let load = sh.server::<StateFile>("cfcs/load_state")?;
    sh.spin()?;
    if let Some(o) = &origin {
        sh.log(Info, o);
    }
    if let Some(n) = &resume_note {
        sh.log(Info, n);
    }
    sh.log(Info, &brain.up_line(domain_id()?));
    let mut range_stream = indexed(&ranges);
    let (mut images, mut rewards) = (
        Box::pin(image.async_stream()),
        Box::pin(reward.async_stream()),
    );
    let (mut ends, mut saves, mut loads) = (end.requests(), save.requests(), load.requests());
    let mut diag_tick = period_timer(p.diagnostics_period);
    let mut watchdog = period_timer((p.sensor_timeout.as_secs_f64() / 4.0).min(0.25));
    let stop = shutdown_signal();
    let dds_ended = sh.event_loop_ended();
    tokio::pin!(stop, dds_ended);
    // Sends what the brain asked for and answers the request that asked.
    let emit = |out: BrainOutputs, asked: Option<Asked>| {
        sh.log_all(&out.log);
        for m in out.publish {
            match m {
                BrainPublish::Command(t) => cmd.publish(t, sh.now()),
                BrainPublish::Repeat(t) => {
                    if let Some(r) = &repeat {
                        drop(r.publish(t));
                    }
                }
                BrainPublish::Rules(r) => drop(rules.publish(r)),
                BrainPublish::Diagnostics(d) => drop(diag.publish(d)),
            }
        }
        let sent = match (asked, out.reply) {
            (Some(Asked::End(id)), Some(BrainReply::EndEpisode(r))) => end.reply(id, r),
            (Some(Asked::Save(id)), Some(BrainReply::State(r))) => save.reply(id, r),
            (Some(Asked::Load(id)), Some(BrainReply::State(r))) => load.reply(id, r),
            _ => Ok(()),
        };
        if let Err(e) = sent {
            sh.log(Warn, &e.to_string());
        }
    };
    loop {
        // The ranges already in their readers, taken without a wake-up of their own: our
        // simulator publishes a step's ranges before its image, so in lock-step the node
        // wakes once a step, for the image, instead of some four times (each wake-up costs
        // this thread and RustDDS's). At most what the readers hold, so that a flood of
        // ranges cannot starve the other inputs.
        for _ in 0..ranges.len() * SENSOR_DEPTH {
            let Some(Some((i, m))) = range_stream.next().now_or_never() else {
                break;
            };
            emit(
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
            Some(Ok((id, req))) = ends.next() => { asked = Some(Asked::End(sh.heard(&end, id).await)); BrainEvent::EndEpisode(req) }
            Some(Ok((id, req))) = saves.next() => { asked = Some(Asked::Save(sh.heard(&save, id).await)); BrainEvent::SaveState(req) }
            Some(Ok((id, req))) = loads.next() => { asked = Some(Asked::Load(sh.heard(&load, id).await)); BrainEvent::LoadState(req) }
            Some((name, value)) = changes.recv() => BrainEvent::Parameter(name, value),
            _ = watchdog.tick() => BrainEvent::Watchdog,
            _ = diag_tick.tick(), if p.diagnostics_period > 0.0 => BrainEvent::Diagnostics,
            e = &mut dds_ended => return Err(e.into()),
        };
        emit(brain.handle(event, Instant::now(), sh.now()), asked);
    }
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
