//! The seed streams of a run, shared by the in-process study and the ROS nodes: the learner's
//! seed, each training episode's world and each evaluation episode's world, independent
//! streams of one seed.

/// SplitMix64 finaliser: independent streams from one seed.
pub fn mix(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(stream.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(index)
        .wrapping_add(0x94D0_49BB_1331_11EB);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const LEARNER_STREAM: u64 = 1;
const EPISODE_STREAM: u64 = 2;
pub(crate) const EVAL_STREAM: u64 = 3;

/// The world seed of training episode `episode` (1-based) of the run seeded `seed`; the ROS
/// simulator's reset service derives it the same way.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    mix(seed, EPISODE_STREAM, episode)
}

/// The learner seed of the run seeded `seed`; the ROS brain's `seed` parameter means the same.
pub fn learner_seed(seed: u64) -> u64 {
    mix(seed, LEARNER_STREAM, 0)
}
