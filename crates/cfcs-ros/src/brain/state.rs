//! The brain's state files: learner states read and written atomically (a temporary file put
//! in the old one's place in one step, flushed to the disk when asked), checkpoints with the
//! end record of the last episode ended, and the learner a brain starts with.

use std::io::Write;
use std::path::{Path, PathBuf};

use cfcs::Learner;
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::learner_seed;

use crate::error::{NodeError, StateFileError};
use crate::msg::{EndEpisodeResponse, StateFileResponse};

use super::params::BrainParams;
use super::{BrainNode, EpisodeTally};

/// Reads a learner state file.
pub fn read_state(path: &Path) -> Result<Learner, StateFileError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| StateFileError::Io {
        path: p.clone(),
        source,
    })?;
    Learner::load_json(&text).map_err(|e| StateFileError::Parse {
        path: p,
        reason: e.to_string(),
    })
}

/// How far [`write_atomic`] carries a file before it returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Put in place in one step, unflushed: the kernel holds the whole file, so a crash of the
    /// node (the case `resume` covers) never leaves it partial; a crash of the machine may lose
    /// it, or leave it empty.
    Node,
    /// Also flushed to the disk (`fsync` of the file before it takes the old one's place and
    /// of its directory after): it survives a crash of the machine too. Some 1 ms a file here.
    Disk,
}

