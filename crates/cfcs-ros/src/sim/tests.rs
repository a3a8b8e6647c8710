//! The simulator node's tests: episodes, clock modes, writer pairing, repeats, diagnostics.

use super::*;
use crate::params::NodeParams;
use std::time::{Duration, Instant};

fn core(mode: ClockMode) -> SimNode {
    let node = SimNodeParams {
        clock_mode: mode,
        ..SimNodeParams::defaults()
    };
    SimNode::new(
        WorldSpec::named_or_file("fig4").unwrap(),
        SimParams::default(),
        node,
        "/khepera_sim",
    )
}

#[test]
fn lock_step_steps_once_per_command_and_ends() {
    let mut c = core(ClockMode::LockStep);
    let w = c.wheels();
    let (_, _) = c.command(&w.to_twist(1.0, 1.0), Instant::now());
    assert_eq!(
        c.counters.ignored_commands, 1,
        "no episode before the first reset"
    );
    let (st, s0) = c.reset(7, 1);
    assert_eq!(st.outcome, EpisodeStatus::RUNNING);
    assert_eq!(s0.ranges.len(), 8);
    assert_eq!(s0.image.data.len(), 80 * 60 * 3);
    let mut steps = 0;
    loop {
        match c.command(&w.to_twist(0.3, -0.3), Instant::now()).0 {
            CommandEffect::Stepped(s) => assert!(s.clock.clock > s0.clock.clock),
            CommandEffect::Ended(st, _, _) => {
                assert_eq!(st.outcome, EpisodeStatus::TIMEOUT);
                break;
            }
            e => panic!("{e:?}"),
        }
        steps += 1;
    }
    assert_eq!(steps + 1, c.sim().steps());
    assert_eq!(c.phase(), Phase::Done);
}

#[test]
fn same_episode_same_world_as_in_process() {
    let mut c = core(ClockMode::LockStep);
    let (st, _) = c.reset(11, 5);
    assert_eq!(st.seed, cfcs_experiment::experiment::episode_seed(11, 5));
    let mut sim = Sim::new(
        WorldSpec::named_or_file("fig4").unwrap(),
        SimParams::default(),
    );
    sim.reset(st.seed);
    assert_eq!(sim.pose(), c.sim().pose());
}

#[test]
fn a_retried_reset_does_not_restart_the_episode() {
    let mut c = core(ClockMode::LockStep);
    let w = c.wheels();
    let (a, b) = ([1; 16], [2; 16]);
    let ResetEffect::Started(st, _) = c.request_reset(a, 3, 1) else {
        panic!("first request starts the episode")
    };
    assert_eq!(st.outcome, EpisodeStatus::RUNNING);
    c.command(&w.to_twist(0.5, 0.5), Instant::now());
    let moved = c.sim().pose();
    // The same client again (a retry): the episode goes on where it was.
    let ResetEffect::Repeated(again) = c.request_reset(a, 3, 1) else {
        panic!("a retry does not reset")
    };
    assert_eq!((again.episode, again.steps), (1, 1));
    assert_eq!(c.sim().pose(), moved);
    assert_eq!(c.counters.repeated_resets, 1);
    // Ended, then retried: the final status again.
    while !matches!(
        c.command(&w.to_twist(0.3, -0.3), Instant::now()).0,
        CommandEffect::Ended(..)
    ) {}
    let ResetEffect::Repeated(fin) = c.request_reset(a, 3, 1) else {
        panic!()
    };
    assert_eq!(fin.outcome, EpisodeStatus::TIMEOUT);
    // Another client, another episode, or a direct reset: a new start.
    assert!(matches!(c.request_reset(b, 3, 1), ResetEffect::Started(..)));
    assert!(matches!(c.request_reset(b, 3, 2), ResetEffect::Started(..)));
    c.reset(3, 2);
    assert!(matches!(c.request_reset(b, 3, 2), ResetEffect::Started(..)));
    assert_eq!(c.counters.episodes, 5);
}

#[test]
fn real_time_stops_after_the_command_timeout() {
    let mut c = core(ClockMode::RealTime);
    c.reset(1, 1);
    let t0 = Instant::now();
    let w = c.wheels();
    assert!(matches!(
        c.command(&w.to_twist(1.0, 1.0), t0).0,
        CommandEffect::Stored
    ));
    c.tick(t0 + Duration::from_millis(100), Duration::from_millis(500));
    let moved = c.sim().pose();
    c.tick(t0 + Duration::from_secs(2), Duration::from_millis(500));
    assert_eq!(c.sim().pose(), moved, "stopped once the command is stale");
    assert_eq!(c.counters.timeout_stops, 1);
}

