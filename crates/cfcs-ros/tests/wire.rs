//! The recorder's CDR bytes (`cfcs_wire::record::cdr_bytes`, built on `cdr-encoding` with no
//! DDS) are the bytes our DDS writers put on the wire: RustDDS's CDR adapter, behind the
//! CDR_LE encapsulation header, for every kind of message a step, an episode and the brain
//! publish.

use cfcs::Learner;
use cfcs_ros::convert::{rule_base_msg, Wheels};
use cfcs_ros::params::NodeParams;
use cfcs_ros::record::cdr_bytes;
use cfcs_ros::sim::params::SimNodeParams;
use cfcs_ros::sim::{CommandEffect, SimNode};
use khepera::{SimParams, WorldSpec};
use ros2_client::dds::rustdds::no_key::SerializerAdapter;
use ros2_client::dds::rustdds::CDRSerializerAdapter;
use serde::Serialize;

fn same<M: Serialize>(what: &str, m: &M) {
    let dds = <CDRSerializerAdapter<M> as SerializerAdapter<M>>::to_bytes(m).unwrap();
    let ours = cdr_bytes(m).unwrap();
    assert_eq!(&ours[..4], &[0, 1, 0, 0], "{what}: CDR_LE header");
    assert_eq!(&ours[4..], &dds[..], "{what}");
}

#[test]
fn the_recorders_bytes_are_rustdds_bytes() {
    let mut sim = SimNode::new(
        WorldSpec::named_or_file("fig4").unwrap(),
        SimParams::default(),
        SimNodeParams::defaults(),
        "/khepera_sim",
    );
    let (status, s0) = sim.reset(5, 2);
    let w = Wheels::of(&Default::default());
    let twist = w.to_twist(0.3, -0.7);
    let CommandEffect::Stepped(s) = sim.command(&twist, std::time::Instant::now()).0 else {
        panic!("episode ended at once")
    };
    for (i, r) in s.ranges.iter().enumerate() {
        same(&format!("Range {i}"), r);
    }
    same("Image", &s0.image);
    same("Odometry", &s.odom);
    same("Clock", &s.clock);
    same("Twist", &twist);
    same("EpisodeStatus", &status);
    let mut learner = Learner::from_seed(cfcs::CfcsConfig::default(), 9).unwrap();
    let mut p = cfcs::Perception::new([0.2; 6], cfcs::Image::black(80, 60)).unwrap();
    p.image_mut().rgb_mut().copy_from_slice(&s.image.data);
    let d = learner.decide(&p);
    same(
        "RuleBase",
        &rule_base_msg(&learner, Some(&d), 2, s.odom.header.clone()),
    );
}
