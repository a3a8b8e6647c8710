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

/// Feeds one step's ranges with ROS time `clock`; the commands they brought.
fn feed_ranges(b: &mut BrainNode, s: &Sensors, now: Instant, clock: Time) -> Vec<Twist> {
    let mut cmds = Vec::new();
    for (i, r) in s.ranges.iter().enumerate() {
        cmds.extend(commands(&b.handle(
            BrainEvent::Range(i, r.clone()),
            now,
            clock,
        )));
    }
    cmds
}

/// Feeds one step's sensors (ranges, then the image) with ROS time `clock`; the command.
fn feed_clock(b: &mut BrainNode, s: &Sensors, now: Instant, clock: Time) -> Option<Twist> {
    let mut cmds = feed_ranges(b, s, now, clock);
    cmds.extend(commands(&b.handle(
        BrainEvent::Image(s.image.clone()),
        now,
        clock,
    )));
    assert!(cmds.len() <= 1, "one decision per perception");
    cmds.pop()
}

/// `s` with every stamp set to `t`.
fn stamped(s: &Sensors, t: Time) -> Sensors {
    let mut s = s.clone();
    for r in &mut s.ranges {
        r.header.stamp = t;
    }
    s.image.header.stamp = t;
    s
}

/// The two profiles' brains: our simulator's (pairing by stamp) and a real robot's (latest).
fn both_profiles() -> [(&'static str, BrainNode); 2] {
    let mut latest = BrainParams::defaults();
    latest.profile = latest.profile.with_sync(SyncMode::Latest);
    [("exact", brain()), ("latest", brain_with(latest))]
}

/// Steps `sim` with `twist` (resetting it when the episode ends); its next sensors.
fn next(sim: &mut SimNode, twist: &Twist) -> Sensors {
    match sim.command(twist, Instant::now()).0 {
        CommandEffect::Stepped(n) => *n,
        _ => sim.reset(1, 2).1,
    }
}

#[test]
fn an_absurd_future_stamp_costs_at_most_one_decision() {
    for (name, mut b) in both_profiles() {
        let mut sim = lock_step_sim();
        let (_, s) = sim.reset(1, 1);
        let t = feed_clock(&mut b, &s, Instant::now(), T0).expect("first perception");
        let s = next(&mut sim, &t);
        let far = Time {
            sec: i32::MAX,
            nanosec: 0,
        };
        feed_clock(&mut b, &stamped(&s, far), Instant::now(), T0);
        let s2 = next(&mut sim, &t);
        assert!(
            feed_clock(&mut b, &s2, Instant::now(), T0).is_some(),
            "{name}: the next good perception is decided"
        );
        assert!(
            b.assembly.jumps_back >= 1,
            "{name}: counted as a new time base"
        );
    }
    // With a real robot's clock known, such a stamp is refused outright.
    let [_, (_, mut b)] = both_profiles();
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let wall = Time::now();
    let far = Time {
        sec: i32::MAX,
        nanosec: 0,
    };
    assert!(feed_clock(&mut b, &stamped(&s, far), Instant::now(), wall).is_none());
    assert_eq!(
        b.rejected["stamp_ahead"], 9,
        "the eight ranges and the image"
    );
    assert!(feed_clock(&mut b, &stamped(&s, wall), Instant::now(), wall).is_some());
    assert_eq!(
        b.assembly.jumps_back, 0,
        "a refused stamp never moves the time base"
    );
}

#[test]
fn a_robot_that_does_not_stamp_is_decided_on_every_perception() {
    for (name, mut b) in both_profiles() {
        let mut sim = lock_step_sim();
        let (_, mut s) = sim.reset(1, 1);
        for k in 0..5 {
            let t = feed_clock(&mut b, &stamped(&s, T0), Instant::now(), T0);
            let t = t.unwrap_or_else(|| panic!("{name}: perception {k} not decided"));
            s = next(&mut sim, &t);
        }
        assert!(b.assembly.unstamped > 0);
        assert_eq!(b.duplicates(), 0, "{name}: no zero stamp is a resend");
    }
}

#[test]
fn unstamped_perceptions_among_stamped_ones_never_step_a_lock_step_world() {
    // Paired by stamp: another publisher's unstamped ranges and image, complete, between two
    // of the simulator's steps, are refused and decide nothing; the steps go on.
    let mut sim = lock_step_sim();
    let (_, mut s) = sim.reset(1, 1);
    let mut b = brain();
    for _ in 0..3 {
        let t = feed_clock(&mut b, &s, Instant::now(), T0).expect("a stamped step");
        s = next(&mut sim, &t);
    }
    let foreign = stamped(&s, T0);
    assert!(feed_clock(&mut b, &foreign, Instant::now(), T0).is_none());
    assert_eq!(b.rejected.get("unstamped_among_stamped"), Some(&9));
    assert_eq!(b.assembly.unstamped, 0);
    assert!(feed_clock(&mut b, &s, Instant::now(), T0).is_some());
    // Unstamped from the start (a driver that does not stamp), then stamped, then unstamped
    // again: paired by stamp, the last is refused; a real robot's brain (latest) decides it.
    let mut latest = BrainParams::defaults();
    latest.profile = latest.profile.with_sync(SyncMode::Latest);
    for (name, mut b) in [("exact", brain()), ("latest", brain_with(latest))] {
        let (_, s) = lock_step_sim().reset(1, 1);
        assert!(
            feed_clock(&mut b, &stamped(&s, T0), Instant::now(), T0).is_some(),
            "{name}"
        );
        assert!(
            feed_clock(&mut b, &s, Instant::now(), T0).is_some(),
            "{name}"
        );
        let unstamped_after = feed_clock(&mut b, &stamped(&s, T0), Instant::now(), T0);
        assert_eq!(unstamped_after.is_some(), name == "latest", "{name}");
    }
}

#[test]
fn a_clock_that_goes_back_or_a_restarted_simulator_is_a_new_time_base() {
    for (name, mut b) in both_profiles() {
        // An old simulator that has run for a while...
        let mut old = lock_step_sim();
        let (_, mut s) = old.reset(1, 1);
        for _ in 0..30 {
            let t = feed_clock(&mut b, &s, Instant::now(), T0).expect("decided");
            s = next(&mut old, &t);
        }
        // ...then a new one, its clock from the start: decided at once, and on.
        let mut new = lock_step_sim();
        let (_, mut s) = new.reset(1, 1);
        for k in 0..3 {
            let t = feed_clock(&mut b, &s, Instant::now(), T0);
            let t =
                t.unwrap_or_else(|| panic!("{name}: step {k} of the new simulator not decided"));
            s = next(&mut new, &t);
        }
        assert_eq!(b.assembly.jumps_back, 1, "{name}");
        // The jump is logged, and resends are still resends.
        let t = feed_clock(&mut b, &s, Instant::now(), T0).expect("decided");
        assert!(
            feed_clock(&mut b, &s, Instant::now(), T0).is_none(),
            "{name}: a resend"
        );
        let _ = next(&mut new, &t);
    }
}

#[test]
fn every_field_of_a_range_is_checked_on_all_eight_sensors() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let good = s.ranges[7].clone();
    type Spoil = Box<dyn Fn(&mut Range)>;
    let cases: Vec<(&str, Spoil)> = vec![
        ("radiation_type", Box::new(|r| r.radiation_type = 2)),
        ("non_finite", Box::new(|r| r.field_of_view = f32::NAN)),
        ("non_finite", Box::new(|r| r.variance = f32::INFINITY)),
        ("non_finite", Box::new(|r| r.min_range = f32::NAN)),
        ("negative", Box::new(|r| r.min_range = -1.0)),
        ("bad_stamp", Box::new(|r| r.header.stamp.nanosec = u32::MAX)),
        ("bad_stamp", Box::new(|r| r.header.stamp.sec = -5)),
        (
            "too_large",
            Box::new(|r| r.header.frame_id = "x".repeat(1 << 20)),
        ),
        ("range_nan", Box::new(|r| r.range = f32::NAN)),
    ];
    for (key, spoil) in cases {
        let mut b = brain();
        for i in [0, 6, 7] {
            let mut r = good.clone();
            spoil(&mut r);
            b.handle(BrainEvent::Range(i, r), Instant::now(), T0);
        }
        assert_eq!(b.rejected.get(key), Some(&3), "{key}: {:?}", b.rejected);
    }
    let mut b = brain();
    let mut img = s.image.clone();
    img.data = vec![0; (8 << 20) + 1];
    b.handle(BrainEvent::Image(img), Instant::now(), T0);
    assert_eq!(b.rejected.get("too_large"), Some(&1));
}