#[test]
fn non_finite_commands_count_as_stop() {
    let mut c = core(ClockMode::LockStep);
    c.reset(1, 1);
    let p0 = c.sim().pose();
    let mut t = Twist::default();
    t.angular.z = f64::INFINITY;
    let (e, why) = c.command(&t, Instant::now());
    assert!(why.is_some());
    assert!(matches!(e, CommandEffect::Stepped(_)));
    assert_eq!(c.sim().pose(), p0);
    assert_eq!(c.counters.rejected_commands, 1);
}

#[test]
fn lock_step_resends_an_unanswered_perception_after_the_resend_period() {
    let mut c = core(ClockMode::LockStep);
    let t0 = Instant::now();
    let out = c.handle(
        SimEvent::Reset {
            client: [1; 16],
            request: ResetEpisodeRequest {
                run_seed: 2,
                episode: 1,
            },
        },
        t0,
    );
    assert!(matches!(
        out.publish[..],
        [SimPublish::Status(_), SimPublish::Sensors(_)]
    ));
    assert_eq!(out.reply.as_ref().map(|r| r.success), Some(true));
    assert!(c
        .handle(SimEvent::Tick, t0 + Duration::from_millis(100))
        .publish
        .is_empty());
    let late = c.handle(SimEvent::Tick, t0 + Duration::from_millis(600));
    assert!(
        matches!(late.publish[..], [SimPublish::Sensors(_)]),
        "sent again"
    );
    assert_eq!(c.counters.resends, 1);
    assert!(
        c.handle(SimEvent::Tick, t0 + Duration::from_millis(700))
            .publish
            .is_empty(),
        "not again before another period"
    );
    assert_eq!(c.tick_period(), Duration::from_millis(250));
}

/// A lock-step node with an episode started at `t0` (its first perception sent then), and
/// a command that moves the robot.
fn started(t0: Instant) -> (SimNode, Twist) {
    let mut c = core(ClockMode::LockStep);
    let request = ResetEpisodeRequest {
        run_seed: 2,
        episode: 1,
    };
    let out = c.handle(
        SimEvent::Reset {
            client: [1; 16],
            request,
        },
        t0,
    );
    assert!(matches!(out.publish[..], [_, SimPublish::Sensors(_)]));
    let go = c.wheels().to_twist(0.5, 0.5);
    (c, go)
}

fn stepped(out: &SimOutputs) -> bool {
    matches!(out.publish[..], [SimPublish::Sensors(_)])
}

/// A writer of participant `p` (the GUID prefix's twelve bytes), entity `e`.
fn writer(p: u8, e: u8) -> [u8; 16] {
    let mut id = [p; 16];
    id[12..].copy_from_slice(&[0, 0, e, 3]);
    id
}

/// A command lost on the way: the perception is sent again, the brain repeats its command,
/// and the repeat steps the world, once.
#[test]
fn a_repeated_command_answers_only_a_perception_sent_again() {
    let t0 = Instant::now();
    let (mut c, go) = started(t0);
    let (cmd, repeat) = (writer(1, 3), writer(1, 4));
    assert!(
        !stepped(&c.handle(SimEvent::Repeat(go, repeat), t0)),
        "nothing sent again yet: the first answer is on its way"
    );
    assert!(stepped(&c.handle(SimEvent::Command(go, cmd), t0)));
    // The next command is lost: the perception goes out again, the repeat answers it.
    let late = t0 + c.node.resend_period;
    assert!(stepped(&c.handle(SimEvent::Tick, late)), "sent again");
    assert!(stepped(&c.handle(SimEvent::Repeat(go, repeat), late)));
    assert!(
        !stepped(&c.handle(SimEvent::Repeat(go, repeat), late)),
        "a second repeat of it finds the world stepped"
    );
    assert_eq!(
        (
            c.counters.steps,
            c.counters.repeats,
            c.counters.ignored_repeats
        ),
        (2, 1, 2)
    );
    assert!(
        stepped(&c.handle(SimEvent::Command(go, cmd), late)),
        "the brain's next command steps as ever"
    );
}

