use std::time::Duration;

use super::*;
use crate::msg::DiagnosticStatus;
use crate::params::NodeParams;
use crate::sim::params::SimNodeParams;
use crate::sim::{CommandEffect, Sensors, SimNode};
use khepera::{SimParams, WorldSpec};

fn brain_with(p: BrainParams) -> BrainNode {
    let learner = Learner::from_seed(cfcs::CfcsConfig::default(), 3).unwrap();
    BrainNode::new(p, learner, "/cfcs_brain")
}

fn brain() -> BrainNode {
    brain_with(BrainParams::defaults())
}

fn lock_step_sim() -> SimNode {
    let world = WorldSpec::named_or_file("fig4").unwrap();
    SimNode::new(
        world,
        SimParams::default(),
        SimNodeParams::defaults(),
        "/khepera_sim",
    )
}

const T0: Time = Time { sec: 0, nanosec: 0 };

/// The wheel commands among the outputs.
fn commands(out: &BrainOutputs) -> Vec<Twist> {
    out.publish
        .iter()
        .filter_map(|p| match p {
            BrainPublish::Command(t) => Some(*t),
            _ => None,
        })
        .collect()
}

/// Feeds one step's sensors in the given order at `now`; returns the command, if any.
fn feed_at(b: &mut BrainNode, s: &Sensors, image_first: bool, now: Instant) -> Option<Twist> {
    let mut events: Vec<BrainEvent> = s
        .ranges
        .iter()
        .enumerate()
        .map(|(i, r)| BrainEvent::Range(i, r.clone()))
        .collect();
    let image = BrainEvent::Image(s.image.clone());
    if image_first {
        events.insert(0, image);
    } else {
        events.push(image);
    }
    let mut cmds = Vec::new();
    for e in events {
        cmds.extend(commands(&b.handle(e, now, T0)));
    }
    assert!(cmds.len() <= 1, "one decision per perception");
    cmds.pop()
}

fn feed(b: &mut BrainNode, s: &Sensors, image_first: bool) -> Option<Twist> {
    feed_at(b, s, image_first, Instant::now())
}

#[test]
fn one_decision_per_stamp_in_any_arrival_order() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let mut b = brain();
    let twist = feed(&mut b, &s, true).expect("complete perception");
    assert!(
        feed(&mut b, &s, false).is_none(),
        "a resend is not answered again"
    );
    assert_eq!(b.duplicates(), 1);
    let CommandEffect::Stepped(s2) = sim.command(&twist, Instant::now()).0 else {
        panic!()
    };
    assert!(feed(&mut b, &s2, false).is_some());
    assert_eq!(b.learner().counters().steps, 2);
}

/// The repeated commands among the outputs.
fn repeats(out: &BrainOutputs) -> Vec<Twist> {
    out.publish
        .iter()
        .filter_map(|p| match p {
            BrainPublish::Repeat(t) => Some(*t),
            _ => None,
        })
        .collect()
}

/// Lock-step: the perception answered last, sent again, is answered by its command again (on
/// `cmd_vel_repeat`), not by a new decision; one sent again before it was answered is not.
#[test]
fn a_perception_sent_again_once_answered_repeats_its_command() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let mut b = brain();
    let now = Instant::now();
    // Part of it, before it was whole: nothing to repeat; then it decides once.
    for (i, r) in s.ranges.iter().enumerate().take(3) {
        let out = b.handle(BrainEvent::Range(i, r.clone()), now, T0);
        assert!(repeats(&out).is_empty() && commands(&out).is_empty());
    }
    let twist = feed(&mut b, &s, false).expect("complete perception");
    // Sent again once answered: the ranges draw nothing, the image its command again.
    for (i, r) in s.ranges.iter().enumerate() {
        let out = b.handle(BrainEvent::Range(i, r.clone()), now, T0);
        assert!(
            commands(&out).is_empty() && repeats(&out).is_empty(),
            "ranges never repeat"
        );
    }
    let out = b.handle(BrainEvent::Image(s.image.clone()), now, T0);
    assert!(commands(&out).is_empty(), "no new decision");
    assert_eq!(
        repeats(&out),
        vec![twist],
        "its command, once per image sent again"
    );
    assert_eq!((b.repeats, b.learner().counters().steps), (1, 1));
    // An image older than the perception answered last is a new time base, never a resend.
    let CommandEffect::Stepped(s2) = sim.command(&twist, now).0 else {
        panic!()
    };
    assert!(feed(&mut b, &s2, false).is_some());
    let out = b.handle(BrainEvent::Image(s.image.clone()), now, T0);
    assert!(repeats(&out).is_empty());
    assert_eq!(b.repeats, 1);
}

