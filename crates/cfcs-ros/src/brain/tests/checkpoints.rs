//! Checkpoints and state files: atomic writes, flushing, end records, resuming.

use super::stamps::next;
use super::*;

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
