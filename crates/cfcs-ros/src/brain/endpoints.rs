//! The brain's endpoints on DDS: the sensor readers and the wheel command of its profile, its
//! own topics and services (`cfcs_wire::topics::brain`), and the execution of what its logic
//! asks for.

use cfcs_wire::topics::brain as topics;
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel::Warn;
use ros2_client::{Publisher, Subscription};

use crate::dds::{best_effort, reliable, sensor_data};
use crate::error::NodeError;
use crate::msg::{
    DiagnosticArray, EndEpisode, Float64, Header, Image, Range, RuleBase, StateFile, Time, Twist,
    TwistStamped,
};
use crate::profile::{CmdVelType, Profile};
use crate::shell::{Service, Shell};

use super::{BrainOutputs, BrainPublish, BrainReply};

/// The wheel command publisher, of the type a profile asks for.
pub enum CmdVel {
    /// `geometry_msgs/Twist`.
    Twist(Publisher<Twist>),
    /// `geometry_msgs/TwistStamped`, stamped when published, frame `base_link`.
    Stamped(Publisher<TwistStamped>),
}

impl CmdVel {
    /// A publisher of `kind` on `topic`.
    pub fn new(sh: &mut Shell, topic: &str, kind: CmdVelType) -> Result<Self, NodeError> {
        Ok(match kind {
            CmdVelType::Twist => CmdVel::Twist(sh.publisher(topic, reliable(5))?),
            CmdVelType::TwistStamped => CmdVel::Stamped(sh.publisher(topic, reliable(5))?),
        })
    }

    /// Publishes `twist` (stamped `stamp` when the type has a header). A full history waits
    /// 100 ms at most; the next decision supersedes a lost command.
    pub fn publish(&self, twist: Twist, stamp: Time) {
        match self {
            CmdVel::Twist(p) => drop(p.publish(twist)),
            CmdVel::Stamped(p) => drop(p.publish(TwistStamped {
                header: Header {
                    stamp,
                    frame_id: "base_link".into(),
                },
                twist,
            })),
        }
    }
}

/// The service request an event answers.
pub enum Asked {
    /// `cfcs/end_episode`.
    End(RmwRequestId),
    /// `cfcs/save_state`.
    Save(RmwRequestId),
    /// `cfcs/load_state`.
    Load(RmwRequestId),
}

/// Every endpoint of the brain.
pub struct BrainEndpoints {
    /// The eight IR ranges of the profile, sensor 0 first.
    pub ranges: Vec<Subscription<Range>>,
    /// The profile's camera.
    pub image: Subscription<Image>,
    /// Per-step rewards.
    pub reward: Subscription<Float64>,
    /// `cfcs/end_episode`.
    pub end: Service<EndEpisode>,
    /// `cfcs/save_state`.
    pub save: Service<StateFile>,
    /// `cfcs/load_state`.
    pub load: Service<StateFile>,
    cmd: CmdVel,
    repeat: Option<Publisher<Twist>>,
    rules: Publisher<RuleBase>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl BrainEndpoints {
    /// Creates them on `sh` for `profile`.
    pub fn new(sh: &mut Shell, profile: &Profile) -> Result<Self, NodeError> {
        let qos = sensor_data();
        Ok(Self {
            ranges: profile
                .ir_topics
                .iter()
                .map(|t| sh.subscription::<Range>(t, qos.clone()))
                .collect::<Result<_, _>>()?,
            image: sh.subscription(&profile.camera, qos)?,
            reward: sh.subscription(topics::REWARD, reliable(10))?,
            end: sh.server(topics::END_EPISODE)?,
            save: sh.server(topics::SAVE_STATE)?,
            load: sh.server(topics::LOAD_STATE)?,
            cmd: CmdVel::new(sh, &profile.cmd_vel, profile.cmd_vel_type)?,
            // Best effort, as the simulator reads it: a lost repeat is made good by the next
            // resend.
            repeat: match &profile.cmd_vel_repeat {
                Some(t) => Some(sh.publisher(t, best_effort(5))?),
                None => None,
            },
            rules: sh.publisher(topics::RULES, reliable(5))?,
            diagnostics: sh.publisher(topics::DIAGNOSTICS, reliable(10))?,
        })
    }

    /// Logs and sends what the brain asked for, and answers the request that asked.
    pub fn execute(&self, sh: &Shell, out: BrainOutputs, asked: Option<Asked>) {
        sh.log_all(&out.log);
        for m in out.publish {
            match m {
                BrainPublish::Command(t) => self.cmd.publish(t, sh.now()),
                BrainPublish::Repeat(t) => {
                    if let Some(r) = &self.repeat {
                        drop(r.publish(t));
                    }
                }
                BrainPublish::Rules(r) => drop(self.rules.publish(r)),
                BrainPublish::Diagnostics(d) => drop(self.diagnostics.publish(d)),
            }
        }
        let sent = match (asked, out.reply) {
            (Some(Asked::End(id)), Some(BrainReply::EndEpisode(r))) => self.end.reply(id, r),
            (Some(Asked::Save(id)), Some(BrainReply::State(r))) => self.save.reply(id, r),
            (Some(Asked::Load(id)), Some(BrainReply::State(r))) => self.load.reply(id, r),
            _ => Ok(()),
        };
        if let Err(e) = sent {
            sh.log(Warn, &e.to_string());
        }
    }
}