#[test]
fn ranges_are_awaited_only_while_an_image_waits_for_them() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let mut b = brain();
    let now = Instant::now();
    assert!(
        !b.awaits_ranges(),
        "exact sync: no image, no range can decide"
    );
    let cmds = b.handle(BrainEvent::Image(s.image.clone()), now, T0);
    assert!(commands(&cmds).is_empty());
    assert!(b.awaits_ranges(), "the image waits for its ranges");
    let mut decided = Vec::new();
    for (i, r) in s.ranges.iter().enumerate() {
        decided.extend(commands(&b.handle(
            BrainEvent::Range(i, r.clone()),
            now,
            T0,
        )));
    }
    assert_eq!(decided.len(), 1);
    assert!(!b.awaits_ranges(), "answered: nothing waits");
    let mut p = BrainParams::defaults();
    p.profile.sync = SyncMode::Latest;
    assert!(
        brain_with(p).awaits_ranges(),
        "latest sync: every range counts"
    );
}

#[test]
fn a_repeated_episode_end_learns_once() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let mut b = brain();
    feed(&mut b, &s, true).unwrap();
    let end = |b: &mut BrainNode, episode, reward| {
        let out = b.handle(
            BrainEvent::EndEpisode(EndEpisodeRequest { episode, reward }),
            Instant::now(),
            T0,
        );
        assert!(
            matches!(out.publish[..], [BrainPublish::Rules(_)]),
            "the rule base at each end"
        );
        match out.reply {
            Some(BrainReply::EndEpisode(r)) => r,
            r => panic!("{r:?}"),
        }
    };
    let first = end(&mut b, 7, 100.0);
    let state = b.learner().save_json();
    assert_eq!(end(&mut b, 7, 100.0), first, "the same response");
    assert_eq!(b.learner().save_json(), state, "nothing learned twice");
    assert_eq!(end(&mut b, 8, 0.0).episodes, 2);
    assert_eq!(end(&mut b, 0, 0.0).episodes, 3);
    assert_eq!(
        end(&mut b, 0, 0.0).episodes,
        4,
        "unnumbered ends are never deduplicated"
    );
}

#[test]
fn mismatched_stamps_wait() {
    let mut sim = lock_step_sim();
    let (_, mut s) = sim.reset(1, 1);
    let mut b = brain();
    s.image.header.stamp.nanosec += 1;
    assert!(feed(&mut b, &s, false).is_none());
}

#[test]
fn bad_input_is_counted_not_fatal() {
    let mut b = brain();
    let now = Instant::now();
    let r = Range {
        max_range: 0.05,
        range: f32::NAN,
        ..Default::default()
    };
    let out = b.handle(BrainEvent::Range(0, r), now, T0);
    assert_eq!(out.log.len(), 1, "logged: {:?}", out.log);
    let img = msg::Image {
        encoding: "rgb8".into(),
        width: 80,
        height: 60,
        step: 240,
        data: vec![0; 10],
        ..Default::default()
    };
    b.handle(BrainEvent::Image(img), now, T0);
    b.handle(
        BrainEvent::Undecodable {
            topic: "image",
            error: "truncated".into(),
        },
        now,
        T0,
    );
    assert_eq!(b.rejected_total(), 3);
    assert_eq!(b.rejected["undecodable"], 1);
    let out = b.handle(
        BrainEvent::EndEpisode(EndEpisodeRequest {
            episode: 0,
            reward: f64::NAN,
        }),
        now,
        T0,
    );
    assert!(matches!(out.reply, Some(BrainReply::EndEpisode(ref r)) if !r.success));
}