/// Writes `bytes` to `path` atomically: a temporary file (`.NAME.tmp-...`) in the same
/// directory, then put in `path`'s place in one step (`replace`), so a reader (or a crash
/// mid-write) never sees a partial file; with [`Durability::Disk`] flushed to the disk as well.
pub fn write_atomic(
    path: &Path,
    bytes: &[u8],
    durability: Durability,
) -> Result<(), StateFileError> {
    let io = |source| StateFileError::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path
        .file_name()
        .map_or("state".into(), |f| f.to_string_lossy());
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp-"))
        .tempfile_in(dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    let disk = durability == Durability::Disk;
    if disk {
        tmp.as_file().sync_all().map_err(io)?;
    }
    replace(tmp, path).map_err(io)?;
    if disk {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Puts the complete file `tmp` in the place of `path` in one step. On Linux, when `path`
/// exists, the two are exchanged (`renameat2(RENAME_EXCHANGE)`) and the old file, now at the
/// temporary name, is removed: ext4 (`auto_da_alloc`) starts writing back a file whose rename
/// replaces another, some 180 us of a 30 kB checkpoint here, which an exchange does not ask
/// for. Elsewhere, or where the exchange is refused (no such file yet, or a file system
/// without it), and always for a directory at `path` (which a rename refuses to replace), a
/// rename over `path`.
fn replace(tmp: tempfile::NamedTempFile, path: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    if std::fs::symlink_metadata(path).is_ok_and(|m| !m.is_dir()) {
        use rustix::fs::{renameat_with, RenameFlags, CWD};
        if renameat_with(CWD, tmp.path(), CWD, path, RenameFlags::EXCHANGE).is_ok() {
            // `path` holds the new file; a failure to remove the old one leaves only a
            // temporary file behind, as a crash mid-write would.
            let _ = tmp.close();
            return Ok(());
        }
    }
    tmp.persist(path).map(drop).map_err(|e| e.error)
}

/// Whether [`make_learner`] resumes from the checkpoint: `resume` is set and the checkpoint
/// exists. Such a brain is then told so with [`BrainNode::resumed`].
pub fn resumes_checkpoint(p: &BrainParams) -> bool {
    p.resume && !p.checkpoint_path.is_empty() && Path::new(&p.checkpoint_path).exists()
}

/// The file next to checkpoint `path` that names the episode the checkpoint ended last and
/// the response that end gave (`<path>.end.json`).
pub fn end_record_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".end.json");
    PathBuf::from(name)
}

/// What [`end_record_path`] holds.
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct EndRecord {
    /// The numbered episode ended.
    pub(super) episode: u64,
    /// The learner's episode count after it: the record describes a checkpoint only if the
    /// checkpoint holds this many episodes.
    pub(super) episodes: u64,
    pub(super) response: EndEpisodeResponse,
}

/// The response to an end of an episode this brain did not live: it was resumed from its
/// checkpoint and has not decided since, so the episode's decisions died with the brain before
/// it (the caller runs the episode again). The message starts with `not lived:`.
pub(super) fn not_lived(episode: u64, episodes: u64) -> EndEpisodeResponse {
    EndEpisodeResponse {
        success: false,
        message: format!(
            "not lived: episode {episode} was lived by a brain that stopped before ending it; \
             this one resumed from its checkpoint at {episodes} episodes and has not decided \
             since, so the episode must be run again"
        ),
        episodes,
        ..EndEpisodeResponse::default()
    }
}

/// The learner the parameters ask for: from the checkpoint when resuming and it exists, else
/// from `state_file`, else a new one from the configuration; and the line that says which.
pub fn make_learner(p: &BrainParams) -> Result<(Learner, Option<String>), NodeError> {
    let checkpoint = &p.checkpoint_path;
    if resumes_checkpoint(p) {
        let mut l = read_state(Path::new(checkpoint))?;
        l.set_learning(p.learning);
        let why = format!(
            "resumed from checkpoint {checkpoint} ({} episodes)",
            l.counters().episodes
        );
        return Ok((l, Some(why)));
    }
    if !p.state_file.is_empty() {
        let mut l = read_state(Path::new(&p.state_file))?;
        l.set_learning(p.learning);
        return Ok((l, Some(format!("loaded {}", p.state_file))));
    }
    if !p.learning {
        return Err(NodeError::Setup(
            "learning is false but no state_file is given: a brain that does not learn needs a trained rule base".into(),
        ));
    }
    let cfg = match p.config_file.as_str() {
        "" => ExperimentConfig::default(),
        f => ExperimentConfig::from_file(Path::new(f))?,
    };
    let learner = p.arm.learner_config(&cfg);
    Ok((Learner::from_seed(learner, learner_seed(p.seed))?, None))
}

impl BrainNode {
    /// The file a state request names, or `checkpoint_path` when it names none.
    pub(super) fn state_path(&self, requested: &str) -> Option<PathBuf> {
        let p = if requested.is_empty() {
            self.params.checkpoint_path.as_str()
        } else {
            requested
        };
        (!p.is_empty()).then(|| PathBuf::from(p))
    }

    /// A checkpoint: the end record of the last numbered episode ended (when there is one),
    /// then the learner's state, each written atomically (to the disk with `checkpoint_sync`).
    /// A brain that dies between the two leaves a record for one episode more than the state
    /// holds, which [`BrainNode::resumed`] ignores.
    pub(super) fn checkpoint(&self, path: &Path) -> Result<(), StateFileError> {
        let durability = self.params.checkpoint_sync;
        if let Some((episode, response)) = &self.last_end {
            let record = EndRecord {
                episode: *episode,
                episodes: self.learner.counters().episodes,
                response: response.clone(),
            };
            let text = serde_json::to_string(&record).expect("an end record serialises");
            write_atomic(&end_record_path(path), text.as_bytes(), durability)?;
        }
        self.write_state(path, durability)
    }

    /// Saves the learner's exact state atomically, flushed to the disk (as `save_state` asks).
    pub fn save(&self, path: &Path) -> Result<(), StateFileError> {
        self.write_state(path, Durability::Disk)
    }

    /// Writes the learner's exact state to `path` atomically, as far as `durability` says.
    fn write_state(&self, path: &Path, durability: Durability) -> Result<(), StateFileError> {
        write_atomic(path, self.learner.save_json().as_bytes(), durability)
    }

    /// Loads a learner state saved by [`BrainNode::save`] (or `cfcs train`); learning stays as
    /// the `learning` parameter says. A file that does not load leaves the learner as it was.
    pub fn load(&mut self, path: &Path) -> Result<(), StateFileError> {
        self.learner = read_state(path)?;
        self.learner.set_learning(self.params.learning);
        self.last = None;
        self.last_end = None;
        self.resumed_at = None;
        self.tally = EpisodeTally::default();
        Ok(())
    }
}

pub(super) fn no_path() -> StateFileResponse {
    StateFileResponse {
        success: false,
        message: "no path given and checkpoint_path is empty".into(),
        path: String::new(),
    }
}

pub(super) fn answer(path: &Path, r: Result<(), StateFileError>) -> StateFileResponse {
    StateFileResponse {
        success: r.is_ok(),
        message: r.err().map_or(String::new(), |e| e.to_string()),
        path: path.display().to_string(),
    }
}
