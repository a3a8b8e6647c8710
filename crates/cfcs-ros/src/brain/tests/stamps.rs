//! Stamps and time bases: foreign, absurd, missing and restarted clocks.

use super::*;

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
pub(super) fn next(sim: &mut SimNode, twist: &Twist) -> Sensors {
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