proptest::proptest! {
    /// Hostile sensor messages between good ones never poison learning: every command is
    /// finite, every strength stays finite, and decisions go on.
    #[test]
    fn hostile_inputs_never_poison_learning(
        bad in proptest::collection::vec((0usize..8, proptest::num::f32::ANY, 0u32..100, 0usize..20000), 1..30),
    ) {
        let mut sim = lock_step_sim();
        let (_, mut s) = sim.reset(2, 1);
        let mut b = brain();
        let mut decisions = 0;
        for (i, range, w, len) in bad {
            let mut r = s.ranges[i].clone();
            r.range = range;
            b.handle(BrainEvent::Range(i, r), Instant::now(), T0);
            let img = msg::Image { width: w, height: 60, step: w * 3, encoding: "rgb8".into(), data: vec![7; len], ..Default::default() };
            b.handle(BrainEvent::Image(img), Instant::now(), T0);
            let twist = feed(&mut b, &s, false);
            proptest::prop_assert!(twist.is_some(), "good sensors after hostile ones are decided on");
            let twist = twist.unwrap();
            decisions += 1;
            proptest::prop_assert!(twist.linear.x.is_finite() && twist.angular.z.is_finite());
            match sim.command(&twist, Instant::now()).0 {
                CommandEffect::Stepped(n) => s = *n,
                _ => { let (_, n) = sim.reset(2, 2 + decisions); s = n; }
            }
        }
        proptest::prop_assert!(decisions > 0);
        b.handle(BrainEvent::EndEpisode(EndEpisodeRequest { episode: 0, reward: 100.0 }), Instant::now(), T0);
        proptest::prop_assert!(b.learner().rules().rules().iter().all(|r| r.strength.is_finite()));
    }
}

#[test]
fn state_round_trips_through_a_file() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("s.json");
    let mut b = brain();
    b.save(&p).unwrap();
    let before = b.learner().save_json();
    b.load(&p).unwrap();
    assert_eq!(b.learner().save_json(), before);
    std::fs::write(&p, "{ broken").unwrap();
    assert!(b.load(&p).is_err());
    assert_eq!(
        b.learner().save_json(),
        before,
        "a bad file leaves the learner as it was"
    );
    let left: Vec<_> = std::fs::read_dir(d.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "no temporary file left behind");
}