#[test]
fn the_diagnostic_level_is_about_the_last_period() {
    let mut b = brain();
    let level = |b: &mut BrainNode| {
        let out = b.handle(BrainEvent::Diagnostics, Instant::now(), T0);
        match &out.publish[..] {
            [BrainPublish::Diagnostics(d)] => d.status[0].level,
            other => panic!("{other:?}"),
        }
    };
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    feed_clock(&mut b, &s, Instant::now(), T0);
    assert_eq!(level(&mut b), DiagnosticStatus::OK);
    let mut r = s.ranges[0].clone();
    r.range = f32::NAN;
    b.handle(BrainEvent::Range(0, r), Instant::now(), T0);
    assert_eq!(level(&mut b), DiagnosticStatus::WARN);
    assert_eq!(
        level(&mut b),
        DiagnosticStatus::OK,
        "no refusal since: OK again"
    );
    assert_eq!(b.rejected_total(), 1, "the total stays");
}

#[test]
fn a_range_with_a_foreign_stamp_does_not_delay_the_step() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    let mut b = brain();
    let now = Instant::now();
    for (i, r) in s.ranges.iter().enumerate() {
        b.handle(BrainEvent::Range(i, r.clone()), now, T0);
        // Another publisher's reading of the same sensor, stamped otherwise (future, past).
        for sec in [i32::MAX, 0, 5] {
            let mut f = r.clone();
            f.header.stamp = Time { sec, nanosec: 7 };
            b.handle(BrainEvent::Range(i, f), now, T0);
        }
    }
    let out = b.handle(BrainEvent::Image(s.image.clone()), now, T0);
    assert_eq!(
        commands(&out).len(),
        1,
        "decided on the step's own readings"
    );
    assert_eq!(
        b.assembly.jumps_back, 0,
        "stray ranges never move the time base"
    );
}