/// A command only late (a stalled brain or simulator): the perception was sent again, the
/// late command steps the world, and the repeat the resend drew is ignored, so that no
/// perception is answered twice.
#[test]
fn a_late_command_and_its_repeat_step_the_world_once() {
    let t0 = Instant::now();
    let (mut c, go) = started(t0);
    let (cmd, repeat) = (writer(1, 3), writer(1, 4));
    let late = t0 + c.node.resend_period;
    assert!(stepped(&c.handle(SimEvent::Tick, late)), "sent again");
    assert!(stepped(&c.handle(SimEvent::Command(go, cmd), late)));
    assert!(!stepped(&c.handle(SimEvent::Repeat(go, repeat), late)));
    assert_eq!((c.counters.steps, c.counters.ignored_repeats), (1, 1));
}

/// Only the paired writer's participant repeats, and only in an episode.
#[test]
fn a_repeat_from_another_participant_or_outside_an_episode_is_ignored() {
    let t0 = Instant::now();
    let (mut c, go) = started(t0);
    assert!(stepped(&c.handle(SimEvent::Command(go, writer(1, 3)), t0)));
    let late = t0 + c.node.resend_period;
    assert!(stepped(&c.handle(SimEvent::Tick, late)));
    assert!(!stepped(
        &c.handle(SimEvent::Repeat(go, writer(9, 4)), late)
    ));
    assert!(stepped(&c.handle(SimEvent::Repeat(go, writer(1, 4)), late)));
    // A new episode forgets the resend of the last one.
    c.reset(2, 2);
    assert!(!stepped(
        &c.handle(SimEvent::Repeat(go, writer(1, 4)), late)
    ));
    assert_eq!((c.counters.repeats, c.counters.ignored_repeats), (1, 2));
    // Real time never repeats.
    let mut rt = core(ClockMode::RealTime);
    rt.reset(2, 1);
    rt.resent = true;
    assert!(!stepped(&rt.handle(SimEvent::Repeat(go, writer(1, 4)), t0)));
}

/// A resend is the very messages of the step sent (rebuilt, not sensed again), their
/// frames under the node's prefix.
#[test]
fn a_resend_repeats_the_step_messages_exactly() {
    let node = SimNodeParams {
        clock_mode: ClockMode::LockStep,
        frame_prefix: "robot1/".into(),
        ..SimNodeParams::defaults()
    };
    let world = WorldSpec::named_or_file("fig4").unwrap();
    let mut c = SimNode::new(world, SimParams::default(), node, "/khepera_sim");
    let t0 = Instant::now();
    c.reset(2, 1);
    let go = c.wheels().to_twist(0.5, 0.2);
    let out = c.handle(SimEvent::Command(go, [3; 16]), t0);
    let [SimPublish::Sensors(sent)] = &out.publish[..] else {
        panic!("a step's sensors: {:?}", out.publish)
    };
    let late = c.handle(SimEvent::Tick, t0 + c.node.resend_period);
    let [SimPublish::Sensors(again)] = &late.publish[..] else {
        panic!("sent again: {:?}", late.publish)
    };
    assert_eq!(again, sent);
    assert_eq!(c.last_sensors().as_ref(), Some(&**sent));
    assert_eq!(sent.ranges[3].header.frame_id, "robot1/ir3");
    assert_eq!(sent.image.header.frame_id, "robot1/camera");
    let odom = &sent.odom;
    assert_eq!(
        (odom.header.frame_id.as_str(), odom.child_frame_id.as_str()),
        ("robot1/odom", "robot1/base_link")
    );
    assert!(odom.twist.twist.linear.x > 0.0, "the command in force");
}

/// Ticks a real-time node (wheels stopped) until its episode ends; the ending tick's outputs.
fn tick_to_end(c: &mut SimNode, t: Instant) -> SimOutputs {
    for _ in 0..10_000 {
        let out = c.handle(SimEvent::Tick, t);
        if out
            .publish
            .iter()
            .any(|p| matches!(p, SimPublish::Ended(..)))
        {
            return out;
        }
    }
    panic!("the episode never ended");
}