#[test]
fn a_real_robots_wheels_stop_once_when_its_sensors_go_silent() {
    let mut p = BrainParams::defaults();
    p.profile = p.profile.with_sync(SyncMode::Latest);
    let mut b = brain_with(p);
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let t0 = Instant::now();
    // Move the robot: decisions until one of them drives the wheels.
    let mut step = s;
    let mut moving = false;
    for k in 0..50 {
        let now = t0 + Duration::from_millis(10 * k);
        let Some(t) = feed_at(&mut b, &step, false, now) else {
            continue;
        };
        moving = t != Twist::default();
        if moving {
            break;
        }
        let CommandEffect::Stepped(n) = sim.command(&t, now).0 else {
            break;
        };
        step = *n;
    }
    assert!(moving, "some decision drives the wheels");
    let fresh = b.handle(BrainEvent::Watchdog, t0 + Duration::from_millis(600), T0);
    assert!(
        fresh.publish.is_empty(),
        "within sensor_timeout nothing happens"
    );
    let silent = t0 + Duration::from_secs(2);
    let out = b.handle(BrainEvent::Watchdog, silent, T0);
    assert_eq!(commands(&out), vec![Twist::default()], "one stop");
    assert!(out.log[0].1.contains("sensors stale"), "{:?}", out.log);
    let again = b.handle(
        BrainEvent::Watchdog,
        silent + Duration::from_millis(300),
        T0,
    );
    assert!(
        again.publish.is_empty() && again.log.is_empty(),
        "reported once"
    );
    let d = b.handle(BrainEvent::Diagnostics, silent, T0);
    let BrainPublish::Diagnostics(msg) = &d.publish[0] else {
        panic!()
    };
    assert_eq!(msg.status[0].level, msg::DiagnosticStatus::STALE);
    // Data back (a later stamp): it decides again and says so.
    let CommandEffect::Stepped(s) = sim.command(&Twist::default(), silent).0 else {
        panic!("the episode goes on")
    };
    let back = silent + Duration::from_secs(1);
    let mut logs = Vec::new();
    for (i, r) in s.ranges.iter().enumerate() {
        logs.extend(b.handle(BrainEvent::Range(i, r.clone()), back, T0).log);
    }
    let out = b.handle(BrainEvent::Image(s.image.clone()), back, T0);
    assert_eq!(commands(&out).len(), 1);
    assert!(
        out.log.iter().any(|(_, l)| l.contains("sensors back")),
        "{:?}",
        out.log
    );
}

#[test]
fn in_lock_step_the_watchdog_sends_nothing() {
    let mut b = brain();
    let (_, s) = lock_step_sim().reset(1, 1);
    let t0 = Instant::now();
    feed_at(&mut b, &s, true, t0).unwrap();
    let out = b.handle(BrainEvent::Watchdog, t0 + Duration::from_secs(5), T0);
    assert!(commands(&out).is_empty(), "the world waits for the brain");
}

#[test]
fn checkpoints_every_n_episodes() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("ckpt.json");
    let mut p = BrainParams::defaults();
    p.checkpoint_path = path.display().to_string();
    p.checkpoint_every = 2;
    let mut b = brain_with(p);
    let end = |b: &mut BrainNode, e| {
        b.handle(
            BrainEvent::EndEpisode(EndEpisodeRequest {
                episode: e,
                reward: 1.0,
            }),
            Instant::now(),
            T0,
        )
    };
    end(&mut b, 1);
    assert!(!path.exists(), "not after episode 1");
    end(&mut b, 2);
    let saved = read_state(&path).unwrap();
    assert_eq!(saved.counters().episodes, 2);
    end(&mut b, 3);
    assert_eq!(
        read_state(&path).unwrap().counters().episodes,
        2,
        "next at 4"
    );
    // Save and load over their services, defaulting to the checkpoint path.
    let out = b.handle(
        BrainEvent::SaveState(StateFileRequest {
            path: String::new(),
        }),
        Instant::now(),
        T0,
    );
    assert!(
        matches!(out.reply, Some(BrainReply::State(ref r)) if r.success),
        "{:?}",
        out.reply
    );
    let out = b.handle(
        BrainEvent::LoadState(StateFileRequest {
            path: d.path().join("missing.json").display().to_string(),
        }),
        Instant::now(),
        T0,
    );
    assert!(matches!(out.reply, Some(BrainReply::State(ref r)) if !r.success));
}

#[test]
fn learning_follows_its_parameter_at_run_time() {
    let mut b = brain();
    assert!(b.learner().learning());
    b.handle(
        BrainEvent::Parameter("learning".into(), Value::Bool(false)),
        Instant::now(),
        T0,
    );
    assert!(!b.learner().learning() && !b.params().learning);
    // A loaded state keeps the parameter's choice.
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("s.json");
    b.save(&p).unwrap();
    b.load(&p).unwrap();
    assert!(!b.learner().learning());
}

mod checkpoints;
mod stamps;
