//! Prints one JSON line per wire type: its ROS type, the CDR bytes ros2-client would send
//! (little endian, without the 4-byte encapsulation header) and the value as JSON. The
//! integration test `tests/ros/test_cdr.py` checks each against rclpy's own serialisation.

use byteorder::LittleEndian;
use cfcs::Learner;
use cfcs_ros::convert::{rule_base_msg, Wheels};
use cfcs_ros::msg::*;
use cfcs_ros::params::NodeParams;
use cfcs_ros::sim::params::SimNodeParams;
use cfcs_ros::sim::{CommandEffect, SimNode};
use khepera::{SimParams, WorldSpec};
use serde::Serialize;

fn line<T: Serialize>(ty: &str, v: &T) {
    let cdr = cdr_encoding::to_vec::<T, LittleEndian>(v).expect("serialisable");
    let hex: String = cdr.iter().map(|b| format!("{b:02x}")).collect();
    let value = serde_json::to_value(v).expect("json");
    println!(
        "{}",
        serde_json::json!({ "type": ty, "cdr": hex, "value": value })
    );
}

fn main() {
    let mut sim = SimNode::new(
        WorldSpec::named_or_file("fig4").expect("world"),
        SimParams::default(),
        SimNodeParams {
            frame_prefix: "robot1/".into(),
            ..SimNodeParams::defaults()
        },
        "/khepera_sim",
    );
    let (status, s0) = sim.reset(5, 2);
    let w = Wheels::of(&Default::default());
    let twist = w.to_twist(0.3, -0.7);
    let CommandEffect::Stepped(s) = sim.command(&twist, std::time::Instant::now()).0 else {
        panic!("episode ended at once")
    };
    // A finite range (REP 117 +Inf has no JSON form): the nearest sensor to a wall.
    let mut range = s.ranges[0].clone();
    range.range = 0.0123;
    line("sensor_msgs/msg/Range", &range);
    let mut img = s0.image.clone();
    img.data.truncate(48);
    img.height = 2;
    img.width = 8;
    img.step = 24;
    line("sensor_msgs/msg/Image", &img);
    line("nav_msgs/msg/Odometry", &s.odom);
    line("rosgraph_msgs/msg/Clock", &s.clock);
    line("geometry_msgs/msg/Twist", &twist);
    line(
        "geometry_msgs/msg/TwistStamped",
        &TwistStamped {
            header: s.odom.header.clone(),
            twist,
        },
    );
    line("std_msgs/msg/Float64", &Float64 { data: -50.5 });
    line("cfcs_msgs/msg/EpisodeStatus", &status);
    line(
        "diagnostic_msgs/msg/DiagnosticArray",
        &DiagnosticArray {
            header: s.odom.header.clone(),
            status: vec![DiagnosticStatus {
                level: DiagnosticStatus::WARN,
                name: "brain".into(),
                message: "3 inputs refused".into(),
                hardware_id: "cfcs_brain".into(),
                values: vec![KeyValue {
                    key: "steps".into(),
                    value: "12".into(),
                }],
            }],
        },
    );
    let mut cfg = cfcs::CfcsConfig::default();
    cfg.rules.rule_count = 3;
    cfg.slga.population = 4;
    cfg.slga.bias_individuals = 2;
    let mut learner = Learner::from_seed(cfg, 9).expect("learner");
    let mut p = cfcs::Perception::new([0.2; 6], cfcs::Image::black(80, 60)).expect("perception");
    p.image_mut().rgb_mut().copy_from_slice(&s.image.data);
    p.refresh([0.1, 0.0, 0.5, 0.9, 0.0, 0.3]).expect("ir");
    let d = learner.decide(&p);
    let rb = rule_base_msg(&learner, Some(&d), 2, s.odom.header.clone());
    line("cfcs_msgs/msg/Rule", &rb.rules[0]);
    line("cfcs_msgs/msg/Sequence", &rb.best_sequences[0]);
    line("cfcs_msgs/msg/RuleBase", &rb);
    line(
        "cfcs_msgs/srv/ResetEpisode_Request",
        &ResetEpisodeRequest {
            run_seed: 5,
            episode: 2,
        },
    );
    line(
        "cfcs_msgs/srv/ResetEpisode_Response",
        &ResetEpisodeResponse {
            success: true,
            message: "ok".into(),
            seed: status.seed,
        },
    );
    line(
        "cfcs_msgs/srv/EndEpisode_Request",
        &EndEpisodeRequest {
            episode: 12,
            reward: 100.0,
        },
    );
    line(
        "cfcs_msgs/srv/EndEpisode_Response",
        &EndEpisodeResponse {
            success: true,
            message: String::new(),
            episodes: 7,
            decisions: 150,
            distinct_rules: 12,
            biased_decisions: 3,
            covered_decisions: 1,
            mean_strength: 10.25,
            replacements: 40,
            covers: 2,
        },
    );
    line(
        "cfcs_msgs/srv/StateFile_Request",
        &StateFileRequest {
            path: "/tmp/x.json".into(),
        },
    );
    line(
        "cfcs_msgs/srv/StateFile_Response",
        &StateFileResponse {
            success: false,
            message: "no".into(),
            path: "/tmp/x.json".into(),
        },
    );
}