#[test]
fn lock_step_steps_only_for_its_brain_until_it_falls_silent() {
    let mut c = core(ClockMode::LockStep);
    let t0 = Instant::now();
    c.reset(1, 1);
    let w = c.wheels();
    let go = w.to_twist(0.5, 0.5);
    let (brain, stranger) = ([1; 16], [9; 16]);
    let stepped = |e: &CommandEffect| matches!(e, CommandEffect::Stepped(_));
    assert!(
        stepped(&c.command_from(&go, brain, t0).0),
        "the first command pairs"
    );
    for _ in 0..100 {
        assert!(matches!(
            c.command_from(&go, stranger, t0).0,
            CommandEffect::Ignored
        ));
    }
    assert_eq!((c.counters.foreign_commands, c.counters.steps), (100, 1));
    assert!(stepped(&c.command_from(&go, brain, t0).0));
    // The brain falls silent (killed); after resend_period a new one takes over.
    let later = t0 + c.node.resend_period;
    assert!(stepped(&c.command_from(&go, stranger, later).0));
    assert_eq!(c.counters.re_paired, 1);
    assert!(
        matches!(c.command_from(&go, brain, later).0, CommandEffect::Ignored),
        "the old writer is now the stranger"
    );
    // The pairing holds across episodes: a stranger commanding first in a new episode does
    // not take the world over.
    c.reset(1, 2);
    assert!(matches!(
        c.command_from(&go, brain, later).0,
        CommandEffect::Ignored
    ));
    assert!(stepped(&c.command_from(&go, stranger, later).0));
}

#[test]
fn once_the_brain_node_is_known_only_its_participant_steps_the_world() {
    let with_brain = |brain_node: &str| {
        SimNode::new(
            WorldSpec::named_or_file("fig4").unwrap(),
            SimParams::default(),
            SimNodeParams {
                clock_mode: ClockMode::LockStep,
                brain_node: brain_node.into(),
                ..SimNodeParams::defaults()
            },
            "/khepera_sim",
        )
    };
    let mut c = with_brain("/cfcs_brain");
    let t0 = Instant::now();
    c.reset(1, 1);
    let go = c.wheels().to_twist(0.5, 0.5);
    let stepped = |e: &CommandEffect| matches!(e, CommandEffect::Stepped(_));
    // The brain's participant 1..1 and its writer; a stranger's participant 9..9.
    let (brain_part, brain) = ([1; 16], writer(1, 3));
    let stranger = [9; 16];
    // A stranger commands before anyone is known: it pairs (the brain is not known yet).
    assert!(stepped(&c.command_from(&go, stranger, t0).0));
    let nodes = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    c.handle(SimEvent::Participant([9; 16], nodes(&["/hostile"])), t0);
    assert!(
        stepped(&c.command_from(&go, stranger, t0).0),
        "still no brain known"
    );
    let out = c.handle(
        SimEvent::Participant(brain_part, nodes(&["/cfcs_brain"])),
        t0,
    );
    assert!(out.log.iter().any(|(_, m)| m.contains("/cfcs_brain found")));
    // The brain takes over at once, although the stranger was not silent.
    assert!(stepped(&c.command_from(&go, brain, t0).0));
    assert_eq!(c.counters.re_paired, 1);
    let before = c.counters.foreign_commands;
    for _ in 0..10 {
        assert!(matches!(
            c.command_from(&go, stranger, t0 + Duration::from_secs(9)).0,
            CommandEffect::Ignored
        ));
    }
    assert_eq!(
        c.counters.foreign_commands,
        before + 10,
        "even when the brain is silent"
    );
    // Another writer of the brain's participant (a restarted brain) only after silence.
    let other = writer(1, 4);
    assert!(matches!(
        c.command_from(&go, other, t0).0,
        CommandEffect::Ignored
    ));
    assert!(stepped(
        &c.command_from(&go, other, t0 + c.node.resend_period).0
    ));
    // A participant that no longer hosts the brain is forgotten; with none left, the old
    // rule (first writer, until silent) holds again.
    c.handle(SimEvent::Participant(brain_part, vec![]), t0);
    let late = t0 + c.node.resend_period * 3;
    assert!(stepped(&c.command_from(&go, stranger, late).0));
    // With brain_node empty, a brain announcement changes nothing.
    let mut c = with_brain("");
    c.reset(1, 1);
    c.handle(
        SimEvent::Participant(brain_part, nodes(&["/cfcs_brain"])),
        t0,
    );
    assert!(stepped(&c.command_from(&go, stranger, t0).0));
    assert!(matches!(
        c.command_from(&go, brain, t0).0,
        CommandEffect::Ignored
    ));
}

