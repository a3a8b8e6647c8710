//! `cfcs train --record` writes, topic by topic, the very bytes the node pair publishes: the
//! recording of an in-process training run (cfcs_experiment's loop with the `InProcess`
//! observer) against the outputs of `SimNode` and `BrainNode` driven by hand in lock-step as the
//! orchestrator drives them, each message serialised as our DDS writers serialise it.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::time::Instant;

use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{train_observed, Arm};
use cfcs_ros::brain::params::BrainParams;
use cfcs_ros::brain::{make_learner, BrainEvent, BrainNode, BrainPublish};
use cfcs_ros::msg::{EndEpisodeRequest, ResetEpisodeRequest};
use cfcs_ros::params::NodeParams;
use cfcs_ros::record::{cdr_bytes, InProcess, Recorder};
use cfcs_ros::sim::params::SimNodeParams;
use cfcs_ros::sim::{world_of, SimEvent, SimNode, SimPublish};

const CONFIG: &str = "interval_episodes = 3\nmax_intervals = 1\nfrozen_episodes = 0\n\
    [sim.episode]\nmax_steps = 100\nsuccess_radius = 0.35\n[learner.rule_ga]\ninterval = 40\n";
const SEED: u64 = 3;
const RULES_PERIOD: u64 = 25;

type Topics = BTreeMap<String, Vec<Vec<u8>>>;

fn push<M: serde::Serialize>(t: &mut Topics, topic: &str, m: &M) {
    t.entry(topic.into())
        .or_default()
        .push(cdr_bytes(m).unwrap());
}

/// What the nodes publish over the run, per topic, in publication order.
fn published_by_the_nodes(config_file: &str) -> Topics {
    let mut t = Topics::new();
    let sp = SimNodeParams {
        config_file: config_file.into(),
        ..SimNodeParams::defaults()
    };
    let (world, sim_params, _) = world_of(&sp).unwrap();
    let mut sim = SimNode::new(world, sim_params, sp, "/khepera_sim");
    let bp = BrainParams {
        config_file: config_file.into(),
        seed: SEED,
        arm: Arm::Ccs,
        rules_period: RULES_PERIOD,
        ..BrainParams::defaults()
    };
    let (learner, _) = make_learner(&bp).unwrap();
    let mut brain = BrainNode::new(bp, learner, "/cfcs_brain");
    let now = Instant::now();
    let sim_out = |t: &mut Topics, out: Vec<SimPublish>| -> Option<SimPublish> {
        let mut pending = None;
        for p in out {
            match &p {
                SimPublish::Status(st) => push(t, "/episode_status", st),
                SimPublish::Sensors(s) => {
                    push(t, "/clock", &s.clock);
                    push(t, "/odom", &s.odom);
                    for (i, r) in s.ranges.iter().enumerate() {
                        push(t, &format!("/ir{i}"), r);
                    }
                    push(t, "/camera/image_raw", &s.image);
                }
                SimPublish::Ended(st, odom, clock) => {
                    push(t, "/clock", clock);
                    push(t, "/odom", odom.as_ref());
                    push(t, "/episode_status", st);
                }
                SimPublish::Diagnostics(_) => {}
            }
            pending = Some(p);
        }
        pending
    };
    let brain_out = |t: &mut Topics, out: Vec<BrainPublish>| {
        let mut cmd = None;
        for p in out {
            match p {
                BrainPublish::Command(c) => {
                    push(t, "/cmd_vel", &c);
                    cmd = Some(c);
                }
                BrainPublish::Rules(r) => push(t, "/cfcs/rules", &r),
                BrainPublish::Repeat(_) => panic!("no perception is sent again here"),
                BrainPublish::Diagnostics(_) => {}
            }
        }
        cmd
    };
    for episode in 1..=3 {
        let request = ResetEpisodeRequest {
            run_seed: SEED,
            episode,
        };
        let out = sim.handle(
            SimEvent::Reset {
                client: [1; 16],
                request,
            },
            now,
        );
        let mut last = sim_out(&mut t, out.publish);
        loop {
            match last.take() {
                Some(SimPublish::Sensors(s)) => {
                    let mut cmd = None;
                    for (i, r) in s.ranges.iter().enumerate() {
                        let o = brain.handle(BrainEvent::Range(i, r.clone()), now, sim.now());
                        cmd = cmd.or(brain_out(&mut t, o.publish));
                    }
                    let o = brain.handle(BrainEvent::Image(s.image.clone()), now, sim.now());
                    cmd = cmd.or(brain_out(&mut t, o.publish));
                    let cmd = cmd.expect("one command per perception");
                    last = sim_out(
                        &mut t,
                        sim.handle(SimEvent::Command(cmd, [2; 16]), now).publish,
                    );
                }
                Some(SimPublish::Ended(st, ..)) => {
                    let req = EndEpisodeRequest {
                        episode,
                        reward: st.reward,
                    };
                    let o = brain.handle(BrainEvent::EndEpisode(req), now, sim.now());
                    brain_out(&mut t, o.publish);
                    break;
                }
                other => panic!("unexpected {other:?}"),
            }
        }
    }
    t
}

#[test]
fn the_in_process_recording_holds_the_bytes_the_nodes_publish() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("run.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let cfg = ExperimentConfig::from_file(&config).unwrap();

    let rec = Recorder::new(Cursor::new(Vec::new())).unwrap();
    let mut obs = InProcess::new(rec, SEED, RULES_PERIOD, BrainParams::defaults().wheels);
    let run = train_observed(&cfg, Arm::Ccs, SEED, &mut |_| {}, &mut obs).unwrap();
    let bytes = obs.into_inner().unwrap().into_inner();

    let mut recorded = Topics::new();
    let mut times: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "cdr");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        recorded
            .entry(m.channel.topic.clone())
            .or_default()
            .push(m.data.to_vec());
        times
            .entry(m.channel.topic.clone())
            .or_default()
            .push(m.log_time);
    }
    let published = published_by_the_nodes(config.to_str().unwrap());

    let steps: usize = run.episodes.iter().map(|e| e.steps as usize).sum();
    assert!(run.learner.counters().replacements > 0 || run.learner.counters().covers > 0);
    assert_eq!(
        recorded.keys().collect::<Vec<_>>(),
        published.keys().collect::<Vec<_>>()
    );
    assert_eq!(
        recorded["/cmd_vel"].len(),
        steps,
        "one command per decision"
    );
    assert_eq!(
        recorded["/cfcs/rules"].len(),
        steps / RULES_PERIOD as usize + 3,
        "every rules_period decisions and at each episode end"
    );
    for (topic, msgs) in &published {
        assert_eq!(recorded[topic].len(), msgs.len(), "{topic}: count");
        for (i, (a, b)) in recorded[topic].iter().zip(msgs).enumerate() {
            assert!(a == b, "{topic}: message {i} differs");
        }
    }
    // Log times are simulated time: 0.1 s per step from 0.1 s, never decreasing.
    let clock = &times["/clock"];
    assert!(clock.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(clock[0], 100_000_000);
    assert_eq!(*clock.last().unwrap(), (steps as u64 + 1) * 100_000_000);
}
