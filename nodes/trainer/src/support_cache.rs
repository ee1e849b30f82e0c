//! The support test against a log, computed once per log. Its threshold is the percentile of the log's own
//! k-NN distances, O(n²) in the log's joint actions (about a minute for a 1,000-episode log), and reading
//! the log's joint actions means decoding the whole bag (about 3 s for 1,000 episodes); both are the same for every
//! policy evaluated against that log. Both are cached in the system temp folder, keyed by the bag's files
//! (path, size, modification time) and, for the threshold, k, the percentile and the action count. A cached
//! value is the very one computed (f32 and f64 bits), so the OOD ratios do not change.

use aeris_learn::evaluation::JointActionSupport;
use anyhow::{Context, Result};
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

/// A hash of the bag's identity: its resolved path and each file's path, size and modification time.
fn bag_hasher(bag: &Path) -> Result<DefaultHasher> {
    let mut hasher = DefaultHasher::new();
    let bag = bag.canonicalize().with_context(|| format!("resolving {}", bag.display()))?;
    bag.hash(&mut hasher);
    let mut files: Vec<PathBuf> = if bag.is_dir() {
        std::fs::read_dir(&bag)?.filter_map(|e| e.ok().map(|e| e.path())).collect()
    } else {
        vec![bag.clone()]
    };
    files.sort();
    for f in files {
        let meta = std::fs::metadata(&f)?;
        (f, meta.len(), meta.modified().ok()).hash(&mut hasher);
    }
    Ok(hasher)
}

fn cache_dir() -> PathBuf {
    std::env::temp_dir().join("aeris-support-threshold")
}

/// Writes `bytes` to `path` through a temporary file, so a reader never sees half of it; a cache that
/// cannot be written only costs time next run.
fn store(path: &Path, bytes: &[u8]) {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let written = std::fs::create_dir_all(cache_dir())
        .and_then(|_| std::fs::write(&tmp, bytes))
        .and_then(|_| std::fs::rename(&tmp, path));
    if let Err(e) = written {
        eprintln!("trainer: not cached ({}): {e}", path.display());
    }
}

/// The joint actions of every episode of `bag` (salvage mode), from the cache when there; `bag_key` is
/// [`bag_hasher`] of it.
fn log_joint_actions(bag: &Path, bag_key: &DefaultHasher) -> Result<Vec<Vec<f32>>> {
    let path = cache_dir().join(format!("{:016x}.actions", bag_key.finish()));
    if let Some(actions) = std::fs::read(&path).ok().and_then(|b| decode_actions(&b)) {
        return Ok(actions);
    }
    let opened = aeris_bag::reader::Bag::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let data = aeris_bag::dataset::load_dataset(&opened, aeris_bag::reader::ReadMode::Salvage, false)?;
    let actions: Vec<Vec<f32>> = data.episodes.iter().flat_map(|e| e.joint_actions.iter().cloned()).collect();
    store(&path, &encode_actions(&actions));
    Ok(actions)
}

/// Row count and width (u64 little-endian), then the rows' f32 values little-endian.
fn encode_actions(actions: &[Vec<f32>]) -> Vec<u8> {
    let width = actions.first().map_or(0, Vec::len);
    let mut bytes = Vec::with_capacity(16 + actions.len() * width * 4);
    bytes.extend((actions.len() as u64).to_le_bytes());
    bytes.extend((width as u64).to_le_bytes());
    for v in actions.iter().flatten() {
        bytes.extend(v.to_le_bytes());
    }
    bytes
}

/// `None` for anything but a whole file `encode_actions` wrote.
fn decode_actions(bytes: &[u8]) -> Option<Vec<Vec<f32>>> {
    let word = |i: usize| Some(u64::from_le_bytes(bytes.get(i * 8..i * 8 + 8)?.try_into().ok()?) as usize);
    let (rows, width) = (word(0)?, word(1)?);
    let values = bytes.get(16..)?;
    if values.len() != rows.checked_mul(width)?.checked_mul(4)? {
        return None;
    }
    let floats: Vec<f32> = values.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Some(floats.chunks(width.max(1)).take(rows).map(<[f32]>::to_vec).collect())
}

/// The support test of the joint actions of `bag`, its inputs from the cache when there.
pub fn support(bag: &Path, k: usize, percentile: f64) -> Result<JointActionSupport> {
    let bag_key = bag_hasher(bag)?;
    let actions = log_joint_actions(bag, &bag_key)?;
    let mut hasher = bag_key.clone();
    // The tag names how the threshold is computed (exact f64 k-th distances since it replaced f32 `cdist`).
    ("exact-f64", k, percentile.to_bits(), actions.len()).hash(&mut hasher);
    let path = cache_dir().join(format!("{:016x}.bits", hasher.finish()));
    // Stored as the f64's bits, so the value read back is exactly the one computed.
    let cached = std::fs::read_to_string(&path).ok().and_then(|t| t.trim().parse::<u64>().ok()).map(f64::from_bits);
    if let Some(threshold) = cached.filter(|t| t.is_finite()) {
        return Ok(JointActionSupport::with_threshold(&actions, k, percentile, threshold)?);
    }
    let support = JointActionSupport::new(&actions, k, percentile)?;
    store(&path, support.threshold.to_bits().to_string().as_bytes());
    Ok(support)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cached_actions_read_back_bit_for_bit_and_damaged_files_are_not_used() {
        let actions = vec![vec![0.5, -1.0, f32::MIN_POSITIVE], vec![1e-30, 0.0, -0.0]];
        let bytes = encode_actions(&actions);
        let back = decode_actions(&bytes).unwrap();
        let bits = |a: &[Vec<f32>]| a.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&actions));
        assert_eq!(decode_actions(&bytes[..bytes.len() - 1]), None, "truncated");
        assert_eq!(decode_actions(&bytes[..10]), None, "no header");
        assert_eq!(decode_actions(&encode_actions(&[])), Some(vec![]));
    }
}