#[test]
fn real_time_auto_episodes_follow_each_other_and_service_mode_waits() {
    let mut c = core(ClockMode::RealTime);
    let t0 = Instant::now();
    c.start(t0);
    let first_seed = c.status().seed;
    tick_to_end(&mut c, t0);
    assert_eq!(c.phase(), Phase::Done);
    let out = c.handle(SimEvent::Tick, t0);
    assert!(
        matches!(
            out.publish[..],
            [SimPublish::Status(_), SimPublish::Sensors(_)]
        ),
        "auto: the next tick starts the next episode"
    );
    assert_eq!((c.phase(), c.status().episode), (Phase::Running, 1));
    assert_eq!(
        c.status().seed,
        cfcs_experiment::experiment::episode_seed(0, 1),
        "episode 1 of the same run"
    );
    assert_ne!(c.status().seed, first_seed);
    tick_to_end(&mut c, t0);
    c.handle(SimEvent::Tick, t0);
    assert_eq!(c.status().episode, 2, "and so on");

    let node = SimNodeParams {
        clock_mode: ClockMode::RealTime,
        episodes: EpisodeMode::Service,
        ..SimNodeParams::defaults()
    };
    let mut c = SimNode::new(
        WorldSpec::named_or_file("fig4").unwrap(),
        SimParams::default(),
        node,
        "/khepera_sim",
    );
    c.start(t0);
    tick_to_end(&mut c, t0);
    for _ in 0..5 {
        let out = c.handle(SimEvent::Tick, t0);
        assert!(out.publish.is_empty(), "service: nothing until a reset");
    }
    assert_eq!(c.phase(), Phase::Done);
}

#[test]
fn real_time_starts_episode_zero_and_follows_its_cmd_timeout() {
    let mut c = core(ClockMode::RealTime);
    let t0 = Instant::now();
    let out = c.start(t0);
    assert!(matches!(
        out.publish[..],
        [SimPublish::Status(_), SimPublish::Sensors(_)]
    ));
    assert_eq!(c.status().episode, 0);
    let w = c.wheels();
    c.handle(SimEvent::Command(w.to_twist(1.0, 1.0), [0; 16]), t0);
    c.handle(
        SimEvent::Parameter("cmd_timeout".into(), Value::Double(5.0)),
        t0,
    );
    let out = c.handle(SimEvent::Tick, t0 + Duration::from_secs(2));
    assert!(matches!(out.publish[..], [SimPublish::Sensors(_)]));
    assert_eq!(
        c.counters.timeout_stops, 0,
        "within the new timeout the command holds"
    );
    let mut t = Twist::default();
    t.linear.x = f64::NAN;
    let out = c.handle(SimEvent::Command(t, [0; 16]), t0);
    assert!(out.log[0].1.contains("cmd_vel refused"), "{:?}", out.log);
    let out = c.handle(SimEvent::Undecodable("short".into()), t0);
    assert_eq!(out.log.len(), 1);
    assert_eq!(c.counters.undecodable_commands, 1);
}

/// The brain answered the latest perception while a stranger that commanded first held the
/// pairing, so its command was refused as foreign; then its participant became known, and the
/// stranger's commands are foreign from then on. Only the brain's repeat, drawn by the resend,
/// can step the world now: it does (a stalled world in `PreemptiveForeignTest`, now and then).
#[test]
fn a_known_brains_repeat_answers_while_a_stranger_holds_the_pairing() {
    let t0 = Instant::now();
    let (mut c, go) = started(t0);
    let (brain_part, brain, brain_repeat) = ([1; 16], writer(1, 3), writer(1, 4));
    let stranger = writer(9, 3);
    assert!(stepped(&c.handle(SimEvent::Command(go, stranger), t0)));
    assert!(
        !stepped(&c.handle(SimEvent::Command(go, brain), t0)),
        "not yet known: the stranger holds the pairing"
    );
    let name = c.node.brain_node.clone();
    c.handle(SimEvent::Participant(brain_part, vec![name]), t0);
    assert!(!stepped(&c.handle(SimEvent::Command(go, stranger), t0)));
    let late = t0 + c.node.resend_period;
    assert!(stepped(&c.handle(SimEvent::Tick, late)), "sent again");
    assert!(
        !stepped(&c.handle(SimEvent::Repeat(go, writer(9, 4)), late)),
        "a stranger's repeat is not the brain's"
    );
    assert!(
        stepped(&c.handle(SimEvent::Repeat(go, brain_repeat), late)),
        "the brain's repeat answers the perception sent again"
    );
    assert!(stepped(&c.handle(SimEvent::Command(go, brain), late)));
    assert_eq!(c.counters.re_paired, 1);
}