#[test]
fn an_image_with_a_foreign_stamp_does_not_delay_the_step() {
    let mut sim = lock_step_sim();
    let (_, s) = sim.reset(1, 1);
    // The step's own decision, fed in the usual order, is the reference.
    let want = feed(&mut brain(), &s, true).expect("the step decides");
    let now = Instant::now();
    for foreign in [
        T0,
        Time { sec: 5, nanosec: 7 },
        Time {
            sec: i32::MAX,
            nanosec: 7,
        },
    ] {
        let mut b = brain();
        // The step's image first, then another publisher's valid image (unstamped, or stamped
        // otherwise; longer data than needed is accepted), then the step's ranges.
        assert!(commands(&b.handle(BrainEvent::Image(s.image.clone()), now, T0)).is_empty());
        let mut f = s.image.clone();
        f.header.stamp = foreign;
        f.data = vec![200; f.data.len() + 1000];
        assert!(commands(&b.handle(BrainEvent::Image(f), now, T0)).is_empty());
        assert_eq!(
            feed_ranges(&mut b, &s, now, T0),
            vec![want],
            "decided on the step's own image, foreign stamp {foreign:?}"
        );
    }
}

/// The brain's reply to `cfcs/end_episode`.
fn end_reply(b: &mut BrainNode, episode: u64, reward: f64) -> EndEpisodeResponse {
    let out = b.handle(
        BrainEvent::EndEpisode(EndEpisodeRequest { episode, reward }),
        Instant::now(),
        T0,
    );
    match out.reply {
        Some(BrainReply::EndEpisode(r)) => r,
        r => panic!("{r:?}"),
    }
}

/// Parameters that checkpoint every episode to `path`.
fn checkpoint_params(path: &Path) -> BrainParams {
    let mut p = BrainParams::defaults();
    p.checkpoint_path = path.display().to_string();
    p.checkpoint_every = 1;
    p
}

/// A brain checkpointing every episode to `path`.
fn checkpointing(path: &Path) -> BrainNode {
    brain_with(checkpoint_params(path))
}

/// A brain resumed from checkpoint `path`, as `cfcs_brain` resumes one, and what
/// [`BrainNode::resumed`] said.
fn resumed_from(path: &Path) -> (BrainNode, String) {
    let mut p = checkpoint_params(path);
    p.resume = true;
    assert!(resumes_checkpoint(&p));
    let (learner, _) = make_learner(&p).unwrap();
    let mut b = BrainNode::new(p, learner, "/cfcs_brain");
    let said = b.resumed();
    (b, said)
}

/// A lock-step world the brains of a test decide in, one perception after another.
struct World {
    sim: SimNode,
    sensors: Sensors,
}

impl World {
    fn new() -> Self {
        let mut sim = lock_step_sim();
        let (_, sensors) = sim.reset(1, 1);
        Self { sim, sensors }
    }

    /// `b` decides on the current perception, and the world steps.
    fn decide(&mut self, b: &mut BrainNode) {
        let twist = feed(b, &self.sensors, true).expect("a decision");
        self.sensors = next(&mut self.sim, &twist);
    }
}

/// The names of the files in `dir`, sorted.
fn file_names(dir: &Path) -> Vec<String> {
    let mut n: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    n.sort();
    n
}

#[test]
fn checkpoints_put_in_place_only_are_the_files_flushed_to_disk() {
    // checkpoint_sync false skips the fsyncs, nothing else: the same two files, whole, no
    // temporary file left, and a brain resumed from them answers as one resumed from a
    // flushed checkpoint.
    let files = |durability| {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("ckpt.json");
        let mut p = checkpoint_params(&path);
        p.checkpoint_sync = durability;
        let mut w = World::new();
        let mut a = brain_with(p);
        for e in 1..=2 {
            w.decide(&mut a);
            assert!(end_reply(&mut a, e, -50.0).success);
        }
        drop(a);
        let names = file_names(d.path());
        let (mut b, said) = resumed_from(&path);
        let retried = end_reply(&mut b, 2, -50.0);
        (
            names,
            std::fs::read(&path).unwrap(),
            std::fs::read(end_record_path(&path)).unwrap(),
            said,
            retried,
        )
    };
    let node = files(Durability::Node);
    assert_eq!(node.0, ["ckpt.json", "ckpt.json.end.json"]);
    assert_eq!(node, files(Durability::Disk));
    assert!(node.4.success && node.4.episodes == 2, "{:?}", node.4);
}

#[test]
fn an_atomic_write_replaces_the_file_whole_and_leaves_nothing_behind() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("state.json");
    let names = || file_names(d.path());
    for durability in [Durability::Node, Durability::Disk] {
        // The first write creates the file, the next ones replace it (on Linux by an
        // exchange, the old file then removed).
        write_atomic(&path, b"first", durability).unwrap();
        let mut reader = std::fs::File::open(&path).unwrap();
        write_atomic(&path, b"second, longer", durability).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second, longer");
        assert_eq!(names(), ["state.json"], "no temporary file left");
        let mut old = String::new();
        std::io::Read::read_to_string(&mut reader, &mut old).unwrap();
        assert_eq!(old, "first", "an open reader keeps the whole old file");
        std::fs::remove_file(&path).unwrap();
    }
    // A directory in the way is refused, and stays where it is.
    std::fs::create_dir(&path).unwrap();
    assert!(write_atomic(&path, b"x", Durability::Node).is_err());
    assert!(path.is_dir());
    assert_eq!(names(), ["state.json"]);
}

#[test]
fn a_resumed_brain_ends_only_episodes_it_lived_or_its_checkpoint_holds() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("ckpt.json");
    let mut w = World::new();
    let mut a = checkpointing(&path);
    w.decide(&mut a);
    let first = end_reply(&mut a, 1, -50.0);
    assert!(first.success);
    // Episode 2 is lived, and the brain dies before ending it (after the simulator did).
    w.decide(&mut a);
    drop(a);
    let (mut b, _) = resumed_from(&path);
    let state = b.learner().save_json();
    let ckpt = std::fs::read(&path).unwrap();
    assert_eq!(
        end_reply(&mut b, 1, -50.0),
        first,
        "a retried end of episode 1"
    );
    let refused = end_reply(&mut b, 2, -50.0);
    assert!(
        !refused.success && refused.message.starts_with("not lived:"),
        "{refused:?}"
    );
    assert_eq!(refused.episodes, 1);
    assert_eq!(b.learner().save_json(), state, "nothing learned");
    assert_eq!(std::fs::read(&path).unwrap(), ckpt, "no checkpoint written");
    // Run again, episode 2 is this brain's own.
    w.decide(&mut b);
    let second = end_reply(&mut b, 2, -50.0);
    assert!(second.success && second.episodes == 2, "{second:?}");
    // This brain dies after its checkpoint but before its reply reached the caller: the next
    // one answers the retry from the checkpoint's end record and learns nothing twice.
    drop(b);
    let (mut c, _) = resumed_from(&path);
    let state = c.learner().save_json();
    assert_eq!(end_reply(&mut c, 2, -50.0), second);
    assert_eq!(c.learner().save_json(), state);
}

#[test]
fn an_end_record_ahead_of_its_checkpoint_is_ignored() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("ckpt.json");
    let mut w = World::new();
    let mut a = checkpointing(&path);
    for e in 1..=2 {
        w.decide(&mut a);
        end_reply(&mut a, e, -50.0);
    }
    let record = end_record_path(&path);
    let ahead = std::fs::read(&record).unwrap();
    drop(a);
    // The state of episode 1 with the record of episode 2: a brain died between the two
    // writes of the checkpoint of episode 2.
    let mut w = World::new();
    let mut one = checkpointing(&path);
    w.decide(&mut one);
    assert_eq!(end_reply(&mut one, 1, -50.0).episodes, 1);
    std::fs::write(&record, &ahead).unwrap();
    let (mut b, said) = resumed_from(&path);
    assert!(said.contains("ignored"), "{said}");
    let r = end_reply(&mut b, 2, -50.0);
    assert!(r.message.starts_with("not lived:"), "{r:?}");
}
